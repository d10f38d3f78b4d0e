"""The seed study: several training runs of one setup against the baselines.

    python -m train.study --runs runs/ppo_s0 runs/ppo_s1 runs/ppo_s2 --out runs/study
        [--checkpoint final] [--suite standard] [--baselines slip_tracking ...] [--overwrite]
    python -m train.study --sweep runs/sweep [--sweep-config c0] --out runs/study

``--sweep`` takes the run folders of a sweep's finished trials (``python -m train sweep``;
:func:`train.sweep_report.sweep_runs`) of one configuration: ``--sweep-config``, or the
only one the sweep has.

Evaluates each run's model (``final_model.zip`` by default: no selection on any
evaluation) and the baselines with :func:`train.evaluate.evaluate` into ``OUT`` (its
files, plots included), then writes ``OUT/seeds.md`` and ``OUT/seeds.json``: per friction
model, the mean distance ratio of every run, their mean and spread (sample standard
deviation) and the worst episode over all runs, beside the baselines' figures. A
non-empty ``OUT`` is refused unless ``--overwrite``, which first removes these files
(the evaluation's and the seed table's) there; other files stay.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from .cli import MissingExtraError, overwrite_help, prepare_out, require_extras
from .sweep_report import sweep_runs

# train.evaluate (the env, torch) is imported when the study runs, after its --out is checked

CHECKPOINTS = {"final": "final_model.zip", "best": "best/best_model.zip"}
BASELINES = ("slip_tracking", "rule_based", "full_pressure")


def seed_table(rows: list[dict], runs: list[str], baselines: list[str]) -> dict:
    """``{model: {"runs": [mean ratio per run], "mean", "std", "worst", "locked_fraction",
    <baseline>: mean ratio}}`` over the evaluation rows, ``model`` ``all`` included."""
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
          baselines=BASELINES, overwrite: bool = False) -> dict:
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.study")
    runs = parser.add_mutually_exclusive_group(required=True)
    runs.add_argument("--runs", nargs="+", type=Path, help="training run folders")
    runs.add_argument("--sweep", type=Path, help="a sweep folder (python -m train sweep)")
    parser.add_argument("--sweep-config",
                        help="the sweep's configuration to study (c0, ...; default: its only one)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (refused when not empty, unless --overwrite)")
    parser.add_argument("--overwrite", action="store_true", help=overwrite_help("study"))
    parser.add_argument("--checkpoint", default="final", choices=sorted(CHECKPOINTS))
    parser.add_argument("--suite", default="standard")
    parser.add_argument("--baselines", nargs="*", default=list(BASELINES))
    args = parser.parse_args(argv)
    if args.sweep_config is not None and args.sweep is None:
        parser.error("--sweep-config needs --sweep")
    try:
        prepare_out(args.out, "study", overwrite=args.overwrite)
        require_extras("rl", what="python -m train.study")
        runs = args.runs or sweep_runs(args.sweep, args.sweep_config)
        study(runs, args.out, args.checkpoint, args.suite, args.baselines, args.overwrite)
    except (ValueError, MissingExtraError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: {args.out}/results.csv holds the episodes finished so far",
              file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
