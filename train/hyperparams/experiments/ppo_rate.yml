# PPO hyperparameters of python -m train train per environment id (laid out like
# rl-baselines3-zoo's); "default" otherwise. rl_zoo3 reads zoo/ppo.yml instead.
# Besides SB3's PPO arguments, an entry may hold:
#   env_kwargs          env config overrides for every training group
#   max_pressure_step   rate actions: the pressure moves by at most this share of p_max
#                       per control period (agents.pressure_rate)
#   scale_observations  scale the network's input by the observation statistics of the
#                       slip-tracking baseline on the training groups (frozen, saved)
#   obs_history         the network also sees the last obs_history - 1 one-step changes
#   warm_start          fit the fresh policy and value function to a controller driving
#                       the training groups before PPO starts (train.warm_start)
# learning_rate and clip_range may be "lin_X": X decaying linearly to 0 over the run.
QuarterCarBraking-v0:
  n_envs: 48            # split evenly over the 12 training groups (models x roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # potential-based shaping (README, Reward)
  max_pressure_step: 0.05                   # 400 psi per 5 ms period at p_max = 8000
  scale_observations: true
  obs_history: 3                            # mu_hat's answer to slip changes
  n_steps: 128
  batch_size: 1536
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
