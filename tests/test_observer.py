"""The sliding-mode observer inside the core (docs/model.md section 4).

Scenario: the paper's mismatch (plant v = 40 m/s, omega = 123.8 rad/s; observer
v_hat = 50, omega_hat = 155) and a ramp to 0.8 of the torque of the steady-state peak
mu at 20 m/s in 0.5 s, then hold. The same default ObserverParams serve every model.

Measured (noise-free, the seed's models, theta 1, 2, 4): mu_hat within 0.0001 (while the
wheel turns; 0.001 for the value held while locked) and v_hat within 0.0007 m/s (until a lock:
then it dead-reckons with the held estimate) of the fine-step continuous observer;
|e_y| < 7.2e-4 rad/s and |mu_hat - mu| < 0.0045 from 50 ms on while the wheel turns.
"""

import math

import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure
from reference import MODEL_IDS, ref_run_observed

from envs.friction import make_friction_model
from envs.friction.example_user_model import BurckhardtExample
from envs.simulator import Simulator
from observer.params import ObserverParams

N = 1000  # 5 s
SETTLE = 10  # periods: 50 ms


def _ramp_hold(model, theta, n=N):
    _, mu_peak = (
        make_friction_model(model).peak(20.0, theta)
        if isinstance(model, str)
        else (model.peak(20.0, theta))
    )
    t = np.arange(n) * 0.005
    return np.minimum(t / 0.5, 1.0) * VEHICLE.lock_pressure(0.8 * mu_peak)


def _run(model, theta, pressure, observer=None, **kwargs):
    sim = Simulator(model, observer=observer, **kwargs)
    sim.reset(v0=40.0, theta=theta, v_hat0_offset=10.0, omega_hat0_offset=31.0)
    rows = []
    for p in pressure:
        sim.step(p)
        rows.append(
            (
                sim.v[0],
                sim.omega[0],
                sim.mu[0],
                sim.omega_hat[0],
                sim.v_hat[0],
                sim.mu_hat[0],
                sim.e_y[0],
                sim.time[0],
            )
        )
        if sim.stopped[0]:
            break
    return np.array(rows)


def test_gains_from_eq_17():
    g1, g2 = ObserverParams().gains(VEHICLE)
    assert g1 == pytest.approx(-0.018021, abs=5e-7)
    assert g2 == pytest.approx(0.615828, abs=5e-7)
    p = VEHICLE
    a = np.diag([-p.sigma_v * p.g, -p.sigma_w / p.J])
    gc = np.array([[0.0, g1], [0.0, g2]])  # G*C with C = [0 1]
    np.testing.assert_allclose(
        np.sort(np.linalg.eigvals(a - gc).real), [-1.0, -p.sigma_v * p.g], rtol=1e-12
    )


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(alpha=0.0), "ObserverParams.alpha must be finite and > 0"),
        (dict(K=-1.0), "ObserverParams.K must be finite and > 0"),
        (dict(delta=0.0), "ObserverParams.delta must be finite and > 0"),
        (dict(tau_eq=-0.01), "ObserverParams.tau_eq must be finite and >= 0"),
        (dict(tau_mu=float("nan")), "ObserverParams.tau_mu must be finite"),
    ],
)
def test_invalid_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ObserverParams(**kwargs)


@pytest.mark.parametrize("theta", [1.0, 2.0, 4.0])
@pytest.mark.parametrize("model", list(MODEL_IDS))
def test_observer_against_fine_step_continuous_observer(model, theta):
    pressure = _ramp_hold(model, theta)
    ref = ref_run_observed(
        MODEL_IDS[model],
        theta,
        pressure,
        0.005,
        40.0,
        0.5,
        5e-7,
        40.0 / VEHICLE.r + 31.0,
        50.0,
        1.0,
        9000.0,
        0.001,
        0.002,
    )
    rows = _run(model, theta, pressure)
    m = min(len(rows), int(np.sum(~np.isnan(ref[:, 0]))))
    assert m > 500
    turning = rows[:m, 1] > 0
    turning[:SETTLE] = False
    d_mu_hat = np.abs(rows[:m, 5] - ref[:m, 5])
    assert np.max(d_mu_hat[turning]) < 0.003
    # held while locked: the held value depends on where in a 0.5 ms step the lock falls
    assert np.max(d_mu_hat[SETTLE:]) < 0.05
    # v_hat [m/s] and omega_hat [rad/s] up to the first lock; after it v_hat dead-reckons
    # with the held estimate and drifts by (its difference)*g*t: 0.66 m/s over 1.6 s
    locked = np.flatnonzero(rows[:m, 1] == 0)
    k_lock = locked[0] if locked.size else m
    assert np.max(np.abs(rows[:k_lock, 4] - ref[:k_lock, 4])) < 0.003
    assert np.max(np.abs(rows[:k_lock, 3] - ref[:k_lock, 3])) < 0.01
    assert np.max(np.abs(rows[:m, 4] - ref[:m, 4])) < 0.05 * 9.81 * (m - k_lock) * 0.005 + 0.003


