"""The core at its default steps against the fine-step explicit reference (docs/model.md 6).

Tolerances: stopping distance within 0.1 %, speed within 0.05 m/s at the end of every
control period. Measured worst cases over the 36 runs of
:func:`test_core_matches_fine_step_reference` (``python benchmarks/accuracy_core.py``):
0.032 % and 0.025 m/s, both parameter-based pumping every 20 ms; dynamic LuGre 0.003 % and
0.001 m/s. The surface models, every preset at theta 1 and 2.5 with the same four pressure
profiles (88 runs): 0.026 % and 0.038 m/s, Burckhardt dry cobblestone pumping every
period and dry asphalt pumping every 20 ms.
"""

import math

import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure
from reference import MODEL_IDS, SURFACE_MODEL_IDS, SURFACES, ref_run

from envs.config import DEFAULT_CONTROL_DT
from envs.friction import make_friction_model
from envs.simulator import Simulator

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


def _core_run(model, theta, pressure, v0=V0, surfaces=None):
    """Speeds at period ends, stopping distance and time; ``theta`` a number or one
    value per period; ``surfaces``: a surface model's preset per period."""
    theta = np.broadcast_to(np.asarray(theta, dtype=float), np.shape(pressure))
    sim = Simulator(model)
    sim.reset(v0=v0, theta=theta[0])
    speeds = []
    for k, (p, th) in enumerate(zip(pressure, theta, strict=True)):
        sim.step(p, th, None if surfaces is None else surfaces[k])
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


SURFACE_CASES = [  # (model, preset, theta, v0 [m/s]): high, low and late-peaked grip
    ("burckhardt", "dry_asphalt", 1.0, 40.0),
    ("burckhardt", "dry_cobblestone", 1.0, 40.0),
    ("burckhardt", "snow", 1.0, 20.0),
    ("magic_formula", "dry", 1.0, 40.0),
    ("magic_formula", "wet", 2.0, 25.0),
    ("magic_formula", "ice", 1.0, 8.0),
]


def _check_against_reference(model, theta, pressure, surfaces, v0, label):
    """Distance within 0.1 %, speed within 0.05 m/s at every period end; the stopping
    time within 25 ms: a stop that falls in a released phase of a pumped pressure, where
    the car nearly coasts, moves by up to a half-period of the pumping (20 ms)."""
    q = np.array([SURFACES[model][name] for name in surfaces])
    ref, x_ref, t_ref = ref_run(
        SURFACE_MODEL_IDS[model], np.full(N_PERIODS, theta), pressure, DEFAULT_CONTROL_DT, v0,
        0.5, 1e-6, 0.0, surface_of_period=q,
    )
    speeds, x, t = _core_run(model, theta, pressure, v0, surfaces)
    assert t_ref < N_PERIODS * DEFAULT_CONTROL_DT, "reference did not stop"
    assert abs(x - x_ref) / x_ref < 1e-3, f"{label}: distance {x} vs reference {x_ref}"
    err = np.max(np.abs(speeds - ref[: len(speeds), 0]))
    assert err < 0.05, f"{label}: speed error {err} m/s"
    assert abs(t - t_ref) < 0.025, f"{label}: stopping time {t} vs {t_ref}"


def _surface_profiles(model, surface, theta):
    """:func:`_profiles` with the moderate ramp to half the preset's peak torque at 20
    m/s (low-grip presets would lock under the torque of mu = 0.4/theta)."""
    profiles = _profiles(theta)
    t = np.arange(N_PERIODS) * DEFAULT_CONTROL_DT
    mu_peak = make_friction_model(model, surface=surface).peak(20.0, theta)[1]
    profiles["moderate"] = np.minimum(t / 0.5, 1.0) * 0.5 * VEHICLE.lock_pressure(mu_peak)
    return profiles


@pytest.mark.parametrize("model, surface, theta, v0", SURFACE_CASES)
def test_surface_models_match_fine_step_reference(model, surface, theta, v0):
    """Moderate, locking and pumping pressures (:func:`_surface_profiles`); the reference
    has its own formulas and its own table of the presets."""
    for name, pressure in _surface_profiles(model, surface, theta).items():
        _check_against_reference(model, theta, pressure, [surface] * N_PERIODS, v0, name)


@pytest.mark.parametrize("model, road", [
    ("burckhardt", ("dry_asphalt", "snow", "dry_cobblestone")),
    ("magic_formula", ("snow", "dry", "wet")),
])
def test_surface_changes_between_periods_match_reference(model, road):
    """The surface changes after 1 s and 2 s (per control period, as the env's surface
    profile does), under a pressure pumped between 0 and lock every 20 ms, from 30 m/s."""
    t = np.arange(N_PERIODS) * DEFAULT_CONTROL_DT
    surfaces = [road[0] if s < 1.0 else (road[1] if s < 2.0 else road[2]) for s in t]
    pressure = np.where((t // 0.02) % 2 == 0, lock_pressure(1.0), 0.0)
    _check_against_reference(model, 1.0, pressure, surfaces, 30.0, "road")
