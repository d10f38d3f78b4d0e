"""The estimation table of a peak estimator (``train.peak_table.estimation_table``): the
slip error, friction shortfall and peak error of ``lambda_star_hat`` and ``mu_max_hat``
at 0.1, 0.3, 0.5 and 1 s after the onset and over the rest of the stop, on every seed
model (theta 1, 2.5, 4) and surface preset (theta 1) from 20 and 35 m/s, noise-free and
under 3 % wheel-speed noise, under each driving controller, and the re-convergence times
after the suites' road changes.

    python benchmarks/peak_estimation.py --estimator rls --out DIR [--quick]
        [--controllers slip_tracking peak_seeking] [--seed 0]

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

from envs.peak_estimator import PEAK_ESTIMATORS
from train.peak_table import estimation_table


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
    args = parser.parse_args(argv)
    for name in args.estimator:
        out = args.out if len(args.estimator) == 1 else args.out / name
        start = time.perf_counter()
        text = estimation_table(name, out, controllers=args.controllers, quick=args.quick,
                                seed=args.seed)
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
