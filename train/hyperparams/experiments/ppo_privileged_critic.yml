# The gain setup (ppo_seeker_gain.yml) with a privileged critic (agents.residual,
# agents.asymmetric): in training the critic also sees the oracle's best slip and its
# distance to the seeker's target, which the actor does not. Otherwise as
# ppo_seeker_gain.yml. Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  residual_gain: 4.0                        # [-]: the seeker's step times 4**u
  privileged_critic: true                   # the critic sees PRIVILEGED_INPUTS, the actor not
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