@pytest.mark.parametrize("theta", [1.0, 2.0, 4.0])
@pytest.mark.parametrize("model", list(MODEL_IDS))
def test_convergence_from_the_papers_mismatch(model, theta):
    rows = _run(model, theta, _ramp_hold(model, theta))
    assert np.all(np.abs(rows[SETTLE:, 6]) < 0.01)  # e_y within 50 ms
    turning = (rows[:, 1] > 0) & (np.arange(len(rows)) >= SETTLE)
    assert turning.sum() > 300
    assert np.max(np.abs(rows[turning, 5] - rows[turning, 2])) < 0.01
    # v_hat error decays at the invariant-zero rate sigma_v*g = 0.04905 1/s while the
    # wheel turns (locked, nu_eq balances the brake instead of the friction)
    t, e_v = rows[:, 7], rows[:, 0] - rows[:, 4]
    first_lock = t[rows[:, 1] == 0][0] if np.any(rows[:, 1] == 0) else t[-1]
    window = (t > 0.5) & (t < min(4.0, first_lock))
    assert t[window][-1] - t[window][0] > 1.5
    rate = -np.polyfit(t[window], np.log(np.abs(e_v[window])), 1)[0]
    assert rate == pytest.approx(VEHICLE.sigma_v * VEHICLE.g, rel=0.10)
    # once sliding (0.1 s), an error keeps exp(-0.049) = 95 % of itself a second later
    k0, k1 = np.argmin(np.abs(t - 0.1)), np.argmin(np.abs(t - 1.1))
    assert e_v[k1] / e_v[k0] == pytest.approx(math.exp(-0.04905), abs=0.005)


def test_free_rolling_initialisation_has_no_speed_error():
    sim = Simulator("lugre_pseudo_static")
    sim.reset(v0=30.0)  # v_hat(0) = r*omega(0)
    for p in _ramp_hold("lugre_pseudo_static", 1.0, 300):
        sim.step(p)
    assert abs(sim.v[0] - sim.v_hat[0]) < 0.01
    assert abs(sim.mu_hat[0] - sim.mu[0]) < 0.01


def test_locked_wheel_estimate_and_recovery():
    """While locked, the brake holds omega at 0 whatever mu is: the friction is not
    observable. The observer's wheel is held at 0 too, mu_hat keeps its last value and
    v_hat dead-reckons with it. Once the wheel turns again, mu_hat is back within 0.01
    of mu in under 50 ms."""
    sim = Simulator("parameter_based")
    sim.reset(v0=30.0)
    p_lock = lock_pressure(1.0)
    held = None
    for _ in range(60):
        sim.step(p_lock)
        if sim.omega[0] == 0.0 and held is None:
            held = sim.mu_hat[0]
    assert sim.omega[0] == 0.0 and sim.omega_hat[0] == 0.0
    assert sim.mu_hat[0] == held
    assert abs(sim.v_hat[0] - sim.v[0]) < 0.1
    released_at = None
    for _ in range(200):
        sim.step(VEHICLE.lock_pressure(0.5))
        if released_at is None and sim.omega[0] > 0:
            released_at = sim.time[0]
        if released_at is not None and sim.time[0] - released_at >= 0.05 - 1e-9:
            break
    assert released_at is not None
    assert abs(sim.mu_hat[0] - sim.mu[0]) < 0.01
    assert abs(sim.e_y[0]) < 0.01


def test_user_model_served_by_the_same_observer():
    rows = _run(BurckhardtExample(), 1.0, _ramp_hold(BurckhardtExample(), 1.0, 600))
    turning = (rows[:, 1] > 0) & (np.arange(len(rows)) >= SETTLE)
    assert turning.sum() > 300
    assert np.max(np.abs(rows[turning, 5] - rows[turning, 2])) < 0.01


def test_three_percent_noise_with_the_papers_filtering():
    """3 % wheel-speed noise at every 0.5 ms sub-step, mu_hat filtered with tau_mu = 50 ms:
    RMS error 0.028 and max 0.12 measured (seed 0) after 0.3 s while the wheel turns."""
    observer = ObserverParams(tau_mu=0.05)
    pressure = _ramp_hold("lugre_dynamic", 1.0, 600)
    rows = _run(
        "lugre_dynamic",
        1.0,
        pressure,
        observer=observer,
        omega_noise=0.03,
        rng=np.random.default_rng(0),
    )
    late = (rows[:, 7] > 0.3) & (rows[:, 1] > 0)
    err = rows[late, 5] - rows[late, 2]
    assert np.sqrt(np.mean(err**2)) < 0.05
    assert np.max(np.abs(err)) < 0.2
    unfiltered = _run(
        "lugre_dynamic", 1.0, pressure, omega_noise=0.03, rng=np.random.default_rng(0)
    )
    raw = unfiltered[late, 5] - unfiltered[late, 2]
    assert np.sqrt(np.mean(raw**2)) > 5 * np.sqrt(np.mean(err**2))  # the filter matters
