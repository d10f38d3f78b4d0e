# PPO hyperparameters of python -m train train per environment id (laid out like
# rl-baselines3-zoo's); "default" otherwise. The setup of the shipped policy ppo
# (agents/policies/ppo.json) and of python -m train demo: residual actions on peak_seeking
# (agents.adapters), where the agent nudges the extremum seeker's slip target by up to
# interface.rate per second, offsets the tracked target by up to interface.offset, and sees
# the seeker's target and climb besides the observation. The other setups: ppo_valve.yml
# (the residual on the valves, the shipped ppo_valve's) and ppo_rate.yml (rate actions,
# which rl_zoo3's zoo/ppo.yml mirrors); measured results: docs/learning.md. An entry holds
# SB3's PPO arguments (learning_rate and clip_range may be "lin_X": X decaying linearly to
# 0 over the run) and these keys (train/spec.py, which checks every key; null: absent):
#   n_envs                int >= 1: cars, split evenly over the training groups (20 for
#                         the five built-in models); absent: one a group
#   env_kwargs            mapping: env config overrides for every training group (under
#                         --env-kwargs)
#   policy                str, default MlpPolicy: SB3's policy
#   interface             mapping: what the network sees and how it acts (agents); absent:
#                         it acts on the env
#     kind                str, required: direct: the env's own action (pressure or valve);
#                         rate: its rate; residual: a residual on peak_seeking;
#                         estimate_residual: one on peak_estimate_tracking
#                         (agents.adapters.ADAPTERS)
#     scale_observations  bool, default false: scale the input by the slip-tracking
#                         baseline's observation statistics on the training groups (saved)
#     history             int >= 1, default 1: the network also sees the last history - 1
#                         one-step changes
#     rate                float > 0 [1/s], residual, required: the slip target's nudge per
#                         second at u = 1
#     offset              float in [0, 0.5) [-], residual or estimate_residual, default
#                         0.0: the tracked target's offset at u = 1
#     max_step            float in (0, 1] [-], rate, required: the share of p_max the
#                         pressure moves per period at u = 1
#   warm_start            mapping, PPO only: fit the fresh policy and critic to a
#                         controller driving the cars through the interface
#                         (train.warm_start)
#     controller          str, default slip_tracking: the expert (agents.controllers)
#     steps               int >= 1, default 2000: control periods recorded
#     epochs              int >= 1, default 10: passes of the fit
#     smoothing           float in [0, 1), default 0.3: the label smoothing of discrete
#                         actions
QuarterCarBraking-v0:
  n_envs: 40            # 2 cars in each of the 20 training groups (5 models x 4 roads)
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}   # potential-based shaping (README, Reward)
  interface:
    kind: residual
    rate: 0.1                               # [1/s]: 0.0005 of slip per 5 ms period at u = 1
    offset: 0.05                            # [-]: the tracked target's offset at u = 1
    scale_observations: true
    history: 3                              # mu_hat's answer to slip changes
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
