# Seed study of the shipped PPO setup (train/hyperparams/ppo.yml) at the demo's budget,
# on the five built-in friction models (a sweep's default models, as train's):
#   python -m train sweep --config train/sweeps/seeds.yml --out runs/sweep_seeds
# Keys (train/sweep_config.py): algo, timesteps, suite (the metric's validation suite:
# mean distance ratio over its episodes, minimised), hyperparams (the keys of ppo.yml's
# header and SB3's arguments, train/spec.py) and env_kwargs (overrides for every trial),
# models, checkpoint_freq, eval_freq, and grid: seed (required), algo, held_out,
# env_kwargs, hyperparams (lists of values; a dotted key such as interface.rate sets one
# sub-key).
algo: ppo
timesteps: 400000
suite: standard
grid:
  seed: [0, 1, 2]
