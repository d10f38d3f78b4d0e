"""The paper-reproduction command (python -m train paper) in its quick mode, checked against
independent references: the invariant zero sigma_v*g, the hold level from docs/model.md's
steady-state value, and the paper's initial mismatch."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from envs.friction import make_friction_model
from train import paper

SIGMA_V_G = 0.005 * 9.81  # [1/s] decay rate of e_v: the invariant zero of (A, D, C)
FN = 1701.0 * 9.81 / 4.0  # [N] normal load on one wheel
# docs/model.md 3.1: dynamic LuGre at theta = 1, 20 m/s peaks at the locked wheel, mu = 0.6065.
HOLD_DYNAMIC_THETA1 = 0.323 * 0.9 * 0.6065 * FN / 0.9  # [psi]
NOISE_FREE = "lugre_dynamic_theta1"
NOISY = "lugre_dynamic_theta1_noise3pct"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """Run ``python -m train paper --quick`` once into a temporary folder."""
    out = tmp_path_factory.mktemp("paper")
    returned = paper.reproduce(out, quick=True)
    with open(out / "convergence.csv", newline="") as f:
        rows = {r["scenario"]: r for r in csv.DictReader(f)}
    return out, rows, returned


def test_files_are_written(quick_run):
    out, rows, _ = quick_run
    assert set(rows) == {NOISE_FREE, NOISY}
    for name in (NOISE_FREE, NOISY, "mu_lugre_dynamic"):
        png = (out / f"{name}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    for name in (NOISE_FREE, NOISY):
        assert (out / "traces" / f"{name}.npz").is_file()
    assert (out / "run.json").is_file()
    md = (out / "convergence.md").read_text().splitlines()
    assert md[0].startswith("| model |") and sum(line.startswith("| lugre") for line in md) == 2


def test_csv_has_the_columns_and_matches_the_returned_rows(quick_run):
    out, rows, returned = quick_run
    with open(out / "convergence.csv", newline="") as f:
        assert tuple(csv.reader(f).__next__()) == paper.CONVERGENCE_COLUMNS
    assert [r["scenario"] for r in returned] == [NOISE_FREE, NOISY]
    for r in returned:
        assert float(rows[r["scenario"]]["mu_err_rms"]) == pytest.approx(r["mu_err_rms"], 1e-6)


def test_noise_free_convergence_is_physical(quick_run):
    row = quick_run[1][NOISE_FREE]
    assert float(row["t_end_s"]) == pytest.approx(1.0, abs=1e-6)  # quick: 1 s, no stop
    assert float(row["hold_psi"]) == pytest.approx(HOLD_DYNAMIC_THETA1, rel=1e-3)
    assert 0.0 < float(row["ey_settle_s"]) <= 0.05  # the 31 rad/s mismatch is reached fast
    assert float(row["mu_err_rms"]) < 0.01
    assert float(row["mu_err_max"]) < 0.02
    assert float(row["ev_rate_fit_1_s"]) == pytest.approx(SIGMA_V_G, rel=0.10)
    assert float(row["ev_rate_theory_1_s"]) == pytest.approx(SIGMA_V_G, rel=1e-9)
    assert math.isnan(float(row["t_lock_s"]))  # 1 s at 90 % of the peak torque: no lock


def test_noisy_run_is_worse_but_still_tracks(quick_run):
    rows = quick_run[1]
    noisy, clean = rows[NOISY], rows[NOISE_FREE]
    assert float(noisy["noise"]) == 0.03 and float(noisy["tau_mu_s"]) > 0
    assert float(clean["mu_err_rms"]) < float(noisy["mu_err_rms"]) < 0.1
    assert float(noisy["ev_rate_fit_1_s"]) == pytest.approx(SIGMA_V_G, rel=0.10)
    assert 0.0 < float(noisy["ey_settle_s"]) <= 0.1


def test_traces_start_from_the_paper_mismatch_and_decay_at_the_invariant_zero(quick_run):
    tr = np.load(quick_run[0] / "traces" / f"{NOISE_FREE}.npz")
    assert tr["t"][0] == 0.0 and tr["v"][0] == 40.0
    assert tr["omega"][0] == pytest.approx(40.0 / 0.323)
    assert tr["omega_hat"][0] - tr["omega"][0] == pytest.approx(31.0)
    assert tr["v_hat"][0] == pytest.approx(50.0)
    np.testing.assert_allclose(tr["e_v"], tr["v"] - tr["v_hat"])
    # During sliding e_v' = -sigma_v*g*e_v exactly: check it end to end from t = 0.1 s.
    i = int(np.searchsorted(tr["t"], 0.1))
    expected = tr["e_v"][i] * np.exp(-SIGMA_V_G * (tr["t"][-1] - tr["t"][i]))
    assert tr["e_v"][-1] == pytest.approx(expected, rel=1e-3)
    # The ramp: linear over 0.5 s to the hold level.
    assert tr["pressure"][-1] == pytest.approx(HOLD_DYNAMIC_THETA1, rel=1e-3)
    assert np.all(np.diff(tr["pressure"]) >= 0)


def test_metric_helpers_on_synthetic_traces():
    t = np.linspace(0.0, 2.0, 401)
    assert paper.decay_rate(t, -7.0 * np.exp(-0.3 * t)) == pytest.approx(0.3, rel=1e-9)
    assert paper.settle_time(t, t > 0.5) == pytest.approx(t[t > 0.5][0])
    assert math.isnan(paper.settle_time(t, t < 1.0))
    omega = np.where((t >= 0.5) & (t <= 1.0), 0.0, 10.0)
    tr = {"t": t, "omega": omega, "v": np.full_like(t, 20.0), "v_stop": np.array(0.5)}
    assert paper.locked_intervals(tr) == [(0.5, 1.0)]
    assert paper.lock_time(tr) == 0.5
    assert not paper.turning(tr)[(t >= 0.5) & (t <= 1.0)].any()
    assert paper.before_lock(tr).sum() == np.count_nonzero(t < 0.5)


def test_the_paper_runs_the_seeds_constant_damping(quick_run):
    """Dynamic LuGre as the seed prints it (vd = inf: constant sigma1), recorded in
    run.json; the other models are the package's defaults."""
    assert paper.seed_model("lugre_dynamic").params.vd == math.inf
    for name in ("lugre_pseudo_static", "parameter_based"):
        assert paper.seed_model(name) == make_friction_model(name)
    info = json.loads((quick_run[0] / "run.json").read_text())
    assert info["friction_parameters"] == {"lugre_dynamic": {"vd": "inf"}}
