"""A sweep folder's records and tables: ``trials/<name>.json`` (one per finished or failed
trial), ``sweep.csv`` (one row per trial) and ``sweep.md`` (per configuration: mean ±
sample standard deviation over its seeds, and each seed). Read by ``train.study``
(:func:`sweep_runs`); never imports Ray.
"""

from __future__ import annotations

import csv
import json
import os
from pathlib import Path

import numpy as np

CSV_COLUMNS = ("trial", "config", "settings", "algo", "seed", "held_out", "status",
               "distance_ratio", "wall_s", "suite", "timesteps", "run_dir", "hyperparams",
               "env_kwargs", "error")


def record_path(out: Path, name: str) -> Path:
    return Path(out) / "trials" / f"{name}.json"


def write_record(out: Path, record: dict) -> None:
    """Write a trial's record atomically (a reader never sees half a file)."""
    path = record_path(out, record["name"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".json.{os.getpid()}")
    tmp.write_text(json.dumps(record, indent=2))
    os.replace(tmp, path)


def read_record(out: Path, name: str) -> dict | None:
    path = record_path(out, name)
    return json.loads(path.read_text()) if path.is_file() else None


def read_records(out: Path) -> list[dict]:
    """Every trial record of a sweep folder, in trial order (configuration, then seed)."""
    records = [json.loads(p.read_text()) for p in sorted((Path(out) / "trials").glob("*.json"))]
    return sorted(records, key=lambda r: (r.get("order", 0), r["config"], r["seed"]))


def _row(record: dict) -> dict:
    ratio = record.get("distance_ratio")
    return {
        "trial": record["name"], "config": record["config"], "settings": record["settings"],
        "algo": record["algo"], "seed": record["seed"],
        "held_out": "+".join(record["held_out"]) or "none", "status": record["status"],
        "distance_ratio": "" if ratio is None else f"{ratio:.6f}",
        "wall_s": "" if record.get("wall_s") is None else f"{record['wall_s']:.1f}",
        "suite": record["suite"], "timesteps": record["timesteps"],
        "run_dir": f"runs/{record['name']}", "hyperparams": json.dumps(record["hyperparams"]),
        "env_kwargs": json.dumps(record["env_kwargs"]), "error": record.get("error", ""),
    }


def config_table(records: list[dict], best_first: bool = False) -> list[dict]:
    """Per configuration: its settings, the finished seeds and their metric, mean and sample
    standard deviation, wall-clock per trial, and the failed seeds; in configuration order,
    or by mean metric (``best_first``)."""
    table: dict[str, dict] = {}
    for r in records:
        entry = table.setdefault(r["config"], {"config": r["config"], "settings": r["settings"],
                                               "algo": r["algo"], "seeds": [], "ratios": [],
                                               "wall_s": [], "failed": []})
        if r["status"] == "finished":
            entry["seeds"].append(r["seed"])
            entry["ratios"].append(r["distance_ratio"])
            entry["wall_s"].append(r["wall_s"])
        else:
            entry["failed"].append(r["seed"])
    for e in table.values():
        e["mean"] = float(np.mean(e["ratios"])) if e["ratios"] else None
        e["std"] = float(np.std(e["ratios"], ddof=1)) if len(e["ratios"]) > 1 else None
    rows = list(table.values())
    if best_first:
        rows.sort(key=lambda e: (e["mean"] is None, e["mean"] or 0.0))
    return rows


def sweep_markdown(records: list[dict], header: str, best_first: bool = False) -> str:
    head = ("config", "settings", "algo", "seeds", "mean ± std", "per seed",
            "wall-clock per trial [s]", "failed seeds")
    lines = [header, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in config_table(records, best_first):
        if e["mean"] is None:
            summary = "-"
        elif e["std"] is None:
            summary = f"{e['mean']:.3f}"
        else:
            summary = f"{e['mean']:.3f} ± {e['std']:.3f}"
        cells = [e["config"], e["settings"], e["algo"].upper(),
                 ", ".join(str(s) for s in e["seeds"]) or "-", summary,
                 ", ".join(f"{x:.3f}" for x in e["ratios"]) or "-",
                 ", ".join(f"{w:.0f}" for w in e["wall_s"]) or "-",
                 ", ".join(str(s) for s in e["failed"]) or "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_tables(out: Path, records: list[dict], header: str, best_first: bool = False) -> str:
    """Write ``sweep.csv`` and ``sweep.md`` from the records; returns the Markdown."""
    out = Path(out)
    with open(out / "sweep.csv.tmp", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        writer.writeheader()
        writer.writerows(_row(r) for r in records)
    os.replace(out / "sweep.csv.tmp", out / "sweep.csv")
    text = sweep_markdown(records, header, best_first)
    (out / "sweep.md").write_text(text + "\n")
    return text


def sweep_runs(folder: Path, config: str | None = None) -> list[Path]:
    """The run folders of a sweep's finished trials (from its ``sweep.csv``), of one
    configuration: ``config``, or the only one the sweep has."""
    folder = Path(folder)
    path = folder / "sweep.csv"
    if not path.is_file():
        raise ValueError(f"{str(folder)!r} is not a sweep folder (no sweep.csv)")
    with open(path, newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == "finished"]
    configs = list(dict.fromkeys(r["config"] for r in rows))
    if not configs:
        raise ValueError(f"the sweep in {str(folder)!r} has no finished trial")
    if config is None:
        if len(configs) > 1:
            raise ValueError(f"the sweep in {str(folder)!r} has {len(configs)} configurations "
                             f"({', '.join(configs)}); choose one with --sweep-config")
        config = configs[0]
    if config not in configs:
        raise ValueError(f"the sweep in {str(folder)!r} has no finished trial of configuration "
                         f"{config!r}; it has {configs}")
    return [folder / r["run_dir"] for r in rows if r["config"] == config]
