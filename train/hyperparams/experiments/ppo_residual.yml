# The default PPO setup of ../ppo.yml (residual actions on peak_seeking, the shipped
# policy ppo's), under the name that the shipped policy's card and docs/learning.md's
# commands give; tests/test_hyperparams.py checks that the two entries are the same.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  residual_rate: 0.1                        # [1/s]: 0.0005 of slip per 5 ms period at u = 1
  residual_offset: 0.05                     # [-]: the tracked target's offset at u = 1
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
