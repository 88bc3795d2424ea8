# TD3 residual recipes in rl-zoo3's format (rl-zoo3/hyperparams/td3.yml); the second algorithm of
# the benchmark on three envs. Read by agents/recipes.py (`fo-envs train ENV --algo td3`).
# Keys an entry leaves out take agents.train.DEFAULT_HYPERPARAMETERS["td3"] (learning_rate 1e-3,
# buffer_size 300000, learning_starts 1000, batch_size 256, tau 0.005, gamma 0.98, policy_delay 2,
# target_policy_noise 0.05, target_noise_clip 0.1, net_arch [256, 256]).
#
# Our own keys: reward_scale, init_scale, base, env_kwargs, eval_freq as in sac.yml (the same
# per-env reward scales), and
#   action_noise_std  std of TD3's Gaussian exploration noise, in the [-1, 1] action units
#                     (rl-zoo3 spells it noise_type: normal, noise_std).
# Speed: as sac.yml, net_arch [128, 128] and train_freq 2 / gradient_steps 1.

fo_envs/ScaraTracking-v0:
  n_timesteps: 60000
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128]}
  train_freq: 2
  gradient_steps: 1
  action_noise_std: 0.1
  reward_scale: 100
  eval_freq: 15000
  env_kwargs: {task: benchmark}

fo_envs/InertialAxis-v0:
  n_timesteps: 30000
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128]}
  train_freq: 2
  gradient_steps: 1
  action_noise_std: 0.1
  reward_scale: 100
  eval_freq: 5000
  env_kwargs: {task: benchmark}

fo_envs/HybridForce2R-v0:
  n_timesteps: 50000
  policy: MlpPolicy
  policy_kwargs: {net_arch: [128, 128]}
  train_freq: 2
  gradient_steps: 1
  action_noise_std: 0.1
  reward_scale: 1000
  eval_freq: 10000
  env_kwargs: {task: benchmark}
