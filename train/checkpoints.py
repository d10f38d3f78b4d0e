"""A training run's checkpoints: ``checkpoints/model_<steps>_steps.zip`` (SB3's
``CheckpointCallback`` with the prefix ``model``, and the checkpoint an interrupt saves),
with, for SAC and TD3, the replay buffer beside it (``model_replay_buffer_<steps>_steps.pkl``).

A checkpoint is *complete* when its zip holds SB3's ``data`` and ``policy.pth`` (one torn
by a crash mid-write can still look like a zip: the torch archive inside it ends like one)
and, where the run keeps a replay buffer, that buffer is a whole pickle. Only the standard
library is imported here.
"""

from __future__ import annotations

import re
import zipfile
from pathlib import Path

FOLDER = "checkpoints"
PREFIX = "model"  # CheckpointCallback's name_prefix
_STEPS = re.compile(rf"^{PREFIX}_(\d+)_steps\.zip$")


def checkpoint_path(run_dir: Path, steps: int) -> Path:
    """The checkpoint of ``steps`` steps in run folder ``run_dir``."""
    return Path(run_dir) / FOLDER / f"{PREFIX}_{steps}_steps.zip"


def replay_buffer_path(checkpoint: Path) -> Path:
    """The replay buffer saved beside ``checkpoint`` (``model_<steps>_steps.zip``)."""
    checkpoint = Path(checkpoint)
    steps = checkpoint.name.removeprefix(f"{PREFIX}_")
    return checkpoint.with_name(f"{PREFIX}_replay_buffer_{steps.removesuffix('.zip')}.pkl")


def complete_model(path: Path) -> bool:
    """Whether ``path`` is a whole SB3 model zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            return {"data", "policy.pth"} <= set(archive.namelist())
    except (zipfile.BadZipFile, OSError):
        return False


def complete_pickle(path: Path) -> bool:
    """Whether ``path`` is a whole pickle: it ends with pickle's STOP opcode."""
    try:
        with open(path, "rb") as fh:
            fh.seek(-1, 2)
            return fh.read(1) == b"."
    except OSError:
        return False


def complete_checkpoint(path: Path, replay_buffer: bool = False) -> bool:
    """Whether ``path`` is a complete checkpoint (module docstring); ``replay_buffer``:
    the run keeps one (SAC, TD3)."""
    return complete_model(path) and (not replay_buffer
                                     or complete_pickle(replay_buffer_path(path)))


def latest_checkpoint(run_dir: Path, replay_buffer: bool = False) -> Path | None:
    """The newest complete checkpoint of a run folder (or of its ``checkpoints/`` folder
    itself), None when it has none."""
    folder = Path(run_dir, FOLDER) if Path(run_dir, FOLDER).is_dir() else Path(run_dir)
    found = [(int(m.group(1)), p) for p in folder.glob(f"{PREFIX}_*_steps.zip")
             if (m := _STEPS.match(p.name))]
    for _, path in sorted(found, reverse=True):
        if complete_checkpoint(path, replay_buffer):
            return path
    return None
