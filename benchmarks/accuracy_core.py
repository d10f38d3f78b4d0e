"""Accuracy of the core at its default steps against the fine-step reference.

Runs the cases of ``tests/test_core_reference.py`` (three models, theta 1, 2.5, 4, four
pressure profiles; then the dynamic model's theta jumps under a locked wheel with both
damping forms, ``vd`` = 0.25 m/s and inf; then every preset of the surface models at
theta 1 and 2.5 from 40 m/s under the four profiles) and prints the stopping-distance
error and the largest speed error at period ends against explicit Euler at 1 us
(``tests/reference.py``), and for the jumps the largest rise of the speed over a control
period in the core and in the reference.

    python benchmarks/accuracy_core.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from reference import MODEL_IDS, SURFACE_MODEL_IDS, SURFACES, ref_run  # noqa: E402
from test_core_reference import (  # noqa: E402
    JUMP_PRESSURE,
    JUMP_V0,
    N_PERIODS,
    V0,
    _core_run,
    _jump_profiles,
    _profiles,
    _surface_profiles,
)

from envs.config import DEFAULT_CONTROL_DT  # noqa: E402
from envs.friction import make_friction_model  # noqa: E402


def main() -> None:
    print(f"{'model':20s} {'theta':>5s} {'profile':18s} {'d_ref [m]':>10s} "
          f"{'d err [%]':>10s} {'max |dv| [m/s]':>15s}")
    worst_d = worst_v = 0.0
    for model in MODEL_IDS:
        for theta in (1.0, 2.5, 4.0):
            for name, pressure in _profiles(theta).items():
                ref, x_ref, _ = ref_run(MODEL_IDS[model], np.full(N_PERIODS, theta), pressure,
                                        DEFAULT_CONTROL_DT, V0, 0.5, 1e-6, 0.0)
                speeds, x, _ = _core_run(model, theta, pressure)
                d_err = (x - x_ref) / x_ref * 100
                v_err = float(np.max(np.abs(speeds - ref[: len(speeds), 0])))
                worst_d, worst_v = max(worst_d, abs(d_err)), max(worst_v, v_err)
                print(f"{model:20s} {theta:5.1f} {name:18s} {x_ref:10.3f} {d_err:+10.4f} "
                      f"{v_err:15.4f}")
    print(f"worst: distance {worst_d:.4f} %, speed {worst_v:.4f} m/s")
    print(f"\ndynamic LuGre, theta jumps under a locked wheel from {JUMP_V0:g} m/s")
    print(f"{'vd [m/s]':>8s} {'profile':18s} {'d err [%]':>10s} {'max |dv| [m/s]':>15s} "
          f"{'rise core':>10s} {'rise ref':>10s}")
    pressure = np.full(N_PERIODS, JUMP_PRESSURE)
    for vd in (0.25, np.inf):
        for name, theta in _jump_profiles().items():
            ref, x_ref, _ = ref_run(MODEL_IDS["lugre_dynamic"], theta, pressure,
                                    DEFAULT_CONTROL_DT, JUMP_V0, 0.5, 1e-6, 0.0, vd)
            model = make_friction_model("lugre_dynamic", vd=vd)
            speeds, x, _ = _core_run(model, theta, pressure, JUMP_V0)
            k = len(speeds)
            v_err = float(np.max(np.abs(speeds - ref[:k, 0])))
            rise = float(np.max(np.diff(speeds)))
            rise_ref = float(np.max(np.diff(ref[:k, 0])))
            print(f"{vd:8g} {name:18s} {(x - x_ref) / x_ref * 100:+10.4f} {v_err:15.4f} "
                  f"{rise:+10.4f} {rise_ref:+10.4f}")
    print(f"\nsurface models, every preset, from {V0:g} m/s")
    print(f"{'model':14s} {'preset':16s} {'theta':>5s} {'profile':18s} {'d_ref [m]':>10s} "
          f"{'d err [%]':>10s} {'max |dv| [m/s]':>15s}")
    worst_d = worst_v = 0.0
    for model, presets in SURFACES.items():
        for surface, coefficients in presets.items():
            q = np.tile(coefficients, (N_PERIODS, 1))
            for theta in (1.0, 2.5):
                for name, pressure in _surface_profiles(model, surface, theta).items():
                    ref, x_ref, _ = ref_run(SURFACE_MODEL_IDS[model], np.full(N_PERIODS, theta),
                                            pressure, DEFAULT_CONTROL_DT, V0, 0.5, 1e-6, 0.0,
                                            surface_of_period=q)
                    speeds, x, _ = _core_run(model, theta, pressure, V0, [surface] * N_PERIODS)
                    d_err = (x - x_ref) / x_ref * 100
                    v_err = float(np.max(np.abs(speeds - ref[: len(speeds), 0])))
                    worst_d, worst_v = max(worst_d, abs(d_err)), max(worst_v, v_err)
                    print(f"{model:14s} {surface:16s} {theta:5.1f} {name:18s} {x_ref:10.3f} "
                          f"{d_err:+10.4f} {v_err:15.4f}")
    print(f"worst: distance {worst_d:.4f} %, speed {worst_v:.4f} m/s")


if __name__ == "__main__":
    main()
