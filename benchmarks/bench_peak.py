"""What a peak estimator adds to a batch's control period.

Batches of 256 cars (``BrakingBatch``, the path of every front-end) on each friction model,
moderate braking from 40 m/s (no car stops within the timed periods), without an
estimator, with ``"rls"`` and with ``"learned"`` (when its weights make one); the
variants are timed in alternation, ``--rounds`` rounds, best of each, and the ratio of
their time per car-period is printed: measured in one run, so that the shared box's drift
moves all of them alike.

    python benchmarks/bench_peak.py [--cars 256] [--periods 200] [--rounds 7]

Target: the estimator adds at most 20 % to the time per car-period at 256 cars.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from envs.batch import BrakingBatch
from envs.config import resolve_config
from envs.friction import SEED_MODELS, SURFACE_MODELS
from envs.peak_estimator import LearnedPeakEstimator

ACTION = -0.8  # pressure 0.1*p_max: moderate braking


def variants() -> list:
    """None, ``"rls"`` and ``"learned"`` where its weights file makes an estimator (one
    that cannot be made is left out, said on stdout)."""
    out = [None, "rls"]
    try:
        LearnedPeakEstimator()
    except ValueError as error:
        print(f"learned left out: {error}")
    else:
        out.append("learned")
    return out


def batch(model: str, estimator, cars: int) -> BrakingBatch:
    config = resolve_config({"friction_model": model, "theta": 1.0, "v0": 40.0,
                             "peak_estimator": estimator})
    return BrakingBatch(config, cars)


def time_periods(b: BrakingBatch, periods: int) -> float:
    """Seconds per car-period over ``periods`` periods from a fresh stop of every car."""
    for i in range(b.n):
        b.reset_car(i, np.random.default_rng(i))
    actions = b.load_actions(np.full((b.n, 1), ACTION))
    b.step(actions)  # the first call finds the compiled overload
    start = time.perf_counter()
    for _ in range(periods):
        b.step(actions)
    return (time.perf_counter() - start) / (periods * b.n)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cars", type=int, default=256)
    parser.add_argument("--periods", type=int, default=200)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args(argv)
    names = variants()
    print(f"{args.cars} cars, {args.periods} periods, best of {args.rounds} rounds; "
          f"us per car-period and ratio to no estimator")
    print(f"{'model':<22}" + "".join(f"{str(n):>12}" for n in names)
          + "".join(f"{str(n) + ' ratio':>16}" for n in names[1:]))
    ratios = {n: [] for n in names[1:]}
    for model in (*SEED_MODELS, *SURFACE_MODELS):
        batches = {n: batch(model, n, args.cars) for n in names}
        best = {n: np.inf for n in names}
        for _ in range(args.rounds):
            for n in names:
                best[n] = min(best[n], time_periods(batches[n], args.periods))
        row = f"{model:<22}" + "".join(f"{best[n] * 1e6:>12.3f}" for n in names)
        for n in names[1:]:
            ratios[n].append(best[n] / best[None])
            row += f"{best[n] / best[None]:>16.3f}"
        print(row, flush=True)
    for n, r in ratios.items():
        print(f"{n}: adds {100 * (np.mean(r) - 1):.1f} % on average, "
              f"{100 * (max(r) - 1):.1f} % at most (target 20 %)")


if __name__ == "__main__":
    main()
