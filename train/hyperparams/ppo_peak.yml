# PPO on the peak estimator (train/spec.py declares every key; ppo.yml's header lists
# them): residual actions on peak_estimate_tracking (agents.adapters, kind
# estimate_residual), which follows the rls fit's lambda_star_hat; the network sees the
# observation with the estimator's three slots (env_kwargs peak_estimator: rls, which the
# saved policy records and its card names). The shipped ppo and ppo_valve's setup.
QuarterCarBraking-v0:
  n_envs: 40            # 2 cars in each of the 20 training groups (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0, peak_estimator: rls}  # shaping; the peak slots
  interface:
    kind: estimate_residual
    offset: 0.03                            # [-]: the tracked target's offset at u = 1
    scale_observations: true
    history: 3                              # mu_hat's answer to slip changes
  n_steps: 128
  batch_size: 1280                          # 4 minibatches of the 128 x 40 steps
  n_epochs: 5
  learning_rate: 1.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64], log_std_init: -2.5}  # small residuals from the start
