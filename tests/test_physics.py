"""Physical checks of the core against closed forms, and its robustness envelope."""

import math

import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure, run_profile
from hypothesis import given, settings
from hypothesis import strategies as st

from envs.config import DEFAULT_PHYSICS_DT
from envs.friction import (
    SEED_MODELS,
    SURFACE_MODELS,
    StaticFrictionModel,
    make_friction_model,
)
from envs.friction.example_user_model import BurckhardtExample
from envs.friction.lugre import _pseudo_static_curve
from envs.params import VehicleParams
from envs.road import RoadProfile
from envs.simulator import Simulator


@pytest.mark.parametrize("vehicle", [VehicleParams(), VehicleParams(sigma_w=0.0)])
def test_coasting_follows_the_drag_decay(model_name, vehicle):
    """Zero pressure from free rolling: with the wheel rolling (slip ~ 0) the car and its
    four wheels decay together, v = v0*exp(-lam*t) with
    lam = (sigma_v*g*m + 4*sigma_w/r^2) / (m + 4*J/r^2)  (pure aerodynamic decay, slowed
    by the wheels' inertia, when sigma_w = 0)."""
    p = vehicle
    lam = (p.sigma_v * p.g * p.m + 4 * p.sigma_w / p.r**2) / (p.m + 4 * p.J / p.r**2)
    sim = Simulator(model_name, vehicle=p)
    sim.reset(v0=30.0)
    for _ in range(2000):  # 10 s
        sim.step(0.0)
    expected = 30.0 * math.exp(-lam * sim.time[0])
    assert sim.v[0] == pytest.approx(expected, rel=2e-3)
    assert abs(sim.slip[0]) < 0.01


def _locked_distance(model, theta, v_from, v_stop=0.5, n=200_001):
    """Integral of v/(g*mu_lock(v) + sigma_v*g*v) dv, mu_lock = steady mu at slip 1."""
    v = np.linspace(v_stop, v_from, n)
    f = v / (VEHICLE.g * model.mu_steady(1.0, v, theta) + VEHICLE.sigma_v * VEHICLE.g * v)
    return float(np.sum((f[1:] + f[:-1]) * 0.5 * np.diff(v)))


@pytest.mark.parametrize("theta", [1.0, 4.0])
def test_locked_wheel_distance_is_the_sliding_friction_integral(model_name, theta):
    model = make_friction_model(model_name)
    sim = Simulator(model)
    sim.reset(v0=40.0, theta=theta)
    p = lock_pressure(theta)
    while sim.omega[0] > 0:
        sim.step(p)
    x_lock, v_lock = sim.distance[0], sim.v[0]
    assert sim.time[0] < 0.5
    while not sim.stopped[0]:
        sim.step(p)
        assert sim.omega[0] == 0.0  # the brake holds the wheel
    expected = x_lock + _locked_distance(model, theta, v_lock)
    # dynamic LuGre: z tracks its steady state within ~0.1 ms when locked at speed
    assert sim.distance[0] == pytest.approx(expected, rel=5e-4)


def test_locked_wheel_spins_up_when_pressure_drops(model_name):
    sim = Simulator(model_name)
    sim.reset(v0=30.0)
    for _ in range(40):
        sim.step(lock_pressure(1.0))
    assert sim.omega[0] == 0.0
    for _ in range(120):  # 0.6 s
        sim.step(0.0)
    assert sim.omega[0] * VEHICLE.r > 0.9 * sim.v[0]  # back near free rolling
    assert sim.slip[0] < 0.1


def test_batch_equals_single_cars_with_per_car_theta(model_name):
    thetas = np.array([0.7, 1.0, 2.5, 4.0, 5.0])
    v0 = np.array([15.0, 25.0, 40.0, 55.0, 60.0])
    pressures = np.random.default_rng(1).uniform(0, 8000, size=(300, 5))
    batch = Simulator(model_name, n=5)
    batch.reset(v0=v0, theta=thetas)
    singles = [Simulator(model_name) for _ in range(5)]
    for i, s in enumerate(singles):
        s.reset(v0=v0[i], theta=thetas[i])
    for p in pressures:
        batch.step(p)
        for i, s in enumerate(singles):
            s.step(p[i])
    for i, s in enumerate(singles):
        np.testing.assert_array_equal(batch.plant[i], s.plant[0])
        np.testing.assert_array_equal(batch.obs[i], s.obs[0])


class PseudoStaticAsUserModel(StaticFrictionModel):
    """The built-in pseudo-static curve through the user path (finite-difference
    Jacobian, called compiled function)."""

    name = "test_pseudo_static_user"
    params_type = make_friction_model("lugre_pseudo_static").params_type
    curve = staticmethod(_pseudo_static_curve)


