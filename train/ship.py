"""Ship a trained model as a package policy, with its card.

    python -m train ship runs/ppo_s0/final_model.zip --name ppo [--overwrite]
        --command "python -m train train --algo ppo --seed 0 --timesteps 3000000 --out runs/ppo_s0"

Copies the model to ``agents/policies/<name>.zip`` and writes ``<name>.json``: the
algorithm, the command that reproduces it, its training steps and wall-clock time (from
the run folder's ``run.json`` and ``timing.json`` when present), its agent interface
(``agent_interface``: :mod:`agents.interfaces`), the env's action mode its actions are
for, the env config keys its observation needs (``env_kwargs``: ``{"peak_estimator":
"rls"}``), and its standard-suite figures measured here (in that mode): per
friction model mean and worst distance ratio and locked fraction, and the stopping
distance of every scenario (tests recompute one of them). A shipped policy of that name
is replaced only with ``--overwrite``.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import tempfile
from pathlib import Path

# agents and train.evaluate (the env, torch) are imported when a model is shipped, after
# the command's arguments are checked


def policies_dir() -> Path:
    """``agents.pretrained.POLICIES_DIR``, found without importing ``agents``."""
    return Path(importlib.util.find_spec("agents").origin).parent / "policies"


def check_name(name: str, overwrite: bool = False) -> None:
    """A ``ValueError`` in one line when a shipped policy ``name`` exists, unless
    ``overwrite``."""
    taken = [p.name for p in (policies_dir() / f"{name}.zip", policies_dir() / f"{name}.json")
             if p.exists()]
    if taken and not overwrite:
        raise ValueError(f"--name {name!r}: the package ships a policy of that name already "
                         f"({', '.join(taken)} in {policies_dir()}); give --overwrite to "
                         "replace it, or another name")


def ship(model: Path, name: str, command: str, overwrite: bool = False) -> dict:
    """Copy ``model`` into the package as ``name`` and write its card; returns the card.
    An existing shipped policy ``name`` is replaced only with ``overwrite``."""
    check_name(name, overwrite)
    from agents.pretrained import POLICIES_DIR

    from .evaluate import evaluate, load_policy, summarize

    if not model.is_file():
        raise ValueError(f"model {str(model)!r} does not exist")
    policy = load_policy(str(model), None)
    interface = getattr(policy, "interface", None)  # agents.policy.LearnedPolicy's
    algo = type(getattr(policy, "model", policy)).__name__.lower()
    with tempfile.TemporaryDirectory() as tmp:
        rows = evaluate([str(model)], "standard", Path(tmp), plots=False)
    summary = {s["friction_model"]: {"mean_ratio": s["mean_ratio"], "worst_ratio": s["worst_ratio"],
                                     "locked_fraction": s["locked_fraction"]}
               for s in summarize(rows)}
    run_dir = model.parent if (model.parent / "run.json").exists() else model.parent.parent
    run = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
    card = {
        "name": name, "algo": algo, "command": command, "source": model.name,
        "timesteps": run.get("timesteps"), "hyperparams": run.get("hyperparams"),
        "agent_interface": None if interface is None else interface.to_dict(),
        "action_mode": getattr(policy, "action_mode", None) or "pressure",
        "env_kwargs": getattr(policy, "env_kwargs", {}),
        "standard_suite": summary,
        "scenario_distance_m": {r["scenario"]: r["stopping_distance_m"] for r in rows},
    }
    timing = run_dir / "timing.json"
    if timing.exists():
        card["training"] = json.loads(timing.read_text())
    POLICIES_DIR.mkdir(exist_ok=True)
    shutil.copyfile(model, POLICIES_DIR / f"{name}.zip")
    (POLICIES_DIR / f"{name}.json").write_text(json.dumps(card, indent=2) + "\n")
    return card

