"""Learned policies as policies of the plain env, and the policies shipped in the package.

The shipped policies lie in ``agents/policies/<name>.zip`` (SB3 format), each with a
``<name>.json`` card: the training command that reproduces it and its measured results.
:func:`load_sb3_model` loads a saved PPO, SAC, TD3 or RecurrentPPO (sb3-contrib) model,
telling which it is from the file itself.
"""

from __future__ import annotations

import json
import re
import zipfile
from pathlib import Path

from .interfaces import saved_interface
from .policy import LearnedPolicy

POLICIES_DIR = Path(__file__).parent / "policies"


def as_env_policy(model, env=None):
    """An SB3 model as a policy of ``QuarterCarBraking-v0``: a
    :class:`~agents.policy.LearnedPolicy` through its saved interface (the
    ``agent_interface`` attribute, or ``rate_interface`` of older models:
    :mod:`agents.interfaces`) when it was trained on one, made for ``env`` (whose resets
    clear its memory: :mod:`agents.episodes`), else the model itself."""
    interface = saved_interface(model)
    return model if interface is None else LearnedPolicy(model, interface, env)


SB3_ALGOS = ("PPO", "SAC", "TD3", "RecurrentPPO")
_EXPECTED = ("expected a PPO, SAC, TD3 or RecurrentPPO (sb3-contrib) model saved by "
             "stable-baselines3 (model.save)")
_RECURRENT_POLICIES = "sb3_contrib.common.recurrent"  # the module of RecurrentPPO's policies


def sb3_class(algo: str):
    """The class of ``algo`` (one of :data:`SB3_ALGOS`): stable-baselines3's, or
    sb3-contrib's ``RecurrentPPO``, an optional dependency (``pip install
    "abs-smo-gym[recurrent]"``), a ``ValueError`` saying so when it is missing."""
    if algo not in SB3_ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {list(SB3_ALGOS)}")
    if algo == "RecurrentPPO":
        try:
            from sb3_contrib import RecurrentPPO
        except ImportError:
            raise ValueError("RecurrentPPO needs sb3-contrib: pip install "
                             "\"abs-smo-gym[recurrent]\"") from None
        return RecurrentPPO
    import stable_baselines3 as sb3

    return getattr(sb3, algo)


def sb3_algorithm(path) -> str:
    """Which of :data:`SB3_ALGOS` saved the ``.zip`` at ``path``, read from its ``data``
    member (the hyperparameters only that algorithm has); a ``ValueError`` otherwise,
    saying in one line what the file is and what is expected."""
    name = str(path)
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{name!r} is not a zip archive; {_EXPECTED}")
    try:
        with zipfile.ZipFile(path) as archive:
            members = set(archive.namelist())
            missing = [m for m in ("data", "policy.pth") if m not in members]
            if missing:
                shown = ", ".join(sorted(members)[:5]) + (", ..." if len(members) > 5 else "")
                raise ValueError(
                    f"{name!r} is a zip archive without stable-baselines3's "
                    f"{' and '.join(missing)} (it holds {shown or 'nothing'}); {_EXPECTED}"
                )
            raw = archive.read("data")
    except (zipfile.BadZipFile, OSError) as err:
        raise ValueError(f"{name!r} is a damaged zip archive ({_one_line(err)}); "
                         f"{_EXPECTED}") from None
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError):
        data = None
    if not isinstance(data, dict):
        raise ValueError(f"{name!r} is a zip archive whose 'data' is not stable-baselines3's "
                         f"JSON; {_EXPECTED}")
    policy = data.get("policy_class")
    module = str(policy.get("__module__", "")) if isinstance(policy, dict) else ""
    if "clip_range" in data and "n_steps" in data:
        return "RecurrentPPO" if module.startswith(_RECURRENT_POLICIES) else "PPO"
    if "target_policy_noise" in data:
        return "TD3"
    if "target_entropy" in data:
        return "SAC"
    init = str(policy.get("__init__", "")) if isinstance(policy, dict) else ""
    match = re.search(r"<function (\w+)\.__init__", init)  # how SB3 serialises the class
    kind = f" (policy class {match.group(1)})" if match else ""
    raise ValueError(f"{name!r} is a stable-baselines3 model of another algorithm{kind}; "
                     f"{_EXPECTED}")


def load_sb3_model(path, **kwargs):
    """The SB3 model saved at ``path``, loaded by the class of :func:`sb3_algorithm`
    (on the CPU unless ``device`` is given); a ``ValueError`` in one line when the file
    is not such a model or cannot be loaded."""
    algo = sb3_algorithm(path)
    cls = sb3_class(algo)
    kwargs.setdefault("device", "cpu")
    try:
        return cls.load(path, **kwargs)
    except Exception as err:  # noqa: BLE001 - whatever torch or SB3 raise, said in one line
        raise ValueError(f"{str(path)!r} is a {algo} model that stable-baselines3 cannot "
                         f"load: {type(err).__name__}: {_one_line(err)}") from err


def _one_line(err: BaseException, limit: int = 300) -> str:
    text = " ".join(str(err).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def pretrained_names() -> list[str]:
    """Names of the shipped policies (``load_pretrained`` accepts these)."""
    return sorted(p.stem for p in POLICIES_DIR.glob("*.zip"))


def pretrained_card(name: str) -> dict:
    """The shipped policy's card: training command, algorithm, results."""
    return json.loads(_path(name, ".json").read_text())


def load_pretrained(name: str = "ppo", env=None):
    """A shipped policy, ready for ``QuarterCarBraking-v0``: an object with SB3's
    ``predict(observation, state=None, episode_start=None, deterministic=True)``, for one
    observation or a batch, returning the actions of its ``action_mode`` (the card's
    too): pressure actions for the default config, valve actions for an env made with
    ``action_mode="valve", actuator="hydraulic"`` (``"ppo_valve"``). Its env needs the
    card's ``env_kwargs`` (``{"peak_estimator": "rls"}``: the observation it was trained
    on; ``policy.env_kwargs`` too): made for an env without them, or given another
    observation, it says so in one line.

    Its memory (input history, the seeker's state) belongs to one stop. Made for ``env``
    (a single env, the native vector env or the SB3 adapter), it learns of that env's
    resets and autoresets itself, so a plain loop over stops needs nothing else; without
    ``env``, ``predict`` needs ``episode_start`` (SB3's convention) and raises
    ``ValueError`` without it (:mod:`agents.episodes`)."""
    pretrained_card(name)  # the shipped policy exists, with its card
    return as_env_policy(load_sb3_model(_path(name, ".zip")), env)


def _path(name: str, suffix: str) -> Path:
    path = POLICIES_DIR / f"{name}{suffix}" if isinstance(name, str) else None
    if path is None or not path.is_file():
        raise ValueError(f"no shipped policy {name!r}; available: {pretrained_names()}")
    return path
