# PPO on the peak estimator in the valve mode (train/spec.py declares every key; ppo.yml's
# header lists them): residual actions on peak_estimate_tracking (kind estimate_residual)
# through the ABS valves (Discrete(3): a = u + 1) of the hydraulic modulator; the network
# sees the observation with the rls estimator's three slots. The shipped ppo_valve's setup.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {action_mode: valve, actuator: hydraulic, reward_energy_weight: 1.0, peak_estimator: rls}
  interface:
    kind: estimate_residual
    offset: 0.05                            # [-]: the tracked target's offset at a = 2
    scale_observations: true
    history: 3
  n_steps: 128
  batch_size: 1280
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  warm_start: {controller: peak_estimate_tracking, steps: 2000, epochs: 10, smoothing: 0.3}
  policy_kwargs: {net_arch: [64, 64]}
