# PPO hyperparameters of python -m train train per environment id (laid out like
# rl-baselines3-zoo's); "default" otherwise. The setup of the shipped policy ppo
# (agents/policies/ppo.json) and of python -m train demo: residual actions on
# peak_seeking (agents.residual), where the agent nudges the extremum seeker's slip target
# by up to residual_rate per second, offsets the tracked target by up to residual_offset,
# and sees the seeker's target and climb besides the observation. Measured results:
# docs/learning.md; the other setups: experiments/ (rate actions: ppo_rate.yml, which
# rl_zoo3's zoo/ppo.yml mirrors). Besides SB3's PPO arguments, an entry may hold:
#   n_envs              cars, split evenly over the training groups (friction models x 4
#                       roads: 20 for the five built-in models); absent: one a group
#   env_kwargs          env config overrides for every training group
#   max_pressure_step   rate actions: the pressure moves by at most this share of p_max
#                       per control period (agents.pressure_rate)
#   slip_target         [low, high]: slip-target actions (agents.slip_target)
#   residual_rate, residual_gain, residual_offset, residual_penalty, privileged_critic
#                       residual actions on peak_seeking (agents.residual)
#   scale_observations  scale the network's input by the observation statistics of the
#                       slip-tracking baseline on the training groups (frozen, saved)
#   obs_history         the network also sees the last obs_history - 1 one-step changes
#   warm_start          fit the fresh policy and value function to a controller driving
#                       the training groups before PPO starts (train.warm_start)
# learning_rate and clip_range may be "lin_X": X decaying linearly to 0 over the run.
QuarterCarBraking-v0:
  n_envs: 40            # 2 cars in each of the 20 training groups (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # potential-based shaping (README, Reward)
  residual_rate: 0.1                        # [1/s]: 0.0005 of slip per 5 ms period at u = 1
  residual_offset: 0.05                     # [-]: the tracked target's offset at u = 1
  scale_observations: true
  obs_history: 3                            # mu_hat's answer to slip changes
  n_steps: 128
  batch_size: 1280                          # 4 minibatches of the 128 x 40 steps
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5}
default:
  n_envs: 8
  policy: MlpPolicy