def test_user_model_path_matches_the_builtin_path():
    user, builtin = Simulator(PseudoStaticAsUserModel()), Simulator("lugre_pseudo_static")
    for sim in (user, builtin):
        sim.reset(v0=40.0)
    for k in range(600):
        p = lock_pressure(1.0) if (k // 4) % 2 == 0 else 0.0
        user.step(p)
        builtin.step(p)
    np.testing.assert_allclose(user.plant, builtin.plant, rtol=1e-6, atol=1e-6)


def test_burckhardt_user_model_runs_in_the_core_and_brakes_near_its_peak():
    sim = Simulator(BurckhardtExample())
    sim.reset(v0=30.0)
    while not sim.stopped[0]:
        sim.step(VEHICLE.lock_pressure(0.6))  # below the peak torque: no lock
    s_peak, mu_peak = BurckhardtExample().peak(15.0, 1.0)
    mean_decel = (30.0 - 0.5) / sim.time[0]
    assert 0.5 * VEHICLE.g < mean_decel < mu_peak * VEHICLE.g
    assert sim.omega[0] > 0


@pytest.mark.parametrize("theta", [0.5, 5.0])
def test_envelope_is_finite_under_bang_bang_pressure(model_name, theta):
    """60 m/s to the stop, pressure switched between 0 and 100x lock every period."""
    sim = Simulator(model_name)
    sim.reset(v0=60.0, theta=theta)
    k = 0
    while not sim.stopped[0]:
        sim.step(1e5 * (k % 2))
        k += 1
        assert np.all(np.isfinite(sim.plant)) and np.all(np.isfinite(sim.obs))
        assert sim.omega[0] >= 0.0
        assert k < 20_000


@settings(max_examples=30, deadline=None)
@given(
    model=st.sampled_from(SEED_MODELS + SURFACE_MODELS),
    theta=st.floats(0.5, 5.0),
    v0=st.floats(1.0, 60.0),
    pressures=st.lists(st.floats(0.0, 2e4), min_size=1, max_size=120),
)
def test_random_pressure_sequences_keep_the_state_physical(model, theta, v0, pressures):
    """Per control period under random pressures: finite, omega >= 0, no energy made. The
    static models store no energy, so their speed never rises; the dynamic model's may,
    by the bristle spring's rebound after a release at low speed (see below)."""
    sim = Simulator(model)
    sim.reset(v0=v0, theta=theta)
    v_prev, e_prev = v0, _energy(sim)[0]
    for p in pressures * 3:
        sim.step(p)
        assert np.all(np.isfinite(sim.plant))
        assert sim.omega[0] >= 0.0
        assert _energy(sim)[0] <= e_prev * (1 + 1e-10)
        if not sim.model.has_state:
            assert sim.v[0] <= v_prev + 1e-12
        v_prev, e_prev = sim.v[0], _energy(sim)[0]


def test_speeds_returned_by_run_profile_helper_decrease():
    sim = Simulator("parameter_based")
    sim.reset(v0=20.0)
    v = run_profile(sim, [3000.0] * 2000)
    assert np.all(np.diff(v[:, 0]) <= 0) and sim.stopped[0]


# -- theta jumps, pressure switches: no energy is made (docs/model.md 10) ----------------------
P_LOCK = lock_pressure(0.5)  # above lock on every built-in model for theta >= 0.5
M_Q = VEHICLE.m / 4.0  # [kg] the quarter-car's mass


def _energy(sim):
    """Mechanical energy of each quarter-car [J]: the car's and the wheel's kinetic energy
    and the bristles' elastic energy ``Fn*sigma0*z^2/2`` (dynamic LuGre)."""
    sigma0 = getattr(sim.model.params, "sigma0", 0.0) if sim.model.has_state else 0.0
    return (
        0.5 * M_Q * sim.v**2
        + 0.5 * VEHICLE.J * sim.omega**2
        + 0.5 * VEHICLE.Fn * sigma0 * sim.z**2
    )


def _check_physics_steps(sim, thetas, pressures):
    """Step ``sim`` one physics step per entry and check every step: all finite, omega >=
    0, the energy never rises, and the speed never rises over a step that starts and ends
    with the wheel no faster than the road (vr >= 0) and the bristles not pushed back
    (z >= 0). Returns the largest speed rise over any step [m/s]."""
    worst = -np.inf
    for theta, p in zip(thetas, pressures, strict=True):
        v0, e0 = sim.v.copy(), _energy(sim)
        forward0 = (sim.v - VEHICLE.r * sim.omega >= 0) & (sim.z >= 0)
        moving = ~sim.stopped
        sim.step(p, theta)
        assert np.all(np.isfinite(sim.plant)) and np.all(np.isfinite(sim.obs))
        assert np.all(sim.omega >= 0.0)
        rise = np.where(moving, sim.v - v0, -np.inf)
        worst = max(worst, float(np.max(rise)))
        e_rise = np.where(moving, _energy(sim) - e0, -np.inf)
        assert np.all(e_rise <= 1e-10 * e0), f"energy rose by {np.max(e_rise)} J"
        forward = forward0 & (sim.v - VEHICLE.r * sim.omega >= 0) & (sim.z >= 0)
        assert np.all(rise[forward] <= 1e-9), f"speed rose by {np.max(rise[forward])} m/s"
        if np.all(sim.stopped):
            break
    return worst


@settings(max_examples=40, deadline=None)
@given(
    model=st.sampled_from(SEED_MODELS + SURFACE_MODELS),
    v0=st.floats(1.0, 60.0),
    segments=st.lists(
        st.tuples(st.floats(0.5, 5.0), st.booleans(), st.integers(1, 80)),
        min_size=2,
        max_size=12,
    ),
)
def test_theta_jumps_under_switched_pressure_make_no_energy(model, v0, segments):
    """Every physics step (control_dt = physics_dt) over roads jumping both ways in 0.5 to
    5 and pressure switched between 0 and above lock, from up to 60 m/s: see
    :func:`_check_physics_steps`. The speed may rise only when the wheel has spun up past
    the road (a release at low speed) and the bristle spring gives back its energy."""
    sim = Simulator(model, control_dt=DEFAULT_PHYSICS_DT)
    sim.reset(v0=v0, theta=segments[0][0])
    thetas = [th for th, _, n in segments for _ in range(n)] * 4
    pressures = [P_LOCK * high for _, high, n in segments for _ in range(n)] * 4
    _check_physics_steps(sim, thetas, pressures)


# Road profiles with theta jumps: (distance_m, theta) pieces, braking from 33 m/s.
ISSUE_PROFILES = (((0.0, 0.7), (30.0, 4.6)), ((0.0, 4.2), (10.0, 0.6), (30.0, 4.8)))


def _profile_rise(model, pieces, pressure=8000.0):
    """Largest speed rise [m/s] over one physics step, braking from 33 m/s at
    ``pressure`` (the env's full pressure) on a road theta(distance)."""
    road = RoadProfile(pieces)
    sim = Simulator(model, control_dt=DEFAULT_PHYSICS_DT)
    sim.reset(v0=33.0, theta=road.theta_at(0.0))
    worst = -np.inf
    while not sim.stopped[0]:
        v0 = sim.v[0]
        sim.step(pressure, road.theta_at(sim.distance[0]))
        worst = max(worst, sim.v[0] - v0)
    return worst


@pytest.mark.parametrize("pieces", ISSUE_PROFILES)
def test_road_change_under_a_sliding_wheel_does_not_push_the_car(pieces):
    assert _profile_rise("lugre_dynamic", pieces) <= 1e-9


@pytest.mark.parametrize("pieces", ISSUE_PROFILES)
def test_constant_damping_pushes_the_car_on_a_road_change(pieces):
    """The seed's constant sigma1 (vd = inf): the damping term turns mu negative while z
    relaxes after theta jumps up, and the car gains 0.028 and 0.034 m/s in one step."""
    seed = make_friction_model("lugre_dynamic", vd=math.inf)
    assert _profile_rise(seed, pieces) > 0.02


def test_jump_under_a_locked_wheel_at_low_speed_in_both_directions():
    """Locked wheels from 1.5 to 33 m/s on theta 0.5 and 5, jumping to the other value at
    every physics step of a 10 ms window: the default model never speeds up."""
    v0 = np.array([1.5, 2.5, 4.0, 8.0, 16.0, 33.0] * 2)
    start = np.repeat([0.5, 5.0], 6)
    sim = Simulator("lugre_dynamic", n=v0.size, control_dt=DEFAULT_PHYSICS_DT)
    sim.reset(v0=v0, theta=start)
    thetas = [start] * 60 + [np.where((k // 3) % 2 == 0, 5.5 - start, start) for k in range(60)]
    assert _check_physics_steps(sim, thetas, [P_LOCK] * len(thetas)) <= 1e-9


def test_release_at_low_speed_lets_the_bristle_spring_push_the_car():
    """Lock on a grippy road at 3 m/s, then release: the wheel spins up past the road and
    the loaded bristles give their elastic energy back, so the car speeds up a little
    under either damping form (a physical rebound, not made energy): its kinetic energy
    rises by less than the wheel's and the spring's energy at its slowest instant."""
    for model in ("lugre_dynamic", make_friction_model("lugre_dynamic", vd=math.inf)):
        sim = Simulator(model, control_dt=DEFAULT_PHYSICS_DT)
        sim.reset(v0=3.0, theta=0.5)
        for _ in range(40):
            sim.step(P_LOCK)
        rows = []
        for _ in range(100):
            assert _check_physics_steps(sim, [0.5], [0.0]) < 0.01
            rows.append((sim.v[0], _energy(sim)[0]))
        v, energy = np.array(rows).T
        k = int(np.argmin(v))
        rise = v[k:].max() - v[k]
        assert rise > 1e-4
        stored = energy[k] - 0.5 * M_Q * v[k] ** 2  # the wheel's and the spring's
        assert 0.5 * M_Q * (v[k:].max() ** 2 - v[k] ** 2) < stored
