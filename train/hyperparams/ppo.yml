# PPO hyperparameters per environment id (rl-baselines3-zoo style); "default" otherwise.
QuarterCarBraking-v0:
  n_envs: 48            # split evenly over the 12 training groups (models x roads)
  policy: MlpPolicy
  n_steps: 128
  batch_size: 1536
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.995
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64]}
default:
  n_envs: 8
  policy: MlpPolicy
