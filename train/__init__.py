"""Training and evaluation entry points."""

# The --algo names of ``python -m train train`` and the class of each
# (agents.pretrained.sb3_class); recurrent_ppo is sb3-contrib's.
ALGO_CLASSES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "recurrent_ppo": "RecurrentPPO"}


def check_torch_threads(threads) -> int:
    """``threads`` (``--torch-threads``: torch's CPU threads) as an int >= 1, else a
    ``ValueError`` naming the value."""
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"--torch-threads must be >= 1, got {threads!r}")
    return threads
