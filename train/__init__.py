"""Training and evaluation entry points."""

# The --algo names of ``python -m train train`` and the class of each
# (agents.pretrained.sb3_class); recurrent_ppo is sb3-contrib's.
ALGO_CLASSES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "recurrent_ppo": "RecurrentPPO"}
