# PPO with a categorical head on the env's valve actions (agents.valve): dump, hold or
# build on the hydraulic modulator every period, the input scaled and with its history.
# Otherwise as ppo_rate.yml. Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {action_mode: valve, actuator: hydraulic, reward_energy_weight: 1.0}
  scale_observations: true
  obs_history: 3
  n_steps: 128
  batch_size: 1280
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64]}
