"""The ``surfaces`` evaluation suite (train/scenarios.py): its composition, its scenarios'
env configs, the ABS ideal on surface presets and surface profiles against an independent
integration (docs/model.md 8 and 9), and the per-surface observer table of the evaluation."""

from __future__ import annotations

import csv
import itertools

import gymnasium as gym
import numpy as np
import pytest
from conftest import VEHICLE
from reference import SURFACES

import envs
from envs.actuator import HYDRAULIC
from envs.friction import make_friction_model
from envs.road import SurfaceProfile
from train.__main__ import main
from train.evaluate import observer_by_surface, observer_table, run_episode, single_surface
from train.scenarios import (
    NOISE_OBSERVER,
    SUITES,
    SURFACES_MAX_TIME,
    Scenario,
    get_suite,
    ideal_distance,
    locked_ideal_distance,
)

BURCKHARDT = {name: q[:3] for name, q in SURFACES["burckhardt"].items()}  # c1, c2, c3
MAGIC_FORMULA = SURFACES["magic_formula"]  # B, C, D, E (the reference's docs/model.md 9 table)
V_STOP = 0.5  # [m/s] the env's default stopping speed


# -- an independent ideal: brute-force peak, Gauss-Legendre quadrature -----------------


def mu_star(model: str, preset: str, v: np.ndarray, max_slip: float) -> np.ndarray:
    """The largest mu of the docs/model.md 9 formula on 50001 slips in [0, max_slip], per speed
    ``v`` [m/s] (theta 1)."""
    s = np.linspace(0.0, max_slip, 50_001)[:, None]
    if model == "burckhardt":
        c1, c2, c3 = BURCKHARDT[preset]
        mu = (c1 * (1.0 - np.exp(-c2 * s)) - c3 * s) * np.exp(-0.02 * np.asarray(v))[None, :]
    else:
        b, c, d, e = MAGIC_FORMULA[preset]
        mu = np.broadcast_to(d * np.sin(c * np.arctan(b * s - e * (b * s - np.arctan(b * s)))),
                             (s.size, np.size(v)))
    return mu.max(axis=0)


def distance(model: str, preset: str, v_low: float, v_high: float,
             max_slip: float = 0.5, nodes: int = 64, power: int = 1) -> float:
    """``integral from v_low to v_high of v^power/(g*mu_star(v) + sigma_v*g*v) dv``, by
    ``nodes``-point Gauss-Legendre quadrature (the integrand is smooth in v): the ideal
    stop's distance [m] (``power`` 1) or duration [s] (``power`` 0)."""
    x, w = np.polynomial.legendre.leggauss(nodes)
    v = 0.5 * (v_high - v_low) * x + 0.5 * (v_high + v_low)
    f = v**power / (VEHICLE.g * mu_star(model, preset, v, max_slip)
                    + VEHICLE.sigma_v * VEHICLE.g * v)
    return float(0.5 * (v_high - v_low) * np.sum(w * f))


def two_piece_distance(model: str, first: str, change_m: float, second: str,
                       v0: float) -> float:
    """The ideal stop on ``first`` for ``change_m`` metres, then on ``second``: the speed
    ``v1`` at the change solves ``distance(first, v1, v0) = change_m`` (bisection), and the
    stop is ``change_m + distance(second, v_stop, v1)``."""
    lo, hi = V_STOP, v0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if distance(model, first, mid, v0) < change_m else (mid, hi)
    return change_m + distance(model, second, V_STOP, 0.5 * (lo + hi))


@pytest.mark.parametrize(("model", "preset"),
                         [("burckhardt", p) for p in BURCKHARDT]
                         + [("magic_formula", p) for p in MAGIC_FORMULA])
def test_ideal_on_a_preset_against_an_independent_integration(model, preset):
    for v0 in (20.0, 35.0):
        s = Scenario("t", model, 1.0, v0, surface=preset)
        assert ideal_distance(s) == pytest.approx(distance(model, preset, V_STOP, v0), rel=2e-5)
        assert locked_ideal_distance(s) == pytest.approx(
            distance(model, preset, V_STOP, v0, max_slip=1.0), rel=2e-5)


