# PPO hyperparameters of the rate-action setup ../ppo_rate.yml for rl-baselines3-zoo
# (the default setup of ../ppo.yml, residual actions on peak_seeking, has no zoo wrapper):
#   python -m rl_zoo3.train --algo ppo --env QuarterCarBraking-v0 --gym-packages envs \
#       -conf train/hyperparams/zoo/ppo.yml -f logs
# The SB3 arguments, n_envs and env_kwargs are those of ../ppo_rate.yml
# (tests/test_rl_zoo.py checks that they agree). Zoo-only keys: n_timesteps (-n
# overrides it), and the rate actions with their history (interface: max_step, history)
# as zoo's vec_env_wrapper, agents.zoo.rate_vec_env, whose interface
# agents.zoo.SaveAgentInterface stores on the model, so that
# `python -m train evaluate --policy <run>/QuarterCarBraking-v0.zip` reads the model as a
# policy of the plain env. Left out, as zoo has no place for them:
#   - the training groups: zoo makes every car with gym.make(env id, **env_kwargs), so all
#     cars share one config (the env's default friction model and road, v0 in (25, 40)
#     m/s) instead of python -m train train's 20 groups of friction models x roads;
#   - scale_observations: the input scaling is measured under the slip-tracking baseline
#     on those groups before training;
#   - warm_start: the fit of the fresh policy to that baseline (train.warm_start).
QuarterCarBraking-v0:
  n_timesteps: 3000000
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  vec_env_wrapper:
    - agents.zoo.rate_vec_env: {max_step: 0.05, history: 3}
  callback: agents.zoo.SaveAgentInterface
  n_steps: 128
  batch_size: 1280
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64]}
default:
  n_timesteps: 1000000
  n_envs: 8
  policy: MlpPolicy
