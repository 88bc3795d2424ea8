# Worked example of a search: the PDD^1/2 gains of the inertial axis (Section 2: Kd = 2 xi J wn,
# eq. 7; Khd = gamma J wn^3/2, eq. 8) on the benchmark task, scored by the mean return over the
# validation episodes fo_envs.core.seeds.validation_seeds(5) (never the test seeds). The best trial
# is written to <DIR>/best.yaml, a sweep config that scores it on the 20 test seeds:
#   fo-envs sweep sweeps/inertial_axis_pdd_search.yaml --out runs/sweeps/ia_search [--backend ray]
#   fo-envs sweep runs/sweeps/ia_search/best.yaml --out runs/sweeps/ia_search/test
# Table I: gain set 4 (the default PDD^1/2) is xi = 1.49, gamma = 2.36; set 2 is xi = 1.10, gamma = 0.59.
name: inertial_axis_pdd_search
env_id: fo_envs/InertialAxis-v0
env_kwargs: {controller: pdd, task: benchmark}
split: validation
search:
  trials: 30
  metric: reward
  mode: max
  sampler: tpe
  seed: 0
  space:
    xi: {low: 0.5, high: 2.0}
    gamma: {low: 0.0, high: 3.0}
