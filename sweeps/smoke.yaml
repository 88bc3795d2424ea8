# A few classical trials that finish in seconds: the sweep runner's smoke test
# (tests/baselines/test_sweep.py runs it on both backends and checks that they give the same rows).
#   fo-envs sweep sweeps/smoke.yaml --out runs/sweeps/smoke [--backend ray]
name: smoke
env_id: fo_envs/InertialAxis-v0
env_kwargs: {duration: 0.5}
grid:
  controller: [pd, pdd]      # PD and PDD^1/2 of Section 2
  step: [0.5, 1.25]          # the step's size (rad)
episodes: 1
seed: 0
