# SAC hyperparameters of ../sac.yml for rl-baselines3-zoo:
#   python -m rl_zoo3.train --algo sac --env QuarterCarBraking-v0 --gym-packages envs \
#       -conf train/hyperparams/zoo/sac.yml -f logs
# The SB3 arguments, n_envs and env_kwargs are those of ../sac.yml (tests/test_rl_zoo.py
# checks that they agree); n_timesteps, which zoo requires, is a budget to override with
# -n. The rate actions with their history are zoo's vec_env_wrapper, as in zoo/ppo.yml.
# Left out, as zoo has no place for them: the training groups (zoo makes every car with
# gym.make(env id, **env_kwargs), so all cars share one config) and scale_observations
# (the input scaling measured under the slip-tracking baseline on those groups).
QuarterCarBraking-v0:
  n_timesteps: 1000000
  n_envs: 20
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  vec_env_wrapper:
    - agents.zoo.rate_vec_env: {max_step: 0.05, history: 3}
  callback: agents.zoo.SaveAgentInterface
  learning_rate: 3.0e-4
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
