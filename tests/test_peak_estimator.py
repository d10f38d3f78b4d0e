"""The peak estimators (config key ``peak_estimator``, docs/model.md 12): the recursive
fit against closed forms and brute-force least squares, the observation's slots, the
truth, the registry and the errors."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env)
from agents import make_controller
from envs import peak_kernel as pk
from envs.friction import make_friction_model
from envs.friction.burckhardt import Burckhardt
from envs.peak_estimator import (
    PEAK_ESTIMATORS,
    PeakEstimator,
    RLSPeakEstimator,
    register_peak_estimator,
)

GRID = RLSPeakEstimator().grid


def _stop(periods=200, controller="slip_tracking", **config):
    env = gym.make("QuarterCarBraking-v0", **config)
    obs, info = env.reset(seed=0)
    policy = make_controller(controller, env)
    rows = [obs]
    for _ in range(periods):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        rows.append(obs)
        if terminated:
            break
    return env, np.array(rows), info


@pytest.mark.parametrize("k", [4, 6, 8])
def test_rls_recovers_burckhardt_coefficients_under_truth(k):
    """A Burckhardt curve without speed factor whose c2 is a grid point, seen through the
    true slip and mu (no noise, no observer lag): the best grid point is that c2 and its
    c1, c3 are the curve's to 1e-3, so its peak is ln(c1*c2/c3)/c2 to 1e-3; the posterior
    mean lambda_star_hat, which also weighs the grid points the held slip cannot tell
    apart, is within 3 of its standard deviations lambda_star_std (and 0.001)."""
    c1, c2, c3 = 1.1, float(GRID[k]), 0.45
    model = Burckhardt(c1=c1, c2=c2, c3=c3, c4=0.0)
    env, _, info = _stop(friction_model=model, theta=1.0, v0=30.0, peak_estimator="rls",
                         observation="truth")
    fit = env.unwrapped._batch.peak_coefficients(0)
    assert fit[1] == c2
    assert fit[0] == pytest.approx(c1, rel=1e-3)
    assert fit[2] == pytest.approx(c3, rel=1e-3)
    peak = math.log(c1 * c2 / c3) / c2
    assert pk.curve_peak(fit[0], fit[1], fit[2], 0.02, 0.5)[0] == pytest.approx(peak, abs=1e-3)
    assert abs(info["lambda_star_hat"] - peak) <= 3 * info["lambda_star_std"] + 1e-3


def test_statistics_are_weighted_least_squares():
    """Each grid point's (c1, c3, d) equals the exponentially weighted least-squares fit
    of the samples to (1 - exp(-c2*s), -s, (1 - exp(-c2*s))*u), u = (v - 20)/20, solved
    directly (numpy), weights f^(age), f = exp(-dt/memory)."""
    est = RLSPeakEstimator(memory=0.5, change_threshold=1e9, onset_skip=0.0)  # every sample
    rng = np.random.default_rng(1)
    n, dt = 60, 0.005
    slip = rng.uniform(0.02, 0.4, n)
    v = np.linspace(30.0, 25.0, n)
    mu = 0.9 * (1 - np.exp(-20 * slip)) - 0.3 * slip + rng.normal(0, 0.01, n)
    state = np.zeros((1, est.state_width))
    out = np.zeros((1, 3))
    for k in range(n):
        est.update(state, slip[k:k + 1], mu[k:k + 1], v[k:k + 1], np.ones(1), dt, out, 0, 1)
    w = np.exp(-dt / 0.5) ** np.arange(n - 1, -1, -1)
    ridge = est.settings["ridge"]
    for j, c2 in enumerate(est.grid):
        rise = 1 - np.exp(-c2 * slip)
        phi = np.column_stack([rise, -slip, rise * (v - 20.0) / 20.0])
        a = phi.T @ (w[:, None] * phi) + ridge * np.eye(3)
        want = np.linalg.solve(a, phi.T @ (w * mu))
        got = pk._grid_fit(state, est.fit, 0, j)[:3]
        np.testing.assert_allclose(got, want, rtol=1e-8)


@pytest.mark.parametrize("c1, c2, c3", [(1.28, 23.99, 0.52), (1.37, 6.46, 0.67),
                                        (0.19, 94.1, 0.0646), (0.05, 306.0, 0.0)])
def test_curve_peak_is_the_curve_maximum(c1, c2, c3):
    """The closed-form peak against the maximum on a fine grid of [0.02, 0.5]; a curve
    without an interior peak (c3 = 0, ice) peaks at the bound."""
    slips = np.linspace(0.02, 0.5, 200001)
    curve = c1 * (1 - np.exp(-c2 * slips)) - c3 * slips
    lam, mu = pk.curve_peak(c1, c2, c3, 0.02, 0.5)
    assert lam == (0.5 if c3 == 0 else pytest.approx(slips[np.argmax(curve)], abs=1e-5))
    assert mu == pytest.approx(curve.max(), abs=1e-9)


def test_no_estimator_keeps_the_five_slots_and_the_bits():
    """Without an estimator the observation is the five entries; with one, the first five
    and every car's motion are the same to the bit (the estimator only observes)."""
    config = dict(friction_model="burckhardt", surface="wet_asphalt", theta=1.0, v0=25.0)
    env0, rows0, info0 = _stop(400, **config)
    env1, rows1, info1 = _stop(400, peak_estimator="rls", **config)
    assert env0.observation_space.shape == (5,)
    assert env1.observation_space.shape == (8,)
    assert env1.unwrapped.observation_names[5:] == ("lambda_star_hat", "mu_max_hat",
                                                    "lambda_star_std")
    np.testing.assert_array_equal(rows0, rows1[:, :5])
    assert info0["distance"] == info1["distance"]
    assert "lambda_star_hat" not in info0


