"""The core at its default steps against the fine-step explicit reference (MODEL.md 6).

Tolerances (issue 2): stopping distance within 0.1 %, speed within 0.05 m/s at the end of
every control period. Measured worst cases over these 36 runs: 0.056 % and 0.022 m/s.
"""

import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure
from reference import MODEL_IDS, ref_run

from envs.simulator import DEFAULT_CONTROL_DT, Simulator

N_PERIODS = 4000  # 20 s: longer than the slowest stop here
V0 = 40.0


def _profiles(theta):
    lock = lock_pressure(theta)
    t = np.arange(N_PERIODS) * DEFAULT_CONTROL_DT
    return {
        # ramp to half the torque of mu = 0.8/theta in 0.5 s, then hold: no lock
        "moderate": np.minimum(t / 0.5, 1.0) * 0.5 * VEHICLE.lock_pressure(0.8 / theta),
        "locking": np.full(N_PERIODS, lock),
        "pump_20ms": np.where((t // 0.02) % 2 == 0, lock, 0.0),
        "pump_every_period": np.where(np.arange(N_PERIODS) % 2 == 0, lock, 0.0),
    }


def _core_run(model, theta, pressure):
    sim = Simulator(model)
    sim.reset(v0=V0, theta=theta)
    speeds = []
    for p in pressure:
        sim.step(p)
        speeds.append(sim.v[0])
        if sim.stopped[0]:
            break
    return np.array(speeds), sim.distance[0], sim.time[0]


@pytest.mark.parametrize("theta", [1.0, 2.5, 4.0])
@pytest.mark.parametrize("model", list(MODEL_IDS))
def test_core_matches_fine_step_reference(model, theta):
    for name, pressure in _profiles(theta).items():
        ref, x_ref, t_ref = ref_run(
            MODEL_IDS[model],
            np.full(N_PERIODS, theta),
            pressure,
            DEFAULT_CONTROL_DT,
            V0,
            0.5,
            1e-6,
            0.0,
        )
        speeds, x, t = _core_run(model, theta, pressure)
        assert t_ref < N_PERIODS * DEFAULT_CONTROL_DT, "reference did not stop"
        k = len(speeds)
        assert k >= np.argmax(ref[:, 0] <= 0.5), f"{name}: core stopped too early"
        assert abs(x - x_ref) / x_ref < 1e-3, f"{name}: distance {x} vs reference {x_ref}"
        err = np.max(np.abs(speeds - ref[:k, 0]))
        assert err < 0.05, f"{name}: speed error {err} m/s"
        assert abs(t - t_ref) < 0.01, f"{name}: stopping time {t} vs {t_ref}"


def test_theta_change_between_periods_matches_reference():
    """Dry to icy after 1 s, per control period, as the road-profile feature needs."""
    t = np.arange(N_PERIODS) * DEFAULT_CONTROL_DT
    theta = np.where(t < 1.0, 1.0, 4.0)
    pressure = np.full(N_PERIODS, 0.6 * VEHICLE.lock_pressure(0.9))
    ref, x_ref, _ = ref_run(
        MODEL_IDS["parameter_based"], theta, pressure, DEFAULT_CONTROL_DT, V0, 0.5, 1e-6, 0.0
    )
    sim = Simulator("parameter_based")
    sim.reset(v0=V0)
    speeds = []
    for k in range(N_PERIODS):
        sim.step(pressure[k], theta=theta[k])
        speeds.append(sim.v[0])
        if sim.stopped[0]:
            break
    assert abs(sim.distance[0] - x_ref) / x_ref < 1e-3
    assert np.max(np.abs(np.array(speeds) - ref[: len(speeds), 0])) < 0.05
