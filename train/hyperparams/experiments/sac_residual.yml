# SAC on residual actions on peak_seeking (agents.residual), the interface of PPO's
# shipped setup (../ppo.yml): the agent nudges the extremum seeker's slip target
# and offsets the tracked target. Otherwise as ../sac.yml. Measured results:
# docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 20            # one car per training group (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # as PPO's (ppo.yml)
  residual_rate: 0.1                        # [1/s]
  residual_offset: 0.05                     # [-]
  scale_observations: true
  obs_history: 3
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  gamma: 0.995
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
