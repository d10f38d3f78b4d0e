"""Cost of one control period of the compiled core, against a pure-Python loop.

Prints, measured in one run: microseconds per vehicle-period for one car and for a batch
of 256 (default steps: 5 ms control period, 0.5 ms physics step), with the observer off
and on, for every built-in friction model; vehicle-periods per second; and the ratio to a
pure-Python loop of the same maths (`benchmarks/python_reference.py`). Then the surface
models (Burckhardt, Magic Formula) against `lugre_pseudo_static` in a batch of 256,
observer on, timed in alternation (`--rounds` rounds, best of each): the ratio of their
periods per second.

    python benchmarks/bench_core.py [--periods 400] [--repeats 20] [--rounds 15]

The shared box's speed drifts by up to 2 x over minutes (a neighbour's load), which
moves every absolute figure with it; the pure-Python reference's time, printed per
model, shows the state the box was in.

Targets: one vehicle-period under 2 us inside the core; a batch of 256
at over 1e6 vehicle-periods/s on one core; the observer adds at most 50 %.
"""

from __future__ import annotations

import argparse
import time

import numba as nb
import numpy as np

from envs import core
from envs.friction import SEED_MODELS, SURFACE_MODELS, make_friction_model
from envs.simulator import Simulator, _entry

V0 = 40.0  # [m/s]
PRESSURE = 900.0  # [psi] moderate braking: no car stops within the timed periods


_REPEATERS: dict = {}


def _repeater(model_cls):
    """A compiled loop of ``periods`` calls of the model's core entry (the Simulator's,
    with the model bound as a constant)."""
    if model_cls not in _REPEATERS:
        run = _entry(model_cls)

        @nb.njit(_nrt=False)
        def repeat(fp, veh, oc, plant, obs, cmd, theta, surface, noise, settings, st, ob,
                   periods):
            for _ in range(periods):
                run(fp, veh, oc, plant, obs, cmd, theta, surface, noise, settings, st, ob)

        _REPEATERS[model_cls] = repeat
    return _REPEATERS[model_cls]


def _timed(sim: Simulator, cmd: np.ndarray, observer_on: bool, periods: int) -> float:
    """Seconds of ``periods`` core periods of ``sim`` from free rolling at ``V0``."""
    repeat = _repeater(type(sim.model))
    settings = sim._settings.copy()
    settings[core.S_OBSERVER] = 1.0 if observer_on else 0.0
    sim.reset(v0=V0)
    args = (
        sim.model_vector,
        sim.vehicle_vector,
        sim._oc,
        sim.plant,
        sim.obs,
        cmd,
        sim.theta,
        sim.surface_params,
        sim._no_noise,
        settings,
        sim._st,
        sim._ob,
    )
    t0 = time.perf_counter()
    repeat(*args, periods)
    elapsed = time.perf_counter() - t0
    assert not np.any(sim.stopped)
    return elapsed


def time_core(model_name: str, n: int, periods: int, repeats: int) -> tuple[float, float]:
    """Best-of-``repeats`` seconds per vehicle-period inside the compiled core, with the
    observer off and on, the two timed alternately (the box's speed drifts over seconds,
    which would otherwise show up in their ratio)."""
    sim = Simulator(model_name, n=n)
    cmd = np.full(n, PRESSURE)
    best = {False: np.inf, True: np.inf}
    for _ in range(repeats + 1):  # the first run compiles
        for observer_on in best:
            best[observer_on] = min(best[observer_on], _timed(sim, cmd, observer_on, periods))
    return best[False] / (periods * n), best[True] / (periods * n)


def compare_batch(models, reference: str, n: int, periods: int, rounds: int) -> dict:
    """Best-of-``rounds`` seconds per vehicle-period of a batch of ``n`` (observer on)
    for ``reference`` and each of ``models``, timed in alternation within each round."""
    names = (reference, *models)
    sims = {name: Simulator(name, n=n) for name in names}
    cmd = np.full(n, PRESSURE)
    best = dict.fromkeys(names, np.inf)
    for _ in range(rounds + 1):  # the first round compiles
        for name in names:
            best[name] = min(best[name], _timed(sims[name], cmd, True, periods))
    return {name: t / (periods * n) for name, t in best.items()}


def time_python(model_name: str, periods: int) -> float:
    """Seconds per vehicle-period of the pure-Python loop of the same maths."""
    from python_reference import python_period

    model = make_friction_model(model_name)
    sim = Simulator(model_name)
    state = [V0, V0 / sim.vehicle.r, 0.0]
    t0 = time.perf_counter()
    for _ in range(periods):
        state = python_period(model, sim, state, PRESSURE)
    return (time.perf_counter() - t0) / periods


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=400)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    print(
        f"{'model':22s} {'N':>4s} {'observer':>8s} {'us/veh-period':>14s} "
        f"{'veh-periods/s':>14s} {'x python':>9s} {'obs cost':>9s}"
    )
    for name in SEED_MODELS + SURFACE_MODELS:
        py = time_python(name, periods=max(args.periods // 20, 5))
        print(f"{name:22s} pure-Python reference: {py * 1e6:.0f} us/veh-period")
        for n in (1, 256):
            periods = args.periods if n == 1 else args.periods // 4
            off, on = time_core(name, n, periods, args.repeats)
            for label, t in (("off", off), ("on", on)):
                extra = f"{(on / off - 1) * 100:+8.0f}%" if label == "on" else ""
                print(
                    f"{name:22s} {n:4d} {label:>8s} {t * 1e6:14.3f} {1 / t:14.0f} "
                    f"{py / t:9.0f} {extra:>9s}"
                )
    reference = "lugre_pseudo_static"
    best = compare_batch(SURFACE_MODELS, reference, 256, args.periods // 4, args.rounds)
    print(f"\nbatch of 256, observer on, {args.rounds} alternating rounds (best of each):")
    for name, t in best.items():
        print(
            f"{name:22s} {1 / t:14.0f} veh-periods/s, {t / best[reference]:.3f} x the time "
            f"per period of {reference}"
        )


if __name__ == "__main__":
    main()