def test_ideal_on_ice_and_snow_closed_forms():
    """Burckhardt ice (c3 = 0) under the ABS takes slip 0.5: mu_star = c1*(1 -
    exp(-0.5*c2))*exp(-c4*v), and Magic Formula snow peaks at sin = 1: mu_star = D = 0.3
    at every speed, so with a = g*D, b = sigma_v*g the distance is
    ``(v0 - v_stop)/b - a/b^2 * ln((a + b*v0)/(a + b*v_stop))``. The ideal's trapezoid
    rule on 240 speeds is within 1e-5 of it."""
    a, b = VEHICLE.g * 0.3, VEHICLE.sigma_v * VEHICLE.g
    closed = (35.0 - V_STOP) / b - a / b**2 * np.log((a + b * 35.0) / (a + b * V_STOP))
    assert ideal_distance(Scenario("t", "magic_formula", 1.0, 35.0, surface="snow")) == (
        pytest.approx(closed, rel=1e-5))
    c1, c2, _ = BURCKHARDT["ice"]
    x, w = np.polynomial.legendre.leggauss(64)
    v = 0.5 * (35.0 - V_STOP) * x + 0.5 * (35.0 + V_STOP)
    mu = c1 * (1.0 - np.exp(-0.5 * c2)) * np.exp(-0.02 * v)
    want = 0.5 * (35.0 - V_STOP) * np.sum(w * v / (VEHICLE.g * mu + b * v))
    assert ideal_distance(Scenario("t", "burckhardt", 1.0, 35.0, surface="ice")) == (
        pytest.approx(want, rel=2e-5))


@pytest.mark.parametrize(("first", "change_m", "second"),
                         [("dry_asphalt", 25.0, "snow"), ("snow", 15.0, "dry_asphalt"),
                          ("wet_asphalt", 20.0, "ice")])
def test_ideal_on_a_surface_profile_against_a_two_piece_integration(first, change_m, second):
    s = Scenario("t", "burckhardt", 1.0, 30.0, surface=((0.0, first), (change_m, second)))
    want = two_piece_distance("burckhardt", first, change_m, second, 30.0)
    assert ideal_distance(s) == pytest.approx(want, rel=1e-4)
    # the surface ahead matters only after the change: between the two constant roads
    one = [ideal_distance(Scenario("t", "burckhardt", 1.0, 30.0, surface=p))
           for p in (first, second)]
    assert min(one) < ideal_distance(s) < max(one)


def test_ideal_on_a_surface_and_theta_profile_together():
    """Both profiles change the road: the pieces are every start of either; a theta of 2
    halves mu_star (the curve is scaled by 1/theta)."""
    s = Scenario("t", "magic_formula", ((0.0, 1.0), (10.0, 2.0)), 25.0,
                 surface=((0.0, "dry"), (30.0, "wet")))
    x, w = np.polynomial.legendre.leggauss(64)

    def dist(mu, v_low, v_high):  # constant mu
        v = 0.5 * (v_high - v_low) * x + 0.5 * (v_high + v_low)
        f = v / (VEHICLE.g * mu + VEHICLE.sigma_v * VEHICLE.g * v)
        return 0.5 * (v_high - v_low) * np.sum(w * f)

    def speed_after(mu, v_high, metres):  # bisection on dist(mu, v, v_high) = metres
        lo, hi = V_STOP, v_high
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if dist(mu, mid, v_high) < metres else (mid, hi)
        return 0.5 * (lo + hi)

    # dry at theta 1 (peak D = 1), dry at theta 2 (0.5), wet at theta 2 (0.41)
    v1 = speed_after(1.0, 25.0, 10.0)
    v2 = speed_after(0.5, v1, 20.0)
    assert ideal_distance(s) == pytest.approx(30.0 + dist(0.41, V_STOP, v2), rel=1e-4)


# -- the suite ----------------------------------------------------------------------


def test_surfaces_suite_composition():
    suite = get_suite("surfaces")
    assert len(suite) == 30
    assert len({s.name for s in suite}) == len(suite)
    assert all(s.theta == 1.0 for s in suite)
    single = [s for s in suite if single_surface(s)]
    assert sorted((s.friction_model, s.surface, s.v0) for s in single) == sorted(
        [("burckhardt", p, v) for p, v in itertools.product(BURCKHARDT, (20.0, 35.0))]
        + [("magic_formula", p, v) for p, v in itertools.product(MAGIC_FORMULA, (20.0, 35.0))])
    profiles = {s.surface: s.v0 for s in suite if isinstance(s.surface, tuple)}
    assert profiles == {
        ((0.0, "dry_asphalt"), (25.0, "snow")): 30.0,
        ((0.0, "snow"), (15.0, "dry_asphalt")): 30.0,
        ((0.0, "wet_asphalt"), (20.0, "ice")): 30.0,
        ((0.0, "dry_cobblestone"), (20.0, "wet_asphalt")): 30.0,
    }
    noisy = {(s.surface, s.v0, s.omega_noise) for s in suite if s.omega_noise}
    assert noisy == {("wet_asphalt", 35.0, 0.03), ("snow", 35.0, 0.03)}
    assert all(s.observer == NOISE_OBSERVER for s in suite if s.omega_noise)
    hydraulic = {(s.surface, s.v0) for s in suite if s.actuator == "hydraulic"}
    assert hydraulic == {("dry_asphalt", 35.0), ("snow", 35.0)}
    assert {s.friction_model for s in suite if s.actuator == "hydraulic"} <= {"burckhardt"}