@pytest.mark.parametrize("model, surface, theta", [("burckhardt", "snow", 1.0),
                                                   ("lugre_pseudo_static", None, 2.5),
                                                   ("magic_formula", "wet", 1.0)])
def test_truth_slots_are_the_friction_potential(model, surface, theta):
    """Under observation="truth" the slots hold the curve's peak at the car's speed,
    FrictionModel.peak(v, theta, lock_slip), interpolated from 0.25 m/s tables."""
    config = dict(friction_model=model, theta=theta, v0=30.0, peak_estimator="rls",
                  observation="truth")
    if surface:
        config["surface"] = surface
    env, rows, info = _stop(150, **config)
    fm = make_friction_model(model)
    if surface:
        fm = fm.with_surface(surface)
    lam, mu = fm.peak(info["v"], theta, 0.5)
    assert rows[-1, 5] == pytest.approx(lam, abs=2e-3)
    assert rows[-1, 6] == pytest.approx(mu, rel=1e-3)
    assert rows[-1, 7] == 0.0
    assert env.unwrapped.observation_names[5:] == ("lambda_star", "mu_max", "lambda_star_std")
    assert info["lambda_star"] == pytest.approx(lam, abs=2e-3)


def test_vector_env_gives_the_single_env_bits():
    """Car i of the native vector env (its own road) gives the single env's slots."""
    roads = [dict(surface="snow"), dict(surface="dry_asphalt")]
    venv = gym.make_vec("QuarterCarBraking-v0", num_envs=2,
                        vectorization_mode="vector_entry_point", friction_model="burckhardt",
                        theta=1.0, v0=30.0, peak_estimator="rls", cars=roads)
    obs, _ = venv.reset(seed=3)
    for _ in range(100):
        obs, *_ = venv.step(np.full((2, 1), -0.4, dtype=np.float32))
    for i, road in enumerate(roads):
        env = gym.make("QuarterCarBraking-v0", friction_model="burckhardt", theta=1.0,
                       v0=30.0, peak_estimator="rls", **road)
        one, _ = env.reset(seed=3 + i)
        for _ in range(100):
            one, *_ = env.step(np.array([-0.4], dtype=np.float32))
        np.testing.assert_array_equal(one, obs[i])


