"""The core at its default steps against the fine-step explicit reference (MODEL.md 6).

Tolerances: stopping distance within 0.1 %, speed within 0.05 m/s at the end of every
control period. Measured worst cases over the 36 runs of
:func:`test_core_matches_fine_step_reference` (``python benchmarks/accuracy_core.py``):
0.032 % and 0.025 m/s, both parameter-based pumping every 20 ms; dynamic LuGre 0.003 % and
0.001 m/s.
"""

import math

import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure
from reference import MODEL_IDS, ref_run

from envs.friction import make_friction_model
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


def _jump_profiles():
    """Roads per control period for the dynamic model's theta jumps under a locked wheel
    from 33 m/s: 0.7 -> 4.6 after 1 s, and 4.2 -> 0.6 -> 4.8 at 0.5 s and 1.5 s."""
    t = np.arange(N_PERIODS) * DEFAULT_CONTROL_DT
    return {
        "0.7_to_4.6": np.where(t < 1.0, 0.7, 4.6),
        "4.2_to_0.6_to_4.8": np.where(t < 0.5, 4.2, np.where(t < 1.5, 0.6, 4.8)),
    }


JUMP_V0 = 33.0  # [m/s]
JUMP_PRESSURE = lock_pressure(0.5)  # above lock on every road of the jump profiles


def _core_run(model, theta, pressure, v0=V0):
    """Speeds at period ends, stopping distance and time; ``theta`` a number or one
    value per period."""
    theta = np.broadcast_to(np.asarray(theta, dtype=float), np.shape(pressure))
    sim = Simulator(model)
    sim.reset(v0=v0, theta=theta[0])
    speeds = []
    for p, th in zip(pressure, theta, strict=True):
        sim.step(p, th)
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


@pytest.mark.parametrize("vd", [0.25, math.inf])
def test_dynamic_theta_jumps_under_a_locked_wheel_match_reference(vd):
    """Dynamic LuGre, both damping forms (vd = inf: the seed's constant sigma1): the
    relaxation of z after each jump (:func:`_jump_profiles`) against the reference."""
    pressure = np.full(N_PERIODS, JUMP_PRESSURE)
    for theta in _jump_profiles().values():
        ref, x_ref, _ = ref_run(
            MODEL_IDS["lugre_dynamic"], theta, pressure, DEFAULT_CONTROL_DT, JUMP_V0, 0.5,
            1e-6, 0.0, vd,
        )
        model = make_friction_model("lugre_dynamic", vd=vd)
        speeds, x, _ = _core_run(model, theta, pressure, JUMP_V0)
        assert abs(x - x_ref) / x_ref < 1e-3
        assert np.max(np.abs(speeds - ref[: len(speeds), 0])) < 0.05
