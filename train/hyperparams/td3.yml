# TD3 hyperparameters of python -m train train per environment id (laid out like
# rl-baselines3-zoo's); "default" otherwise: rate actions (agents.adapters), as
# ppo_rate.yml's. Keys: ppo.yml's header (but warm_start, PPO only). rl_zoo3 reads
# zoo/td3.yml instead.
QuarterCarBraking-v0:
  n_envs: 20            # one car per training group (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # as PPO's (ppo.yml)
  interface: {kind: rate, max_step: 0.05, scale_observations: true, history: 3}
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.995
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
default:
  n_envs: 4
  policy: MlpPolicy
