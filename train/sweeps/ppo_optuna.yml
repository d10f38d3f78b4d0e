# Optuna search over PPO's learning rate, clipping and epochs around the shipped setup:
# 12 sampled configurations, each trained with two seeds; the searcher sees the mean
# distance ratio of both on the standard suite (lower is better).
#   python -m train sweep --config train/sweeps/ppo_optuna.yml --out runs/sweep_optuna
algo: ppo
timesteps: 1000000
suite: standard
search: optuna
num_samples: 12
space:
  hyperparams:
    learning_rate: {loguniform: [3.0e-5, 1.0e-3]}
    clip_range: {uniform: [0.1, 0.3]}
    n_epochs: {randint: [5, 21]}
grid:
  seed: [0, 1]