def test_each_stop_starts_fresh():
    """A reset clears the estimator: the second stop of an env equals a fresh env's."""
    config = dict(friction_model="burckhardt", surface="dry_cobblestone", theta=1.0, v0=20.0,
                  peak_estimator="rls")
    env = gym.make("QuarterCarBraking-v0", **{**config, "surface": "snow"})
    obs, _ = env.reset(seed=0)
    for _ in range(150):
        obs, *_ = env.step(np.array([-0.3], dtype=np.float32))
    second, _ = env.reset(seed=5, options={"surface": "dry_cobblestone"})
    fresh = gym.make("QuarterCarBraking-v0", **config)
    first, _ = fresh.reset(seed=5)
    np.testing.assert_array_equal(second, first)
    for _ in range(150):
        a, *_ = env.step(np.array([-0.3], dtype=np.float32))
        b, *_ = fresh.step(np.array([-0.3], dtype=np.float32))
    np.testing.assert_array_equal(a, b)


def test_a_registered_estimator_is_usable_by_name():
    """The plug-in route (docs/design.md): a PeakEstimator subclass with its own update."""

    @register_peak_estimator
    class HalfSlip(PeakEstimator):
        name = "test_half_slip"

        def update(self, state, slip, mu, v, lag_gain, dt, out, lo, hi):
            out[lo:hi, 0] = 0.5 * np.abs(slip[lo:hi])
            out[lo:hi, 1] = mu[lo:hi]
            out[lo:hi, 2] = 0.0

    try:
        _, rows, info = _stop(50, friction_model="burckhardt", theta=1.0, v0=20.0,
                              peak_estimator="test_half_slip")
        assert info["lambda_star_hat"] == pytest.approx(0.5 * abs(info["slip_hat"]), rel=1e-12)
    finally:
        del PEAK_ESTIMATORS["test_half_slip"]


@pytest.mark.parametrize("value, match", [
    ("kalman", "config key 'peak_estimator' must be None, one of"),
    (3, "config key 'peak_estimator' must be None"),
])
def test_bad_estimator_names_the_key(value, match):
    with pytest.raises(ValueError, match=match):
        gym.make("QuarterCarBraking-v0", peak_estimator=value)


def test_bad_settings_name_the_setting():
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['memroy'\]"):
        RLSPeakEstimator(memroy=2.0)
    with pytest.raises(ValueError, match="setting 'memory' must be a finite number > 0"):
        RLSPeakEstimator(memory=0.0)
    with pytest.raises(ValueError, match="setting 'prior_c2' must be a finite"):
        RLSPeakEstimator(prior_c2=float("nan"))


def test_reset_cannot_add_or_drop_the_estimator():
    env = gym.make("QuarterCarBraking-v0", peak_estimator="rls")
    with pytest.raises(ValueError, match="cannot change 'peak_estimator'"):
        env.reset(seed=0, options={"peak_estimator": None})


def test_lock_slip_bounds_the_estimate():
    """lambda_star_hat never exceeds the config's lock_slip (the ABS ideal's bound)."""
    _, rows, _ = _stop(300, controller="full_pressure", friction_model="burckhardt",
                       surface="ice", theta=1.0, v0=20.0, lock_slip=0.3, peak_estimator="rls")
    assert rows[:, 5].max() <= 0.3


def test_the_truth_follows_a_reset_s_lock_slip():
    """Dynamic LuGre at 30 m/s peaks at the bound: lambda_star is the config's lock_slip,
    also after a reset that changes it."""
    env = gym.make("QuarterCarBraking-v0", friction_model="lugre_dynamic", theta=1.0, v0=30.0,
                   peak_estimator="rls")
    for lock_slip in (0.5, 0.3):
        env.reset(seed=0, options={"lock_slip": lock_slip})
        *_, info = env.step(np.array([-0.5], dtype=np.float32))
        assert info["lambda_star"] == lock_slip
