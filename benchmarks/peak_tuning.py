"""Tuning stops of the peak estimator and the peak-estimate-tracking controller: 30 stops
that neither evaluation suite has, scored by the distance gap to ``peak_tracking_oracle``
and the ratio to ``peak_seeking``.

The stops: every surface preset from 27 m/s (theta 1); the seed models at theta 1.5 and 3
from 32 m/s; per seed model a theta change 1.5 -> 3.5 after 25 m and 3.5 -> 1.2 after 15 m
from 33 m/s; three Burckhardt surface changes from 28 m/s (wet asphalt -> dry concrete
after 18 m, snow -> wet cobblestone after 12 m, dry concrete -> snow after 22 m); 3 %
wheel-speed noise (``tau_mu`` 50 ms) on Burckhardt dry concrete and Magic Formula wet from
28 m/s and on both LuGre models at theta 2 from 32 m/s.

    python benchmarks/peak_tuning.py '{"memory": [0.5, 1.0], "c_dither": [0.0, 0.01]}'

Each key of the JSON grid is a setting of :class:`envs.peak_estimator.RLSPeakEstimator`,
or, prefixed ``c_``, a parameter of :class:`agents.controllers.PeakEstimateTracking`; every
combination is scored (two processes). The two references are computed once and kept in
``--cache``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from agents.controllers import PeakEstimateTracking
from envs.config import resolve_config
from envs.friction import SEED_MODELS, SURFACE_MODELS, surfaces
from envs.peak_estimator import RLSPeakEstimator
from train.evaluate import run_episode
from train.scenarios import NOISE_OBSERVER, OMEGA_NOISE, SURFACES_MAX_TIME, Scenario

REFERENCES = ("peak_tracking_oracle", "peak_seeking")


def tuning_stops() -> list[Scenario]:
    """The 30 stops (module doc)."""
    limit = {"max_time": SURFACES_MAX_TIME}
    out = [Scenario(f"{m}_{p}_v27", m, 1.0, 27.0, surface=p, **limit)
           for m in SURFACE_MODELS for p in surfaces(m)]
    out += [Scenario(f"{m}_theta{t:g}_v32", m, t, 32.0) for m in SEED_MODELS for t in (1.5, 3.0)]
    out += [Scenario(f"{m}_1.5_to_3.5", m, ((0.0, 1.5), (25.0, 3.5)), 33.0) for m in SEED_MODELS]
    out += [Scenario(f"{m}_3.5_to_1.2", m, ((0.0, 3.5), (15.0, 1.2)), 33.0) for m in SEED_MODELS]
    for name, first, change_m, second in (("wet_to_concrete", "wet_asphalt", 18.0, "dry_concrete"),
                                          ("snow_to_wet_cobble", "snow", 12.0, "wet_cobblestone"),
                                          ("concrete_to_snow", "dry_concrete", 22.0, "snow")):
        out.append(Scenario(f"burckhardt_{name}", "burckhardt", 1.0, 28.0,
                            surface=((0.0, first), (change_m, second)), **limit))
    out += [Scenario("burckhardt_dry_concrete_noise3", "burckhardt", 1.0, 28.0, OMEGA_NOISE,
                     NOISE_OBSERVER, surface="dry_concrete", **limit),
            Scenario("magic_formula_wet_noise3", "magic_formula", 1.0, 28.0, OMEGA_NOISE,
                     NOISE_OBSERVER, surface="wet", **limit),
            Scenario("lugre_pseudo_static_noise3_v32", "lugre_pseudo_static", 2.0, 32.0,
                     OMEGA_NOISE, NOISE_OBSERVER),
            Scenario("lugre_dynamic_noise3_v32", "lugre_dynamic", 2.0, 32.0, OMEGA_NOISE,
                     NOISE_OBSERVER)]
    return out


def stop_ratio(job: tuple) -> tuple[str, float]:
    """``(stop name, distance ratio to the ABS ideal)`` of one ``(policy, stop index,
    settings)`` job: a reference controller, or peak_estimate_tracking with the rls fit
    and controller settings of ``settings`` (module doc)."""
    policy, k, settings = job
    scenario = tuning_stops()[k]
    if policy in REFERENCES:
        return scenario.name, float(run_episode(policy, scenario, 0)[0]["distance_ratio"])
    fit = {key: v for key, v in settings.items() if not key.startswith("c_")}
    control = {key[2:]: v for key, v in settings.items() if key.startswith("c_")}
    env_kwargs = {"peak_estimator": RLSPeakEstimator(**fit)}
    tracker = PeakEstimateTracking(resolve_config({**scenario.config(), **env_kwargs}),
                                   **control)
    row, _ = run_episode("tuned", scenario, 0, "tuned", tracker, env_kwargs=env_kwargs)
    return scenario.name, float(row["distance_ratio"])


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grid", nargs="?", default="{}",
                        help="JSON mapping of setting -> list of values (default: the defaults)")
    parser.add_argument("--cache", type=Path, default=Path("runs/peak_tuning_references.json"))
    args = parser.parse_args(argv)
    grid = json.loads(args.grid)
    n = len(tuning_stops())
    with Pool(2) as pool:
        if args.cache.is_file():
            refs = json.loads(args.cache.read_text())
        else:
            refs = {p: dict(pool.map(stop_ratio, [(p, k, {}) for k in range(n)]))
                    for p in REFERENCES}
            args.cache.parent.mkdir(parents=True, exist_ok=True)
            args.cache.write_text(json.dumps(refs, indent=1))
        for values in itertools.product(*grid.values()):
            settings = dict(zip(grid, values, strict=True))
            start = time.perf_counter()
            got = dict(pool.map(stop_ratio, [("tuned", k, settings) for k in range(n)]))
            gap = np.array([got[s] / refs["peak_tracking_oracle"][s] - 1 for s in got])
            seek = np.array([got[s] / refs["peak_seeking"][s] - 1 for s in got])
            print(f"{settings}: gap to the oracle mean {100 * gap.mean():.2f} % worst "
                  f"{100 * gap.max():.2f} %; against peak_seeking mean {100 * seek.mean():.2f} "
                  f"% worst {100 * seek.max():.2f} % ({time.perf_counter() - start:.0f} s)",
                  flush=True)


if __name__ == "__main__":
    main()
