# PPO on residual actions on peak_seeking that scale the seeker's own step
# (agents.residual): the agent multiplies the extremum seeker's climb along its slope
# estimate by residual_gain**u (from 1/4 to 4 at u = -1 and 1) and sees the seeker's
# target and climb besides the observation; with no residual_rate it cannot move the
# target where the seeker has no slope estimate. Otherwise as ppo_residual.yml.
# Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  residual_gain: 4.0                        # [-]: the seeker's step times 4**u
  scale_observations: true
  obs_history: 3
  n_steps: 128
  batch_size: 1280
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
