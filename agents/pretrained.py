"""Learned policies as policies of the plain env, and the policies shipped in the package.

The shipped policies lie in ``agents/policies/<name>.zip`` (SB3 format), each with a
``<name>.json`` card: the training command that reproduces it and its measured results.
"""

from __future__ import annotations

import json
from pathlib import Path

from .pressure_rate import RateInterface

POLICIES_DIR = Path(__file__).parent / "policies"


def as_env_policy(model):
    """An SB3 model as a policy of ``QuarterCarBraking-v0``: through its saved
    :class:`~agents.pressure_rate.RateInterface` (``rate_interface`` attribute) when it was
    trained on rate actions, else the model itself."""
    interface = getattr(model, "rate_interface", None)
    return model if interface is None else RateInterface.from_dict(interface).policy(model)


def pretrained_names() -> list[str]:
    """Names of the shipped policies (``load_pretrained`` accepts these)."""
    return sorted(p.stem for p in POLICIES_DIR.glob("*.zip"))


def pretrained_card(name: str) -> dict:
    """The shipped policy's card: training command, algorithm, results."""
    return json.loads(_path(name, ".json").read_text())


def load_pretrained(name: str = "ppo"):
    """A shipped policy, ready for ``QuarterCarBraking-v0`` (default config): an object
    with SB3's ``predict(observation, state=None, episode_start=None,
    deterministic=True)`` returning pressure actions, for one observation or a batch."""
    import stable_baselines3 as sb3

    card = pretrained_card(name)
    model = getattr(sb3, card["algo"].upper()).load(_path(name, ".zip"), device="cpu")
    return as_env_policy(model)


def _path(name: str, suffix: str) -> Path:
    path = POLICIES_DIR / f"{name}{suffix}" if isinstance(name, str) else None
    if path is None or not path.is_file():
        raise ValueError(f"no shipped policy {name!r}; available: {pretrained_names()}")
    return path