def test_demo_suite_mixes_both_suites_on_every_built_in_model():
    """The demo's 16 stops are stops of ``standard`` and ``surfaces``, the same
    scenarios (not copies that could drift), on all five models, with a surface change,
    a theta change, noise and the hydraulic modulator among them."""
    demo = get_suite("demo")
    named = {s.name: s for s in (*get_suite("standard"), *get_suite("surfaces"))}
    assert len(demo) == 16 and all(s == named[s.name] for s in demo)
    assert {s.friction_model for s in demo} == {"lugre_dynamic", "lugre_pseudo_static",
                                                "parameter_based", "burckhardt",
                                                "magic_formula"}
    from_standard = {s.name for s in get_suite("standard")}
    assert sum(s.name in from_standard for s in demo) == 10
    assert any(isinstance(s.surface, tuple) for s in demo)
    assert any(isinstance(s.theta, tuple) for s in demo)
    assert any(s.omega_noise for s in demo) and any(s.actuator == "hydraulic" for s in demo)


def test_surfaces_suite_time_limit_covers_the_slowest_stops():
    """Ice from 35 m/s: the ideal Burckhardt stop lasts 32.4 s, beyond the env's
    registered 30 s limit; every stop of the suite may last 1.8 times the slowest ideal
    one, and an episode ends at its scenario's ``max_time``."""
    durations = {(s.friction_model, s.surface, s.v0): distance(
        s.friction_model, s.surface, V_STOP, s.v0, power=0)
        for s in get_suite("surfaces") if single_surface(s)}
    assert durations["burckhardt", "ice", 35.0] == pytest.approx(32.44, abs=0.01)
    assert max(durations.values()) == durations["burckhardt", "ice", 35.0]
    assert all(s.max_time == SURFACES_MAX_TIME >= 1.8 * durations["burckhardt", "ice", 35.0]
               for s in get_suite("surfaces"))
    short = Scenario("t", "burckhardt", 1.0, 35.0, surface="ice", max_time=2.0)
    row, _ = run_episode("slip_tracking", short, 0)
    assert row["stopping_time_s"] == pytest.approx(2.0) and not row["terminated"]
    for bad in (0, float("inf")):
        with pytest.raises(ValueError, match=f"max_time must be finite and > 0 s, got {bad}"):
            Scenario("t", "burckhardt", 1.0, 35.0, max_time=bad)


def test_scenario_labels_config_and_errors():
    profile = Scenario("p", "burckhardt", 1.0, 30.0, surface=((0.0, "dry_asphalt"),
                                                              (25.0, "snow")))
    assert profile.surface_label == "dry_asphalt@0m -> snow@25m"
    assert Scenario("s", "magic_formula", 1.0, 20.0, surface="wet").surface_label == "wet"
    assert Scenario("n", "parameter_based", 2.5, 20.0).surface_label == ""
    assert profile.config() == {
        "friction_model": "burckhardt", "theta": 1.0, "v0": 30.0, "omega_noise": 0.0,
        "observer": {}, "surface": [(0.0, "dry_asphalt"), (25.0, "snow")],
    }
    assert "surface" not in Scenario("n", "parameter_based", 2.5, 20.0).config()
    hydraulic = Scenario("h", "burckhardt", 1.0, 35.0, surface="snow", actuator="hydraulic")
    assert hydraulic.config()["actuator"] == "hydraulic"
    with pytest.raises(ValueError, match=r"^Scenario 'x': config key 'actuator' must be one "
                       r"of \['ideal', 'hydraulic'\], got 'pneumatic'$"):
        Scenario("x", "burckhardt", 1.0, 20.0, actuator="pneumatic")
    with pytest.raises(ValueError, match="^Scenario 'x': config key 'surface' must be None, a "
                       "surface preset of 'burckhardt'"):
        Scenario("x", "burckhardt", 1.0, 20.0, surface="gravel")
    with pytest.raises(ValueError, match="^Scenario 'x': config key 'surface' needs a friction "
                       "model with surface presets.*'parameter_based' has none, got 'snow'$"):
        Scenario("x", "parameter_based", 1.0, 20.0, surface="snow")
    with pytest.raises(ValueError, match="^Scenario 'x': config key 'surface': surface profile "
                       "must start at distance 0"):
        Scenario("x", "burckhardt", 1.0, 20.0, surface=((5.0, "snow"),))
    with pytest.raises(ValueError, match="^Scenario 'x': config key 'v0' must exceed v_stop"):
        Scenario("x", "burckhardt", 1.0, 0.2)


