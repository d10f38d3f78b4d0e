"""Closed-loop tables of the peak-estimate-tracking controller against the baselines.

For the suites ``standard`` and ``surfaces`` (:mod:`train.scenarios`), every baseline
(``slip_tracking``, ``peak_seeking``, ``rule_based``, ``peak_tracking_oracle``,
``full_pressure``) runs once without a peak estimator (an estimator changes no bit of
theirs: :func:`check_baselines_unchanged`), and ``peak_estimate_tracking`` runs with each
variant of ``VARIANTS``: ``peak_estimator="rls"``, ``"learned"`` (only where
``envs/peak_weights/learned.npz`` exists) and the truth ablation ``peak_estimator="rls",
observation="truth"``, where the peak slots hold the true ``lambda*`` and the controller
also sees the true slip and friction (what perfect estimation and observation give).
Each run is one :func:`train.evaluate.evaluate` call into ``OUT/<suite>/<variant>/``; its
``summary.csv`` (per policy over all stops: mean and worst distance ratio to the ABS
ideal, locked fraction) makes one row of the table, rewritten to ``OUT/closed_loop.md``
and printed as each run ends. The gap is ``100*(mean ratio / oracle's mean ratio - 1)``
[%] per suite.

    python benchmarks/peak_control.py --out runs/peak_control [--suites standard surfaces]
        [--overwrite]
    python benchmarks/peak_control.py --tune --out runs/peak_tune

``--tune`` runs the grid ``TUNE_GRID`` of the controller's parameters on ``tuning_stops``
(speeds and roads that neither suite has) beside the oracle, and writes
``OUT/tune.csv`` (one row per setting, appended as they finish).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.controllers import PeakEstimateTracking  # noqa: E402
from envs.config import resolve_config  # noqa: E402
from envs.friction import SEED_MODELS, SURFACE_MODELS, surfaces  # noqa: E402
from envs.peak_estimator import LearnedPeakEstimator  # noqa: E402
from train.evaluate import evaluate, run_episode  # noqa: E402
from train.scenarios import SURFACES_MAX_TIME, Scenario  # noqa: E402

BASELINES = ("slip_tracking", "peak_seeking", "rule_based", "peak_tracking_oracle",
             "full_pressure")
CONTROLLER = "peak_estimate_tracking"
ORACLE = "peak_tracking_oracle"
VARIANTS = {  # name: the env keys set on every stop of the suite
    "rls": {"peak_estimator": "rls"},
    "learned": {"peak_estimator": "learned"},
    "truth": {"peak_estimator": "rls", "observation": "truth"},
}
SUITES = ("standard", "surfaces")
TUNE_GRID = {"base_margin": (0.0, -0.01), "std_gain": (0.0, 0.5), "target_rate": (1.0, 2.0),
             "dither": (0.0, 0.012, 0.019), "dither_period": (0.4, 0.8)}


def tuning_stops() -> list[Scenario]:
    """Stops that neither suite has: every surface preset from 27 m/s, theta 1, and the
    seed models at theta 1.5 and 3 from 32 m/s (17 stops)."""
    out = [Scenario(f"{model}_{preset}_v27", model, 1.0, 27.0, surface=preset,
                    max_time=SURFACES_MAX_TIME)
           for model in SURFACE_MODELS for preset in surfaces(model)]
    out += [Scenario(f"{model}_theta{theta:g}_v32", model, theta, 32.0)
            for model in SEED_MODELS for theta in (1.5, 3.0)]
    return out


def stop_ratio(scenario: Scenario, spec: str, env_kwargs: dict, **params) -> dict:
    """One stop of ``spec`` (a controller name; with ``params``, a
    :class:`PeakEstimateTracking` of those parameters made for the stop's resolved
    config); its metrics row (:func:`train.evaluate.run_episode`)."""
    if params:
        config = resolve_config({**scenario.config(), **env_kwargs})
        policy = PeakEstimateTracking(config, **params)
        return run_episode("tuned", scenario, 0, "tuned", policy, env_kwargs=env_kwargs)[0]
    return run_episode(spec, scenario, 0, env_kwargs=env_kwargs)[0]


def tune(out: Path) -> None:
    """The grid ``TUNE_GRID`` on :func:`tuning_stops` (module doc)."""
    out.mkdir(parents=True, exist_ok=True)
    stops = tuning_stops()
    rls = VARIANTS["rls"]
    start = time.perf_counter()
    oracle = np.array([stop_ratio(s, ORACLE, {})["distance_ratio"] for s in stops])
    slip = np.array([stop_ratio(s, "slip_tracking", {})["distance_ratio"] for s in stops])
    print(f"oracle mean {oracle.mean():.5f}, slip_tracking mean {slip.mean():.5f} "
          f"({time.perf_counter() - start:.0f} s)", flush=True)
    keys = list(TUNE_GRID)
    path = out / "tune.csv"
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([*keys, "mean_ratio", "worst_ratio", "mean_gap_pct", "worst_gap_pct",
                         "locked_fraction"])
        writer.writerow(["oracle", "", "", oracle.mean(), oracle.max(), 0.0, 0.0, ""])
        grid = list(itertools.product(*TUNE_GRID.values()))
        for k, values in enumerate(grid):
            params = dict(zip(keys, values, strict=True))
            rows = [stop_ratio(s, CONTROLLER, rls, **params) for s in stops]
            ratio = np.array([r["distance_ratio"] for r in rows])
            gap = 100.0 * (ratio / oracle - 1.0)
            locked = float(np.mean([r["locked_fraction"] for r in rows]))
            writer.writerow([*values, ratio.mean(), ratio.max(), gap.mean(), gap.max(), locked])
            fh.flush()
            print(f"[{k + 1}/{len(grid)}] {params}: mean {ratio.mean():.5f}, gap mean "
                  f"{gap.mean():+.3f} %, worst {gap.max():+.3f} %, locked {locked:.4f} "
                  f"({time.perf_counter() - start:.0f} s)", flush=True)
    print(f"wrote {path}")


def check_baselines_unchanged(scenario_name: str = "burckhardt_dry_asphalt_v35") -> None:
    """Every baseline's stop on ``scenario_name`` (of ``surfaces``) with
    ``peak_estimator="rls"`` has the distance of the stop without one, to the bit."""
    from train.scenarios import get_suite

    scenario = next(s for s in get_suite("surfaces") if s.name == scenario_name)
    for spec in BASELINES:
        plain = run_episode(spec, scenario, 0)[0]["stopping_distance_m"]
        with_rls = run_episode(spec, scenario, 0, env_kwargs=VARIANTS["rls"])[0]
        if with_rls["stopping_distance_m"] != plain:
            raise AssertionError(f"{spec}: {with_rls['stopping_distance_m']!r} m with the "
                                 f"estimator, {plain!r} m without")
    print(f"the baselines' stops on {scenario_name} are the same to the bit with "
          f"peak_estimator='rls'", flush=True)


def read_summary(path: Path) -> dict[str, dict]:
    """The ``friction_model == "all"`` rows of an evaluation's ``summary.csv`` by policy."""
    with open(path, newline="") as fh:
        return {r["policy"]: r for r in csv.DictReader(fh) if r["friction_model"] == "all"}


