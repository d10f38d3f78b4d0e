# The shipped PPO setup over three seeds, trained on the seed paper's three friction
# models and with each one held out of training; every trial is evaluated on the
# standard suite (those three models), where the held-out model is unseen. 48 cars: 4 in
# each of the 12 training groups, 6 in each of the 8 of a held-out run.
#   python -m train sweep --config train/sweeps/heldout.yml --out runs/sweep_heldout
algo: ppo
timesteps: 3000000
suite: standard
models: [lugre_dynamic, lugre_pseudo_static, parameter_based]
hyperparams:
  n_envs: 48
  batch_size: 1536          # 4 minibatches of the 128 x 48 steps
grid:
  seed: [0, 1, 2]
  held_out: [null, parameter_based, lugre_pseudo_static, lugre_dynamic]