@pytest.mark.parametrize("name", ["burckhardt_dry_asphalt_to_snow", "magic_formula_wet_v20"])
def test_surface_scenario_config_round_trip_through_the_env(name):
    """``Scenario.config()`` made into the env: the env's road is the scenario's, and the
    friction it reports is the preset's curve at the distance travelled."""
    scenario = next(s for s in get_suite("surfaces") if s.name == name)
    env = gym.make(envs.ENV_ID, **scenario.config())
    cfg = env.unwrapped.config
    assert cfg["friction_model"].name == scenario.friction_model
    assert cfg["v0"] == scenario.v0 and cfg["theta"] == 1.0
    pieces = scenario.surface if isinstance(scenario.surface, tuple) else ((0.0, scenario.surface),)
    if isinstance(scenario.surface, tuple):
        assert cfg["surface"] == SurfaceProfile(scenario.surface)
    else:
        assert cfg["surface"] == scenario.surface
    env.reset(seed=0)
    seen = set()
    for _ in range(4000):
        _, _, terminated, truncated, info = env.step(np.array([-0.2], dtype=np.float32))
        d = info["distance"]
        preset = [p for start, p in pieces if start <= d][-1]
        model = make_friction_model(scenario.friction_model, surface=preset)
        if 0.5 < d and all(abs(d - start) > 0.5 for start, _ in pieces[1:]):  # off a change
            assert info["mu"] == pytest.approx(
                model.mu_steady(info["slip"], info["v"], 1.0), rel=1e-6, abs=1e-9)
            seen.add(preset)
        if terminated or truncated:
            break
    assert seen == {p for _, p in pieces}
    env.close()


def test_hydraulic_scenario_brakes_through_the_modulator():
    """Full pressure through the hydraulic modulator of ``envs.actuator.HYDRAULIC``: the
    applied pressure waits out the 10 ms dead time, then ramps at the 15,000 psi/s build
    rate (the lag's pull towards p_max = 8000 psi exceeds it up to about 7,800 psi), and
    the ideal actuator applies p_max in the first period."""
    assert (HYDRAULIC["actuator_delay"], HYDRAULIC["build_rate"]) == (0.010, 15_000.0)
    scenario = next(s for s in get_suite("surfaces") if s.name == "burckhardt_snow_hydraulic")
    row, trace = run_episode("full_pressure", scenario, 0)
    assert row["actuator"] == "hydraulic" and row["terminated"]
    t, p = trace["time"], trace["pressure"]
    ramp = p < 7000.0
    assert t[ramp].max() == pytest.approx(0.010 + 7000.0 / 15_000.0, abs=0.005)
    np.testing.assert_allclose(p[ramp], 15_000.0 * np.maximum(t[ramp] - 0.010, 0.0),
                               atol=1e-6)
    ideal = Scenario("i", "burckhardt", 1.0, 35.0, surface="snow", max_time=60.0)
    _, trace = run_episode("full_pressure", ideal, 0)
    assert trace["pressure"][1] == 8000.0


# -- the observer table -------------------------------------------------------------


