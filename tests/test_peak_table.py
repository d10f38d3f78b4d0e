"""train.peak_table: the estimation table's metrics on hand-built traces (known RMSE, worst
error, re-convergence time), the shortfall against Burckhardt's closed-form peak, and a
tiny closed-loop rollout against the true friction potential."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.friction import make_friction_model
from envs.friction.potential import FrictionPotential
from envs.peak_estimator import PEAK_ESTIMATORS, LearnedPeakEstimator
from train import peak_table as pt

DT = 0.005  # [s] the env's control period
LOCK_SLIP = 0.5
DRY = (1.2801, 23.99, 0.52)  # Burckhardt dry asphalt: c1, c2, c3 (c4 = 0.02 s/m)
SNOW = (0.1946, 94.129, 0.0646)


def burckhardt_mu(s, v, c1, c2, c3, c4=0.02, theta=1.0):
    """mu = (c1*(1 - exp(-c2*s)) - c3*s) * exp(-c4*v) / theta (docs/model.md 9)."""
    return (c1 * (1.0 - np.exp(-c2 * s)) - c3 * s) * np.exp(-c4 * v) / theta


def synthetic(n: int, slip_err, mu_max_rel=0.0, shortfall=0.0, v=None) -> dict:
    """A stop of ``n`` periods with lambda* 0.1, mu_max 0.8 and the given errors."""
    time = np.arange(n) * DT
    lam = np.full(n, 0.1)
    mu_max = np.full(n, 0.8)
    return {"time": time, "v": np.full(n, 20.0) if v is None else v, "theta": np.ones(n),
            "lambda_star": lam, "lambda_star_hat": lam + slip_err, "mu_max": mu_max,
            "mu_max_hat": mu_max * (1.0 + np.broadcast_to(mu_max_rel, (n,))),
            "shortfall": mu_max * np.broadcast_to(shortfall, (n,)), "surface": None}


def test_window_samples_rmse_and_worst():
    n = 400  # 2 s
    a = np.zeros(n)
    b = np.zeros(n)
    a[20], b[20] = 0.02, -0.04  # at 0.1 s
    a[100], b[100] = 0.03, 0.0  # at 0.5 s
    # the rest (t >= 1 s, v > 3 m/s): stop a has +0.01 on 200 periods; stop b has -0.02
    # on the 100 periods up to 1.5 s, then v drops below 3 m/s (not scored) with error 1
    a[200:] = 0.01
    b[200:300] = -0.02
    b[300:] = 1.0
    vb = np.where(np.arange(n) < 300, 20.0, 2.0)
    traces = [synthetic(n, a, mu_max_rel=a), synthetic(n, b, shortfall=np.abs(b), v=vb)]
    s = pt.window_samples(traces, DT)
    rmse, worst = pt.rmse_worst(s["0.1 s", "slip"])
    assert rmse == pytest.approx(math.sqrt((0.02**2 + 0.04**2) / 2), rel=1e-12)
    assert worst == pytest.approx(0.04, rel=1e-12)
    assert pt.rmse_worst(s["0.5 s", "slip"]) == pytest.approx((math.sqrt(0.03**2 / 2), 0.03))
    assert s["rest", "slip"].size == 300
    rmse, worst = pt.rmse_worst(s["rest", "slip"])
    assert rmse == pytest.approx(math.sqrt((200 * 0.01**2 + 100 * 0.02**2) / 300), rel=1e-12)
    assert worst == pytest.approx(0.02, rel=1e-12)
    # the shortfall and the peak error as fractions of mu_max
    rmse, worst = pt.rmse_worst(s["rest", "shortfall"])
    assert rmse == pytest.approx(math.sqrt(100 * 0.02**2 / 300), rel=1e-9)
    assert pt.rmse_worst(s["0.1 s", "mu_max"])[1] == pytest.approx(0.02, rel=1e-9)
    # a stop shorter than 1 s gives no sample there
    short = pt.window_samples([synthetic(150, np.zeros(150))], DT)
    assert short["1 s", "slip"].size == 0 and short["0.5 s", "slip"].size == 1
    assert all(math.isnan(x) for x in pt.rmse_worst(short["1 s", "slip"]))


def test_reconvergence_time():
    n = 400
    err = np.full(n, 0.1)
    err[100:] = 0.01  # within 0.03 from t = 0.5 s
    trace = synthetic(n, err)
    assert pt.reconvergence_time(trace, 60) == pytest.approx(0.5 - 0.3, abs=1e-12)
    err[140] = 0.05  # a relapse at 0.7 s, inside the 0.2 s window: converged from 0.705 s
    assert pt.reconvergence_time(synthetic(n, err), 60) == pytest.approx(0.705 - 0.3, abs=1e-12)
    # the shortfall counts too: above 1 % of mu_max until 1.2 s
    shortfall = np.where(np.arange(n) < 240, 0.02, 0.0)
    assert pt.reconvergence_time(synthetic(n, err, shortfall=shortfall), 60) == pytest.approx(
        1.2 - 0.3, abs=1e-12)
    # within only for the last 0.1 s of the stop: not within
    late = np.full(n, 0.1)
    late[380:] = 0.0
    assert pt.reconvergence_time(synthetic(n, late), 60) is None
    # exactly 0.2 s of the stop left (periods 360..399 span 0.195 s): not within
    late[360:] = 0.0
    assert pt.reconvergence_time(synthetic(n, late), 60) is None
    late[359:] = 0.0  # 359..399 span 0.2 s
    assert pt.reconvergence_time(synthetic(n, late), 60) == pytest.approx(1.795 - 0.3)


def test_change_period():
    trace = synthetic(100, np.zeros(100))
    assert pt.change_period(trace) is None
    trace["theta"] = np.where(np.arange(100) >= 37, 4.0, 1.0)
    assert pt.change_period(trace) == 37
    trace = synthetic(100, np.zeros(100))
    trace["surface"] = np.tile(np.r_[DRY, 0.02], (100, 1))
    trace["surface"][55:, :3] = SNOW
    assert pt.change_period(trace) == 55


def test_shortfall_against_burckhardt_closed_form():
    model = make_friction_model("burckhardt")
    n = 50
    v = np.linspace(30.0, 5.0, n)
    hat = np.linspace(0.02, 0.45, n)
    records = np.tile(model.surface_vector("dry_asphalt"), (n, 1))
    records[n // 2:] = model.surface_vector("snow")
    trace = {"v": v, "theta": np.ones(n), "lambda_star_hat": hat, "surface": records}
    out = pt.add_shortfall(trace, model, LOCK_SLIP)
    c = np.array([DRY] * (n // 2) + [SNOW] * (n - n // 2))
    star = np.log(c[:, 0] * c[:, 1] / c[:, 2]) / c[:, 1]  # MODEL.md 11
    peak = burckhardt_mu(star, v, *c.T)
    np.testing.assert_allclose(out["mu_peak"], peak, rtol=1e-9)
    np.testing.assert_allclose(out["shortfall"], peak - burckhardt_mu(hat, v, *c.T),
                               rtol=1e-9, atol=1e-12)


def test_tiny_rollout_against_the_friction_potential(tmp_path):
    cases = [pt.Case("burckhardt", "dry_asphalt", 1.0, "dry_asphalt", 12.0),
             pt.Case("burckhardt", "snow", 1.0, "snow", 8.0, 0.03, observer={"tau_mu": 0.05})]
    traces = pt.rollout("burckhardt", "slip_tracking", cases, "rls", seed=3)
    for trace, c in zip(traces, (DRY, SNOW), strict=True):
        assert trace["v"][-1] <= 0.5 + 1e-9 and trace["v"][-2] > 0.5  # one whole stop
        star = math.log(c[0] * c[1] / c[2]) / c[1]  # speed-independent
        np.testing.assert_allclose(trace["lambda_star"], star, rtol=1e-6)
        assert trace["shortfall"].min() >= -1e-9
        np.testing.assert_allclose(trace["mu_peak"], burckhardt_mu(star, trace["v"], *c),
                                   rtol=1e-9)
    cases = [pt.Case("parameter_based", "theta 2.5", 2.5, None, 10.0)]
    (trace,) = pt.rollout("parameter_based", "slip_tracking", cases, "rls")
    model = make_friction_model("parameter_based")
    lam, mu = FrictionPotential(model, LOCK_SLIP).at(trace["v"], trace["theta"])
    np.testing.assert_array_equal(trace["lambda_star"], lam)
    np.testing.assert_array_equal(trace["mu_max"], mu)
    for k in np.linspace(0, trace["v"].size - 1, 5).astype(int):
        slip, peak = model.peak(trace["v"][k], 2.5, LOCK_SLIP)
        assert trace["lambda_star"][k] == pytest.approx(slip, abs=2e-3)
        assert trace["mu_peak"][k] == pytest.approx(peak, rel=1e-12)
    assert trace["shortfall"].min() >= -1e-9
    text = pt.write_table([(cases[0], "slip_tracking", trace)], tmp_path, "t")
    assert "| parameter_based | theta 2.5 | slip_tracking |" in text


def test_cli_names_and_bad_input(tmp_path):
    from train.__main__ import PEAK_ESTIMATOR_NAMES

    assert set(PEAK_ESTIMATOR_NAMES) == set(PEAK_ESTIMATORS)
    with pytest.raises(ValueError, match="peak_estimator"):
        pt.estimation_table("kalman", tmp_path)
    with pytest.raises(ValueError, match="controllers"):
        pt.estimation_table("rls", tmp_path, controllers=["no_such"])
    if not LearnedPeakEstimator.WEIGHTS.is_file():
        assert pt.estimation_table("learned", tmp_path) is None
        assert not (tmp_path / "estimation.md").exists()
