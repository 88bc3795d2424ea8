# The whole benchmark as one sweep (docs/benchmark.md, docs/scaling.md): every classical controller of
# every env, and every recipe of agents/hyperparams/{sac,td3,ppo}.yml for training seeds 0-4, each
# scored on the 20 test episodes fo_envs.core.seeds.test_seeds(20) with task="benchmark" (an agent:
# the checkpoint its training kept on the validation seeds). 16 classical trials and 70 training runs,
# about 8.3 core-hours here (docs/scaling.md); on a Ray cluster:
#   fo-envs sweep sweeps/benchmark.yaml --out /shared/sweeps/benchmark --backend ray --address auto
# The classical rows are those of `python -m baselines benchmark` (the same evaluations).
name: benchmark
studies:
  - {env_id: fo_envs/ScaraTracking-v0, env_kwargs: {task: benchmark}, grid: {controller: [kd, kdhd, khd]},
     split: test, episodes: 20}
  - {env_id: fo_envs/InertialAxis-v0, env_kwargs: {task: benchmark}, grid: {controller: [pd, pdd]},
     split: test, episodes: 20}
  - {env_id: fo_envs/PuuContact-v0, env_kwargs: {task: benchmark}, grid: {controller: [kd, kdhd, kdhdc]},
     split: test, episodes: 20}
  - {env_id: fo_envs/ScaraIsoPath-v0, env_kwargs: {task: benchmark}, grid: {controller: [pd, pdd]},
     split: test, episodes: 20}
  - {env_id: fo_envs/HybridForce2R-v0, env_kwargs: {task: benchmark}, grid: {controller: [fo, pdpi]},
     split: test, episodes: 20}
  - {env_id: fo_envs/VacuumGripperGrasp-v0, env_kwargs: {task: benchmark}, grid: {controller: [mvf_shortest]},
     split: test, episodes: 20}
  - {env_id: fo_envs/CableFailureRecovery-v0, env_kwargs: {task: benchmark}, grid: {controller: [nmpc, apd]},
     split: test, episodes: 20}
  - {env_id: fo_envs/CableAnkleRehab-v0, env_kwargs: {task: benchmark}, grid: {controller: [pid]},
     split: test, episodes: 20}
  - {env_id: fo_envs/ScaraTracking-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/InertialAxis-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/PuuContact-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/ScaraIsoPath-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/HybridForce2R-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/VacuumGripperGrasp-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/CableFailureRecovery-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/CableAnkleRehab-v0, train: {algo: sac, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/ScaraTracking-v0, train: {algo: td3, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/InertialAxis-v0, train: {algo: td3, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/HybridForce2R-v0, train: {algo: td3, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/InertialAxis-v0, train: {algo: ppo, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/ScaraIsoPath-v0, train: {algo: ppo, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
  - {env_id: fo_envs/VacuumGripperGrasp-v0, train: {algo: ppo, seeds: [0, 1, 2, 3, 4]}, split: test, episodes: 20}