def test_observer_by_surface_aggregates_the_single_surface_stops():
    suite = [Scenario("a20", "burckhardt", 1.0, 20.0, surface="snow"),
             Scenario("a35", "burckhardt", 1.0, 35.0, surface="snow"),
             Scenario("noisy", "burckhardt", 1.0, 35.0, 0.03, NOISE_OBSERVER, surface="snow"),
             Scenario("prof", "burckhardt", 1.0, 30.0,
                      surface=((0.0, "snow"), (10.0, "ice"))),
             Scenario("seed", "parameter_based", 1.0, 20.0),
             Scenario("mf", "magic_formula", 1.0, 20.0, surface="snow")]
    rows = [{"scenario": name, "policy": policy, "mu_hat_rmse": rmse, "mu_hat_max_err": err}
            for name, policy, rmse, err in (
                ("a20", "p", 0.01, 0.05), ("a35", "p", 0.03, 0.04),
                ("noisy", "p", 0.5, 0.9), ("prof", "p", 0.7, 0.8), ("seed", "p", 0.6, 0.6),
                ("mf", "p", 0.002, 0.003), ("a20", "q", 0.1, 0.2))]
    got = observer_by_surface(rows, suite)
    assert got == [
        {"policy": "p", "friction_model": "burckhardt", "surface": "snow", "episodes": 2,
         "mu_hat_rmse": pytest.approx(0.02), "mu_hat_max_err": 0.05},
        {"policy": "p", "friction_model": "magic_formula", "surface": "snow", "episodes": 1,
         "mu_hat_rmse": 0.002, "mu_hat_max_err": 0.003},
        {"policy": "q", "friction_model": "burckhardt", "surface": "snow", "episodes": 1,
         "mu_hat_rmse": 0.1, "mu_hat_max_err": 0.2},
    ]
    assert observer_table(got).splitlines() == [
        "| friction_model | surface | p | q |", "|---|---|---|---|",
        "| burckhardt | snow | 0.0200 / 0.0500 | 0.1000 / 0.2000 |",
        "| magic_formula | snow | 0.0020 / 0.0030 | - |"]


def test_evaluate_writes_the_observer_and_family_tables(tmp_path, monkeypatch, capsys):
    """A two-surface suite through ``python -m train evaluate``: one summary row per
    policy and model family, the observer table from the episodes' own rows."""
    tiny = [Scenario("b_snow", "burckhardt", 1.0, 8.0, surface="snow"),
            Scenario("m_dry", "magic_formula", 1.0, 8.0, surface="dry"),
            Scenario("b_change", "burckhardt", 1.0, 8.0,
                     surface=((0.0, "dry_asphalt"), (2.0, "snow")))]
    monkeypatch.setitem(SUITES, "tiny", lambda: tiny)
    monkeypatch.setattr("train.__main__.SUITE_NAMES", (*SUITES,))  # the parser's choices
    assert main(["evaluate", "--policy", "slip_tracking", "--suite", "tiny", "--out",
                 str(tmp_path), "--no-plots"]) == 0
    assert "| friction_model | surface | slip_tracking |" in capsys.readouterr().out
    with open(tmp_path / "results.csv") as fh:
        rows = {r["scenario"]: r for r in csv.DictReader(fh)}
    assert rows["b_change"]["surface"] == "dry_asphalt@0m -> snow@2m"
    assert rows["b_snow"]["actuator"] == "ideal"
    with open(tmp_path / "summary.csv") as fh:
        families = {r["friction_model"]: int(r["episodes"]) for r in csv.DictReader(fh)}
    assert families == {"burckhardt": 2, "magic_formula": 1, "all": 3}
    with open(tmp_path / "observer.csv") as fh:
        observer = list(csv.DictReader(fh))
    assert [(o["friction_model"], o["surface"]) for o in observer] == [
        ("burckhardt", "snow"), ("magic_formula", "dry")]
    for o, name in zip(observer, ("b_snow", "m_dry"), strict=True):
        assert float(o["mu_hat_rmse"]) == float(rows[name]["mu_hat_rmse"])
        assert float(o["mu_hat_max_err"]) == float(rows[name]["mu_hat_max_err"])


@pytest.mark.parametrize(("model", "preset"),
                         [("burckhardt", p) for p in BURCKHARDT]
                         + [("magic_formula", p) for p in MAGIC_FORMULA])
def test_observer_error_sits_at_the_ends_of_the_stop(model, preset):
    """Under ``slip_tracking`` on the suite's single-surface stops (20 and 35 m/s),
    ``|mu_hat - mu|`` stays below 0.006 from 0.3 s after the brake onset to 0.3 s before
    the stop; the episode's largest error lies in those first or last 0.3 s (the
    observer converging from free rolling, and the last few m/s)."""
    stops = [s for s in get_suite("surfaces")
             if single_surface(s) and (s.friction_model, s.surface) == (model, preset)]
    assert [s.v0 for s in stops] == [20.0, 35.0]
    for scenario in stops:
        row, trace = run_episode("slip_tracking", scenario, 0)
        t = trace["time"][1:]
        err = np.abs(trace["mu_hat"][1:] - trace["mu"][1:])
        middle = (t > 0.3) & (t < t[-1] - 0.3)
        assert err[middle].max() < 0.006, scenario.name
        assert err[~middle].max() == row["mu_hat_max_err"], scenario.name
