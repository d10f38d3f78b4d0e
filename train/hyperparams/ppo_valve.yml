# The setup of the shipped policy ppo_valve (agents/policies/ppo_valve.json): PPO with a
# categorical head on discrete residual actions on peak_seeking's valves (agents.adapters):
# each period the agent lowers (0), keeps (1) or raises (2) the extremum seeker's slip
# target (a nudge of interface.rate per second and an offset of interface.offset), and
# the seeker's pressure reaches the dump/hold/build valves of the hydraulic modulator
# through the env's valve map. The warm start fits the categorical head to the seeker's own
# target (class 1) with label smoothing 0.3: probabilities (0.1, 0.8, 0.1). Otherwise as
# ppo.yml. Keys: ppo.yml's header. Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpPolicy
  env_kwargs: {action_mode: valve, actuator: hydraulic, reward_energy_weight: 1.0}
  interface:
    kind: residual
    rate: 0.1                               # [1/s]: 0.0005 of slip per 5 ms period at a = 2
    offset: 0.05                            # [-]: the tracked target's offset at a = 2
    scale_observations: true
    history: 3
  n_steps: 128
  batch_size: 1280
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  warm_start: {controller: peak_seeking, steps: 2000, epochs: 10, smoothing: 0.3}
  policy_kwargs: {net_arch: [64, 64]}
