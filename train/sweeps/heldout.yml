# The shipped PPO setup over three seeds, trained on all three friction models and with
# each one held out of training; every trial is evaluated on the standard suite, where
# the held-out model is unseen:
#   python -m train sweep --config train/sweeps/heldout.yml --out runs/sweep_heldout
algo: ppo
timesteps: 3000000
suite: standard
grid:
  seed: [0, 1, 2]
  held_out: [null, parameter_based, lugre_pseudo_static, lugre_dynamic]
