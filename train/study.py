"""The seed study: several training runs of one setup against the baselines.

    python -m train study --runs runs/ppo_s0 runs/ppo_s1 runs/ppo_s2 --out runs/study
        [--checkpoint final] [--suite standard] [--baselines slip_tracking ...] [--overwrite]
    python -m train study --sweep runs/sweep [--sweep-config c0] --out runs/study

``--sweep`` takes the run folders of a sweep's finished trials (``python -m train sweep``;
:func:`train.sweep_report.sweep_runs`) of one configuration: ``--sweep-config``, or the
only one the sweep has.

Evaluates each run's model (``final_model.zip`` by default: no selection on any
evaluation) and the baselines (``STUDY_BASELINES`` by default) with
:func:`train.evaluate.evaluate` into ``OUT`` (its files, plots included), then writes
``OUT/seeds.md`` and ``OUT/seeds.json``: per friction model, the mean distance ratio of
every run, their mean and spread (sample standard deviation) and the worst episode over
all runs, beside the baselines' figures. A non-empty ``OUT`` is refused unless
``--overwrite``, which first removes these files (the evaluation's and the seed
table's) there; other files stay.
"""

from __future__ import annotations

import json
from pathlib import Path

from .cli import prepare_out

# numpy and train.evaluate (the env, torch) are imported when the study runs, after its
# --out is checked: ``python -m train`` reads the names below to build its parser

CHECKPOINTS = {"final": "final_model.zip", "best": "best/best_model.zip"}
STUDY_BASELINES = ("slip_tracking", "rule_based", "full_pressure")


def seed_table(rows: list[dict], runs: list[str], baselines: list[str]) -> dict:
    """``{model: {"runs": [mean ratio per run], "mean", "std", "worst", "locked_fraction",
    <baseline>: mean ratio}}`` over the evaluation rows, ``model`` ``all`` included."""
    import numpy as np

    models = sorted({r["friction_model"] for r in rows}) + ["all"]
    table = {}
    for m in models:
        pick = [r for r in rows if m == "all" or r["friction_model"] == m]
        per_run = [float(np.mean([r["distance_ratio"] for r in pick if r["policy"] == run]))
                   for run in runs]
        learned = [r for r in pick if r["policy"] in runs]
        entry = {
            "runs": per_run,
            "mean": float(np.mean(per_run)),
            "std": float(np.std(per_run, ddof=1)) if len(per_run) > 1 else 0.0,
            "worst": float(max(r["distance_ratio"] for r in learned)),
            "locked_fraction": float(max(r["locked_fraction"] for r in learned)),
        }
        for b in baselines:
            entry[b] = float(np.mean([r["distance_ratio"] for r in pick if r["policy"] == b]))
        table[m] = entry
    return table


def seed_markdown(table: dict, baselines: list[str]) -> str:
    head = ["friction_model", "per run", "mean ± std", "worst episode", "max locked fraction",
            *baselines]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m, e in table.items():
        cells = [m, ", ".join(f"{x:.3f}" for x in e["runs"]), f"{e['mean']:.3f} ± {e['std']:.3f}",
                 f"{e['worst']:.3f}", f"{e['locked_fraction']:.4f}",
                 *(f"{e[b]:.3f}" for b in baselines)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def study(runs: list[Path], out: Path, checkpoint: str = "final", suite: str = "standard",
          baselines=STUDY_BASELINES, overwrite: bool = False) -> dict:
    """Run the study (module docstring); returns the seed table. A non-empty ``out`` is
    refused unless ``overwrite`` (:func:`train.cli.prepare_out`)."""
    from .evaluate import evaluate, unique_labels

    out = prepare_out(out, "study", overwrite=overwrite)
    if checkpoint not in CHECKPOINTS:
        raise ValueError(f"unknown checkpoint {checkpoint!r}; valid: {sorted(CHECKPOINTS)}")
    models = [Path(r) / CHECKPOINTS[checkpoint] for r in runs]
    for path in models:
        if not path.is_file():
            raise ValueError(f"{str(path)!r} does not exist")
    specs = [str(p) for p in models]
    rows = evaluate(specs + list(baselines), suite, out, overwrite=True)  # its own files
    labels = unique_labels(specs + list(baselines))[: len(specs)]
    table = seed_table(rows, labels, list(baselines))
    (out / "seeds.json").write_text(json.dumps({"runs": [str(r) for r in runs],
                                                "checkpoint": checkpoint, "table": table},
                                               indent=2))
    text = ("Distance ratio to the ABS ideal, mean over the suite's episodes per "
            f"friction model; {len(runs)} runs ({checkpoint} models):\n\n"
            + seed_markdown(table, list(baselines)))
    (out / "seeds.md").write_text(text + "\n")
    print(text)
    return table

