"""What every experiment command does first, before any heavy import or numba compiling:
the check of its output folder (:func:`prepare_out`) and of the installed extras
(:func:`require_extras`). This module imports only the standard library, so that a
refused ``--out`` or a missing extra is said within a fraction of a second.

A command never writes into a non-empty ``--out`` unless told to: ``--overwrite`` first
removes that command's own outputs there (:data:`OUTPUTS`: its files and folders, so that
nothing of an earlier run mixes with the new one) and leaves every other file alone;
``--resume`` (``train``, ``sweep``) continues the run or sweep the folder holds.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
from dataclasses import dataclass
from pathlib import Path

# The names argparse offers before the env is imported (importing it loads numba and, on
# an empty cache, compiles for seconds); tests/test_cli.py checks them against
# envs.actions.ACTION_MODES and train.scenarios.SUITES.
ACTION_MODE_NAMES = ("pressure", "pressure_rate", "valve")
SUITE_NAMES = ("standard", "quick", "surfaces", "demo")


@dataclass(frozen=True)
class Outputs:
    """What a command writes into its ``--out``: ``files`` and ``folders`` by name, and
    ``named_in_run_json`` for the paper command's figures, whose names its earlier
    ``run.json`` lists (a scenario's ``<name>.png``, a model's ``mu_<model>.png``)."""

    files: tuple[str, ...] = ()
    folders: tuple[str, ...] = ()
    named_in_run_json: bool = False

    def paths(self, out: Path) -> list[Path]:
        """The outputs of an earlier run that exist in ``out``."""
        found = [out / n for n in self.files if (out / n).is_file()]
        found += [out / n for n in self.folders if (out / n).is_dir()]
        if self.named_in_run_json:
            found += [p for p in _paper_figures(out) if p.is_file()]
        return found

    def describe(self) -> str:
        """The outputs in words, for ``--help`` and messages."""
        names = [*self.files, *(f"{n}/" for n in self.folders)]
        if self.named_in_run_json:
            names.append("the figures run.json names")
        return ", ".join(names)


def _paper_figures(out: Path) -> list[Path]:
    try:
        info = json.loads((out / "run.json").read_text())
        names = [s["name"] for s in info["scenarios"]]
        models = info["args"]["models"]
    except (OSError, ValueError, KeyError, TypeError):
        return []
    return [out / f"{n}.png" for n in names] + [out / f"mu_{m}.png" for m in models]


EVALUATE = Outputs(files=("run.json", "results.csv", "summary.csv", "summary.md",
                          "observer.csv", "distance_ratio.png", "estimation.md",
                          "estimation.csv"), folders=("traces",))
OUTPUTS = {
    "train": Outputs(files=("run.json", "timing.json", "warm_start.json", "final_model.zip"),
                     folders=("checkpoints", "best", "eval", "tb")),
    "evaluate": EVALUATE,
    "demo": Outputs(folders=("train", "evaluation")),
    "paper": Outputs(files=("run.json", "convergence.csv", "convergence.md"),
                     folders=("traces",), named_in_run_json=True),
    "sweep": Outputs(files=("sweep.yml", "sweep.json", "sweep.csv", "sweep.md"),
                     folders=("runs", "trials", "ray")),
    "study": Outputs(files=(*EVALUATE.files, "seeds.json", "seeds.md"),
                     folders=EVALUATE.folders),
    "peak-estimator": Outputs(files=("run.json", "data.npz", "held_out_data.npz",
                                     "learned.npz", "learned_held_out.npz", "metrics.json")),
}
# what a sweep whose start failed before Ray Tune ran leaves (no ray/tune): reused
SWEEP_UNSTARTED = ("sweep.yml", "sweep.json", "ray")


def overwrite_help(command: str) -> str:
    """The ``--overwrite`` help of ``command``: what it removes first."""
    return (f"write into a non-empty --out: first remove this command's own outputs there "
            f"({OUTPUTS[command].describe()}); other files are kept")


def check_folder(out: Path, flag: str = "--out") -> Path:
    """``out`` as a ``Path`` if it is, or can become, a folder; else a ``ValueError`` in
    one line (a file, or a file on its way)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {str(out)!r} is a file, not a folder; give a folder (it is "
                         "created when missing)")
    for parent in out.parents:
        if parent.exists() and not parent.is_dir():
            raise ValueError(f"{flag} {str(out)!r}: {str(parent)!r} is a file, not a folder")
    return out


