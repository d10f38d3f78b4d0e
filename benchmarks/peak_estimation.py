"""The estimation table of a peak estimator (``train.peak_table.estimation_table``): the
slip error, friction shortfall and peak error of ``lambda_star_hat`` and ``mu_max_hat``
at 0.1, 0.3, 0.5 and 1 s after the onset and over the rest of the stop, on every seed
model (theta 1, 2.5, 4) and surface preset (theta 1) from 20 and 35 m/s, noise-free and
under 3 % wheel-speed noise, under each driving controller, and the re-convergence times
after the suites' road changes.

    python benchmarks/peak_estimation.py --estimator rls --out DIR [--quick]
        [--controllers slip_tracking peak_seeking] [--seed 0]
    python benchmarks/peak_estimation.py --estimator learned --out DIR --held-out
        --weights envs/peak_weights/learned_held_out.npz

``--weights`` gives ``learned`` the network of that file; ``--held-out`` keeps only the
steady stops on the roads the held-out model never saw (``train.peak_training.
held_out_roads``: Burckhardt's dry cobblestone and snow, every Magic Formula preset).

Writes ``DIR/estimation.md`` and ``DIR/estimation.csv`` incrementally: both are rewritten
after each rollout (one friction model under one controller), so that an interrupted run
leaves the stops done so far. ``--estimator`` takes several names; one that cannot be
made (``learned`` without ``envs/peak_weights/learned.npz``) is skipped with a message.
With several, each writes into ``DIR/<name>/``. Prints the table and the wall-clock.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from envs.peak_estimator import PEAK_ESTIMATORS, LearnedPeakEstimator
from train.peak_table import Case, estimation_table
from train.peak_training import HELD_OUT_PRESETS


def held_out_case(case: Case) -> bool:
    """Whether ``case`` is a steady stop on a road the held-out model never saw."""
    if case.change:
        return False
    return case.friction_model == "magic_formula" or (
        case.friction_model == "burckhardt" and case.surface in HELD_OUT_PRESETS)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--estimator", nargs="+", default=["rls"],
                        choices=sorted(PEAK_ESTIMATORS))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--quick", action="store_true",
                        help="two roads from 20 m/s and one road change")
    parser.add_argument("--controllers", nargs="+", default=None,
                        help="driving controllers (default: slip_tracking, peak_seeking and "
                             "peak_estimate_tracking where it exists)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--weights", type=Path, default=None,
                        help="the learned estimator's weights file (only with learned)")
    parser.add_argument("--held-out", action="store_true",
                        help="only the steady stops on the held-out model's unseen roads")
    args = parser.parse_args(argv)
    if args.weights is not None and args.estimator != ["learned"]:
        parser.error(f"--weights needs --estimator learned alone, got {args.estimator}")
    case_filter = held_out_case if args.held_out else None
    for name in args.estimator:
        out = args.out if len(args.estimator) == 1 else args.out / name
        start = time.perf_counter()
        estimator = name if args.weights is None else LearnedPeakEstimator(args.weights)
        text = estimation_table(estimator, out, controllers=args.controllers,
                                quick=args.quick, seed=args.seed, case_filter=case_filter)
        wall = time.perf_counter() - start
        if text is None:
            print(f"{name}: skipped (cannot be made; no weights?)")
            continue
        print(text)
        print(f"{name}: wall-clock {wall:.1f} s; wrote {out / 'estimation.md'} and "
              f"{out / 'estimation.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
