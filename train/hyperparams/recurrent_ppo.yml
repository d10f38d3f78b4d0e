# sb3-contrib's RecurrentPPO (pip install "abs-smo-gym[recurrent]") per environment id,
# laid out like ppo.yml; "default" otherwise. The setup is PPO's default one (ppo.yml:
# residual actions on peak_seeking, scaled observations with their history) with an
# LSTM between the input and the actor's layers, so that the agent may remember what the
# friction curve did earlier in the stop. Keys: ppo.yml's header (but warm_start, PPO
# only). Measured results: docs/learning.md.
QuarterCarBraking-v0:
  n_envs: 40
  policy: MlpLstmPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  interface:
    kind: residual
    rate: 0.1                               # [1/s]
    offset: 0.05                            # [-]
    scale_observations: true
    history: 3
  n_steps: 128
  batch_size: 1280
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: {net_arch: [64, 64], log_std_init: -1.5, lstm_hidden_size: 64,
                  enable_critic_lstm: false}
default:
  n_envs: 8
  policy: MlpLstmPolicy
