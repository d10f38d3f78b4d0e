# PPO on residual actions on peak_seeking (agents.residual): the agent nudges the
# extremum seeker's slip target by up to residual_rate per second, offsets the tracked
# target by up to residual_offset, and sees the seeker's target and climb besides the
# observation. Otherwise as ../ppo.yml. Measured results:
# docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 48
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  residual_rate: 0.1                        # [1/s]: 0.0005 of slip per 5 ms period at u = 1
  residual_offset: 0.05                     # [-]: the tracked target's offset at u = 1
  scale_observations: true
  obs_history: 3
  n_steps: 128
  batch_size: 1536
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