def table(results: dict[tuple[str, str], dict], suites: tuple[str, ...]) -> str:
    """The Markdown table of ``results`` ({(suite, variant): summary rows by policy})."""
    rows: dict[str, dict[str, dict]] = {}
    for (suite, variant), summary in results.items():
        for policy, r in summary.items():
            label = policy if variant == "baselines" else f"{policy} ({variant})"
            rows.setdefault(label, {})[suite] = r
    head = ["policy"]
    for suite in suites:
        head += [f"{suite} mean", f"{suite} worst", f"{suite} locked",
                 f"{suite} gap to oracle [%]"]
    lines = ["| " + " | ".join(head) + " |", "|---|" + "---:|" * (len(head) - 1)]
    for label, by_suite in rows.items():
        cells = [label]
        for suite in suites:
            r = by_suite.get(suite)
            oracle = results.get((suite, "baselines"), {}).get(ORACLE)
            if r is None:
                cells += ["-"] * 4
                continue
            mean = float(r["mean_ratio"])
            gap = (f"{100.0 * (mean / float(oracle['mean_ratio']) - 1.0):+.2f}"
                   if oracle else "-")
            cells += [f"{mean:.4f}", f"{float(r['worst_ratio']):.4f}",
                      f"{float(r['locked_fraction']):.4f}", gap]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--suites", nargs="+", default=list(SUITES), choices=SUITES)
    parser.add_argument("--overwrite", action="store_true")
    parser.add_argument("--tune", action="store_true")
    args = parser.parse_args(argv)
    if args.tune:
        tune(args.out)
        return
    check_baselines_unchanged()
    variants = {"baselines": (list(BASELINES), {})}
    for name, keys in VARIANTS.items():
        if name == "learned" and not LearnedPeakEstimator.WEIGHTS.is_file():
            print(f"no {LearnedPeakEstimator.WEIGHTS}: the 'learned' variant is left out",
                  flush=True)
            continue
        variants[name] = ([CONTROLLER], keys)
    suites = tuple(args.suites)
    results: dict[tuple[str, str], dict] = {}
    args.out.mkdir(parents=True, exist_ok=True)
    for suite in suites:
        for name, (policies, keys) in variants.items():
            start = time.perf_counter()
            folder = args.out / suite / name
            print(f"{suite} / {name}: {policies} with {keys}", flush=True)
            evaluate(policies, suite, folder, plots=False, overwrite=args.overwrite,
                     env_kwargs=keys)
            results[(suite, name)] = read_summary(folder / "summary.csv")
            print(f"{suite} / {name}: {time.perf_counter() - start:.1f} s", flush=True)
            text = table(results, suites)
            (args.out / "closed_loop.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
