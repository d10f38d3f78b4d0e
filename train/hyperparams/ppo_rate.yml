# PPO on rate actions (agents.adapters): the agent moves the pressure by up to
# interface.max_step of p_max per control period, sees scaled observations with their
# history, and starts from a fit to slip_tracking (train.warm_start). rl_zoo3's
# zoo/ppo.yml holds the same hyperparameters (tests/test_spec.py). Keys: ppo.yml's
# header. Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40            # 2 cars in each of the 20 training groups (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # potential-based shaping (README, Reward)
  interface:
    kind: rate
    max_step: 0.05                          # 400 psi per 5 ms period at p_max = 8000
    scale_observations: true
    history: 3                              # mu_hat's answer to slip changes
  n_steps: 128
  batch_size: 1280                          # 4 minibatches of the 128 x 40 steps
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64]}
  warm_start: {controller: slip_tracking, steps: 2000, epochs: 10}
default:
  n_envs: 8
  policy: MlpPolicy