def sweep_unstarted(out: Path) -> bool:
    """Whether ``out`` holds only what a sweep whose start failed before Ray Tune ran
    leaves (``SWEEP_UNSTARTED``, without ``ray/tune``): such a folder is reused."""
    out = Path(out)
    return (out.is_dir() and any(out.iterdir()) and not (out / "ray" / "tune").exists()
            and all(p.name in SWEEP_UNSTARTED for p in out.iterdir()))


def prepare_out(out: Path, command: str, overwrite: bool = False, resume: bool = False,
                resume_hint: str | None = None) -> Path:
    """Check ``command``'s output folder ``out`` before anything else runs, and return it.

    A missing or empty folder is fine (nothing is created here). A non-empty one is
    refused with a ``ValueError`` in one line, unless ``resume`` (it is kept as it is) or
    ``overwrite`` (``command``'s own outputs in it, :data:`OUTPUTS`, are removed; other
    files stay). ``resume_hint``: how to continue what the folder holds, named in the
    refusal (``"--resume CKPT to continue a run"``)."""
    out = check_folder(out)
    if overwrite and resume:
        raise ValueError("--overwrite and --resume exclude each other: --resume continues "
                         "the run in --out, --overwrite replaces it")
    if resume or not out.is_dir():
        return out
    entries = sorted(p.name for p in out.iterdir())
    if not entries:
        return out
    if not overwrite:
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        also = f", {resume_hint}" if resume_hint else ""
        raise ValueError(f"--out {str(out)!r} is not empty ({shown}); give --overwrite to "
                         f"replace the {command} command's files there{also}, or another "
                         "folder")
    clear_outputs(out, command)
    return out


def clear_outputs(out: Path, command: str) -> None:
    """Remove ``command``'s own outputs from ``out`` (a function writing its files anew
    there calls it first, so that no file of an earlier run stays beside them)."""
    for path in OUTPUTS[command].paths(Path(out)):
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()


# ---------------------------------------------------------------- the installed extras

RL = ("stable_baselines3", "torch", "yaml", "tqdm")  # the rl extra's modules the commands use
EXTRAS = {"rl": RL, "recurrent": ("sb3_contrib",), "sweep": ("ray",)}


class MissingExtraError(Exception):
    """An extra a command needs is not installed; ``str()`` is the one line to print."""


def missing_module(names) -> str | None:
    """The first of the top-level modules ``names`` that cannot be imported, found
    without importing any of them; None when all are there."""
    for name in names:
        try:
            found = importlib.util.find_spec(name) is not None
        except (ImportError, ValueError):
            found = False
        if not found:
            return name
    return None


def require_extras(extra: str, what: str = "this command", modules=None) -> None:
    """Raise :class:`MissingExtraError` naming the pip command of ``extra`` (:data:`EXTRAS`)
    when one of its modules (or of ``modules``, the ones the command needs) is missing."""
    name = missing_module(EXTRAS[extra] if modules is None else modules)
    if name is not None:
        raise MissingExtraError(extra_message(extra, name, what))


def extra_message(extra: str, module: str, what: str = "this command") -> str:
    return (f"{what} needs {module}, which is not installed: pip install "
            f"\"abs-smo-gym[{extra}]\"")


def extra_of(module: str | None) -> str | None:
    """The extra that provides top-level module ``module`` (a ``ModuleNotFoundError``'s
    ``name``), or None."""
    root = (module or "").split(".")[0]
    return next((e for e, names in EXTRAS.items() if root in names), None)
