# A smoke test of the sweep machinery (a minute on two cores, most of it start-up): two
# seeds of a tiny PPO on one friction model, pressure actions (no residual, observation
# scale nor history), evaluated on the 3-episode quick suite. Try a new machine or
# cluster (docs/cluster.md) with
#   python -m train sweep --config train/sweeps/smoke.yml --out runs/sweep_smoke [--address auto]
algo: ppo
timesteps: 1536
suite: quick
models: [parameter_based]
checkpoint_freq: 256
eval_freq: 1000000       # no periodic evaluation
hyperparams:
  n_envs: 4
  interface: null          # pressure actions: the SB3 model acts on the env directly
  n_steps: 64
  batch_size: 64
  n_epochs: 1
  policy_kwargs: {net_arch: [8]}
grid:
  seed: [0, 1]
