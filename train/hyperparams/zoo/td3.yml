# TD3 hyperparameters of ../td3.yml for rl-baselines3-zoo:
#   python -m rl_zoo3.train --algo td3 --env QuarterCarBraking-v0 --gym-packages envs \
#       -conf train/hyperparams/zoo/td3.yml -f logs
# The SB3 arguments and n_envs are those of ../td3.yml (tests/test_rl_zoo.py checks that
# they agree); n_timesteps, which zoo requires, is a budget to override with -n. Zoo makes
# every car with gym.make(env id, **env_kwargs), so all cars share one config (the env's
# default friction model and road) instead of python -m train train's 12 groups of
# friction models x roads.
QuarterCarBraking-v0:
  n_timesteps: 1000000
  n_envs: 12
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  gamma: 0.995
  train_freq: 1
  gradient_steps: 1
  learning_starts: 2000
  policy_kwargs: {net_arch: [64, 64]}
default:
  n_timesteps: 1000000
  n_envs: 4
  policy: MlpPolicy
