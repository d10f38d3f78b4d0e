"""The built-in surface models (docs/model.md 9): Burckhardt and the Magic Formula with their
presets, against their formulas; the core's Jacobian against finite differences; per-car
presets in the core; the env config's ``surface`` (a preset or a profile over distance).
The core against the fine-step reference is in test_core_reference.py."""

from __future__ import annotations

import math
import pickle

import gymnasium as gym
import numba as nb
import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure

from envs import ENV_ID
from envs.config import default_config, resolve_config
from envs.friction import (
    BURCKHARDT_PRESETS,
    MAGIC_FORMULA_PRESETS,
    SURFACE_MODELS,
    Burckhardt,
    MagicFormula,
    make_friction_model,
    surfaces,
)
from envs.friction.burckhardt import burckhardt_vr_terms
from envs.friction.example_user_model import BurckhardtExample
from envs.friction.magic_formula import magic_formula_vr_terms
from envs.road import SurfaceProfile
from envs.simulator import Simulator

BURCKHARDT = {  # docs/model.md 9: c1, c2, c3, peak slip (None: no interior peak)
    "dry_asphalt": (1.2801, 23.99, 0.52, 0.170),
    "wet_asphalt": (0.857, 33.822, 0.347, 0.131),
    "dry_concrete": (1.1973, 25.168, 0.5373, 0.160),
    "dry_cobblestone": (1.3713, 6.4565, 0.6691, 0.400),
    "wet_cobblestone": (0.4004, 33.708, 0.1204, 0.140),
    "snow": (0.1946, 94.129, 0.0646, 0.060),
    "ice": (0.05, 306.39, 0.0, None),
}
MAGIC_FORMULA = {  # docs/model.md 9: B, C, D, E, peak slip
    "dry": (10.0, 1.9, 1.0, 0.97, 0.180),
    "wet": (12.0, 2.3, 0.82, 1.0, 0.088),
    "snow": (5.0, 2.0, 0.3, 1.0, 0.311),
    "ice": (4.0, 2.0, 0.1, 1.0, 0.389),
}
SLIPS = np.array([0.0, 1e-6, 0.02, 0.06, 0.1, 0.17, 0.3, 0.5, 0.8, 1.0])


def burckhardt_mu(s, v, theta, c1, c2, c3, c4=0.02):
    """The formula, with ``1 - exp(-c2*s)`` taken as ``-expm1(-c2*s)`` (numpy's)."""
    return (c1 * -np.expm1(-c2 * s) - c3 * s) * np.exp(-c4 * v) / theta


def magic_formula_mu(s, theta, b, c, d, e):
    return d * np.sin(c * np.arctan(b * s - e * (b * s - np.arctan(b * s)))) / theta


# -- the curves -----------------------------------------------------------------------


@pytest.mark.parametrize("name", list(BURCKHARDT))
def test_burckhardt_presets_follow_the_formula(name):
    c1, c2, c3, _ = BURCKHARDT[name]
    model = make_friction_model("burckhardt", surface=name)
    assert (model.params.c1, model.params.c2, model.params.c3, model.params.c4) == (
        c1, c2, c3, 0.02,
    )
    for v in (0.0, 20.0, 40.0):
        for theta in (1.0, 2.5):
            want = burckhardt_mu(SLIPS, v, theta, c1, c2, c3)
            got = model.mu_steady(SLIPS, v, theta)
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-17)
            np.testing.assert_array_equal(model.mu_steady(-SLIPS, v, theta), -got)


@pytest.mark.parametrize("name", list(MAGIC_FORMULA))
def test_magic_formula_presets_follow_the_formula(name):
    b, c, d, e, _ = MAGIC_FORMULA[name]
    model = make_friction_model("magic_formula", surface=name)
    assert tuple(model.param_vector()) == (b, c, d, e)
    for theta in (1.0, 2.5):
        want = magic_formula_mu(SLIPS, theta, b, c, d, e)
        for v in (0.0, 30.0):  # independent of speed
            np.testing.assert_allclose(model.mu_steady(SLIPS, v, theta), want, rtol=1e-13)
        assert model.mu_steady(1.5, 30.0, theta) == model.mu_steady(1.0, 30.0, theta)


@pytest.mark.parametrize("name", [n for n, row in BURCKHARDT.items() if row[3] is not None])
def test_burckhardt_peak_slips(name):
    c1, c2, c3, slip = BURCKHARDT[name]
    model = make_friction_model("burckhardt", surface=name)
    for v, theta in ((0.0, 1.0), (30.0, 2.5)):
        s, mu = model.peak(v, theta)
        assert round(s, 3) == slip
        assert s == pytest.approx(math.log(c1 * c2 / c3) / c2, rel=1e-15)  # closed form
        assert mu == pytest.approx(burckhardt_mu(s, v, theta, c1, c2, c3), rel=1e-13)
        s_num, mu_num = super(Burckhardt, model).peak(v, theta)  # the numerical search
        assert s_num == pytest.approx(s, abs=1e-6) and mu_num == pytest.approx(mu, rel=1e-12)
    assert model.peak(20.0, 1.0, max_slip=0.05)[0] == 0.05


def test_burckhardt_ice_has_no_interior_peak():
    """c3 = 0: the curve rises monotonically (strictly while exp(-c2*s) is resolved), so
    peak() returns the locked wheel, or max_slip."""
    model = make_friction_model("burckhardt", surface="ice")
    grid = np.linspace(0.0, 1.0, 100_001)
    mu = model.mu_steady(grid, 20.0, 1.0)
    assert np.all(np.diff(mu) >= 0.0) and np.all(np.diff(mu[grid < 0.05]) > 0.0)
    assert model.peak(20.0, 1.0) == (1.0, mu[-1])
    assert mu[-1] == pytest.approx(0.05 * math.exp(-0.4), rel=1e-15)
    assert model.peak(20.0, 2.0, max_slip=0.5)[0] == 0.5


@pytest.mark.parametrize("name", list(MAGIC_FORMULA))
def test_magic_formula_peak_slips(name):
    b, c, d, e, slip = MAGIC_FORMULA[name]
    model = make_friction_model("magic_formula", surface=name)
    s, mu = model.peak(20.0, 2.0)
    assert round(s, 3) == slip
    assert mu == pytest.approx(d / 2.0, rel=1e-12)  # sin reaches 1 on every preset


def test_presets_are_discoverable():
    assert SURFACE_MODELS == ("burckhardt", "magic_formula")
    assert surfaces("burckhardt") == tuple(BURCKHARDT)
    assert surfaces("magic_formula") == tuple(MAGIC_FORMULA) == ("dry", "wet", "snow", "ice")
    assert surfaces(Burckhardt) == surfaces(Burckhardt()) == Burckhardt.surfaces()
    assert surfaces("lugre_pseudo_static") == surfaces(BurckhardtExample()) == ()
    assert dict(BURCKHARDT_PRESETS["snow"]) == {"c1": 0.1946, "c2": 94.129, "c3": 0.0646}
    assert dict(MAGIC_FORMULA_PRESETS["wet"]) == {"B": 12.0, "C": 2.3, "D": 0.82, "E": 1.0}
    with pytest.raises(TypeError):
        BURCKHARDT_PRESETS["snow"]["c1"] = 1.0  # read-only
    with pytest.raises(ValueError, match="unknown friction model"):
        surfaces("slush")


def test_defaults_overrides_and_errors():
    assert make_friction_model("burckhardt") == make_friction_model(
        "burckhardt", surface="dry_asphalt"
    )
    assert make_friction_model("magic_formula").surface == "dry"
    snow = make_friction_model("burckhardt", surface="snow", c4=0.0)
    assert (snow.params.c1, snow.params.c4, snow.surface) == (0.1946, 0.0, "snow")
    tuned = make_friction_model("magic_formula", surface="wet", D=0.9)
    assert (tuned.params.B, tuned.params.D, tuned.surface) == (12.0, 0.9, None)
    assert tuned.with_surface("ice").params == MagicFormula(surface="ice").params
    assert snow.with_surface("ice").params.c4 == 0.0  # coefficients outside the preset kept
    assert pickle.loads(pickle.dumps(snow)) == snow
    with pytest.raises(ValueError, match=r"unknown surface 'slush'.*\['dry_asphalt', 'wet_asph"):
        make_friction_model("burckhardt", surface="slush")
    with pytest.raises(ValueError, match=r"unknown surface 'dry_asphalt'.*\['dry', 'wet'"):
        make_friction_model("magic_formula", surface="dry_asphalt")
    with pytest.raises(TypeError, match="unknown parameter"):
        make_friction_model("lugre_dynamic", surface="snow")
    with pytest.raises(ValueError, match=r"BurckhardtParams.c3 must be < c1\*c2"):
        make_friction_model("burckhardt", c1=0.01, c2=1.0, c3=0.5)
    with pytest.raises(ValueError, match="MagicFormulaParams.E must be <= 1"):
        make_friction_model("magic_formula", E=1.5)
    with pytest.raises(ValueError, match="MagicFormulaParams.C must be > 0"):
        make_friction_model("magic_formula", C=0.0)


def test_builtin_burckhardt_equals_the_user_model_example():
    """The same curve inlined (analytic Jacobian, vectorised pass) and as a user model
    (function pointer, finite differences, the per-car path): the same trajectory,
    pumping between 0 and lock every 30 ms to the stop."""
    grid = np.linspace(-1.2, 1.2, 241)
    example, builtin = BurckhardtExample(), make_friction_model("burckhardt")
    np.testing.assert_allclose(
        builtin.mu_steady(grid, 25.0, 1.7), example.mu_steady(grid, 25.0, 1.7), rtol=1e-13
    )
    sims = [Simulator(m) for m in (example, builtin)]
    for sim in sims:
        sim.reset(v0=35.0, theta=1.3)
    for k in range(3000):
        for sim in sims:
            sim.step(lock_pressure(1.0) if (k // 6) % 2 == 0 else 0.0)
        if sims[0].stopped[0] and sims[1].stopped[0]:
            break
        # ROS2 (a W-method) with the user path's finite-difference Jacobian differs by a
        # hair; most in omega next to a lock-up
        user, inlined = sims[0].plant[0], sims[1].plant[0]
        np.testing.assert_allclose(user[[0, 3, 4]], inlined[[0, 3, 4]], rtol=1e-5)  # v, x, t
        assert abs(user[1] - inlined[1]) < 1e-4  # omega [rad/s]
    assert sims[0].stopped[0] and sims[1].stopped[0]
    np.testing.assert_allclose(sims[0].distance, sims[1].distance, rtol=1e-6)
    np.testing.assert_allclose(sims[0].time, sims[1].time, rtol=1e-6)


# -- the core's terms ----------------------------------------------------------------------


@nb.njit(cache=True)
def _vr_terms(which, vr, v, theta, q, want):
    out = np.empty((2, vr.size))
    for i in range(vr.size):
        if which == 0:
            out[0, i], out[1, i] = burckhardt_vr_terms(vr[i], v[i], theta, q, want)
        else:
            out[0, i], out[1, i] = magic_formula_vr_terms(vr[i], v[i], theta, q, want)
    return out


@pytest.mark.parametrize(
    "which, model, name",
    [(0, "burckhardt", n) for n in BURCKHARDT] + [(1, "magic_formula", n) for n in MAGIC_FORMULA],
)
def test_core_slope_matches_finite_differences(which, model, name):
    """``dmu/d|vr|`` of the core's terms against central differences of their ``mu``, and
    their ``mu`` against ``mu_steady``; 0 beyond the locked wheel."""
    q = tuple(make_friction_model(model, surface=name).param_vector())
    rng = np.random.default_rng(which)
    v = rng.uniform(0.6, 60.0, 400)
    slip = np.concatenate([rng.uniform(1e-4, 0.999, 390), [1e-4, 0.003, 0.01, 0.05, 0.2] * 2])
    vr = slip * v
    theta = 1.7
    mu, slope = _vr_terms(which, vr, v, theta, q, True)
    np.testing.assert_allclose(
        mu, make_friction_model(model, surface=name).mu_steady(slip, v, theta), rtol=1e-13
    )
    d = 1e-6 * v
    up = _vr_terms(which, vr + d, v, theta, q, False)
    down = _vr_terms(which, vr - d, v, theta, q, False)
    fd = (up[0] - down[0]) / (2 * d)
    scale = np.max(np.abs(fd)) + 1e-3
    np.testing.assert_allclose(slope, fd, rtol=1e-5, atol=1e-7 * scale)
    assert np.all(_vr_terms(which, 1.01 * v, v, theta, q, True)[1] == 0.0)  # beyond lock
    at_lock = _vr_terms(which, v, v, theta, q, True)  # held wheel: the slope at s -> 1
    left = _vr_terms(which, v * (1 - 1e-6), v, theta, q, True)
    np.testing.assert_allclose(at_lock, left, rtol=1e-4, atol=1e-9)


# -- per-car presets in the core -------------------------------------------------------


@pytest.mark.parametrize("model", SURFACE_MODELS)
def test_per_car_presets_equal_single_cars_to_the_bit(model):
    """A batch with a preset per car (some cars switching preset mid-stop) against each
    car alone given the same presets: the same bits (13 cars: the vectorised loop's
    remainder runs too)."""
    names = surfaces(model)
    n = 13
    v0 = np.linspace(3.0, 45.0, n)
    first = [names[i % len(names)] for i in range(n)]
    later = [names[(i + 2) % len(names)] for i in range(n)]

    def run(index):
        sim = Simulator(model, n=len(index))
        sim.reset(v0=v0[index], theta=1.2, surface=[first[i] for i in index])
        for k in range(500):
            press = np.where(index % 3 == 0, 900.0, 8000.0 * ((k + index) % 2))
            surface = [(later if k >= 100 else first)[i] for i in index]
            sim.step(press, surface=surface)
        return sim.plant.copy(), sim.obs.copy()

    plant, obs = run(np.arange(n))
    assert np.sum(plant[:, 0] == 0.5) >= 2  # stops met
    for i in (0, 4, 7, 12):
        plant_i, obs_i = run(np.array([i]))
        np.testing.assert_array_equal(plant_i[0], plant[i])
        np.testing.assert_array_equal(obs_i[0], obs[i])


def test_simulator_surface_errors():
    with pytest.raises(ValueError, match="surface needs a surface model"):
        Simulator("lugre_pseudo_static").step(900.0, surface="snow")
    sim = Simulator("burckhardt", n=2)
    with pytest.raises(ValueError, match="unknown surface 'dry'"):
        sim.step(900.0, surface="dry")
    with pytest.raises(ValueError, match="a preset name or 2 of them"):
        sim.step(900.0, surface=["snow"])
    np.testing.assert_array_equal(sim.surface_params[0], [1.2801, 23.99, 0.52, 0.02])


# -- the env config ------------------------------------------------------------------------


def test_config_surface_validation():
    assert default_config()["surface"] is None
    cfg = resolve_config({"friction_model": "burckhardt", "surface": "snow"})
    assert cfg["surface"] == "snow"
    cfg = resolve_config({"friction_model": "burckhardt", "surface": [(0, "snow"), (25, "ice")]})
    assert cfg["surface"] == SurfaceProfile(((0.0, "snow"), (25.0, "ice")))
    bad = [
        ({"surface": "snow"}, r"'surface' needs a friction model with surface presets.*"
                              r"'lugre_pseudo_static' has none"),
        ({"friction_model": "burckhardt", "surface": "dry"},
         r"'surface' must be None, a surface preset of 'burckhardt' \(\['dry_asphalt'.*got 'dry'"),
        ({"friction_model": "magic_formula", "surface": [(0.0, "dry"), (10.0, "slush")]},
         r"unknown preset\(s\) \['slush'\].*valid surfaces of 'magic_formula': \['dry'"),
        ({"friction_model": "magic_formula", "surface": [(5.0, "dry")]},
         "'surface': surface profile must start at distance 0 m"),
        ({"friction_model": "magic_formula", "surface": [(0.0, "dry"), (0.0, "wet")]},
         "distances must increase strictly"),
        ({"friction_model": "magic_formula", "surface": 3.0}, r"must be None, a surface preset"),
    ]
    for overrides, match in bad:
        with pytest.raises(ValueError, match=match):
            resolve_config(overrides)


def _episode(env, action, seed=0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    rows = [info]
    while True:
        obs, _, te, tr, info = env.step(np.array([action], np.float32))
        rows.append(info)
        if te or tr:
            return rows


def test_env_surface_preset_and_profile():
    """The friction the env reports is the preset's curve; on a profile the preset of a
    step is taken from the distance at its start, as theta's; reset options override
    the surface for one episode."""
    model = make_friction_model("burckhardt")
    curves = {name: model.with_surface(name) for name in surfaces(model)}
    env = gym.make(ENV_ID, friction_model="burckhardt", surface="snow", theta=1.0, v0=15.0)
    for info in _episode(env, -0.6)[1:]:
        mu = curves["snow"].mu_steady(info["slip"], info["v"], 1.0)
        assert info["mu"] == pytest.approx(mu, rel=1e-9, abs=1e-12)
    profile = [(0.0, "dry_asphalt"), (5.0, "wet_cobblestone"), (12.0, "snow")]
    rows = _episode(env, -0.6, options={"surface": profile})
    seen = set()
    for before, after in zip(rows, rows[1:], strict=False):
        x = before["distance"]
        name = "dry_asphalt" if x < 5.0 else ("wet_cobblestone" if x < 12.0 else "snow")
        mu = curves[name].mu_steady(after["slip"], after["v"], 1.0)
        assert after["mu"] == pytest.approx(mu, rel=1e-9, abs=1e-12)
        seen.add(name)
    assert seen == {"dry_asphalt", "wet_cobblestone", "snow"}
    assert env.unwrapped.config["surface"] == SurfaceProfile(tuple(profile))
    env.reset(seed=1)
    assert env.unwrapped.config["surface"] == "snow"


def test_vector_env_with_a_surface_profile_equals_single_envs():
    n, seed, steps = 4, 5, 600
    config = dict(friction_model="magic_formula", v0=(5.0, 12.0), theta=(1.0, 2.0),
                  surface=[(0.0, "dry"), (5.0, "wet"), (12.0, "snow")], omega_noise=0.02)
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    venv = gym.make_vec(ENV_ID, num_envs=n, **config)
    obs, _ = venv.reset(seed=seed)
    singles = []
    for i in range(n):
        env = gym.make(ENV_ID, **config)
        o, _ = env.reset(seed=seed + i)
        rows, done = [], False
        for a in actions[:, i]:
            if done:
                o, info = env.reset()
                rows.append((o, 0.0, info["mu"]))
                done = False
                continue
            o, r, te, tr, info = env.step(a)
            rows.append((o, r, info["mu"]))
            done = te or tr
        singles.append(rows)
    resets = 0
    for k in range(steps):
        obs, rew, te, _, info = venv.step(actions[k])
        resets += int(te.sum())
        for i in range(n):
            np.testing.assert_array_equal(obs[i], singles[i][k][0])
            assert (rew[i], info["mu"][i]) == singles[i][k][1:]
    assert resets >= 2  # autoresets exercised


def test_a_sequence_of_presets_is_sampled_per_episode_from_the_cars_generator():
    """``surface=("dry_asphalt", "snow", "ice")``: each episode runs on one preset, drawn
    uniformly from the episode's generator after theta and v0 (so those draws are the
    same as without it); the friction reported is that preset's curve."""
    model = make_friction_model("burckhardt")
    names = ("dry_asphalt", "snow", "ice")
    curves = {name: model.with_surface(name) for name in names}
    env = gym.make(ENV_ID, friction_model="burckhardt", surface=list(names), theta=1.0,
                   v0=(10.0, 15.0))
    assert env.unwrapped.config["surface"] == names
    drawn = []
    for seed in range(12):
        rows = _episode(env, -0.6, seed=seed)
        rng = np.random.default_rng(seed)
        v0 = rng.uniform(10.0, 15.0)
        name = names[rng.integers(len(names))]
        assert rows[0]["v"] == v0
        info = rows[5]
        mu = curves[name].mu_steady(info["slip"], info["v"], 1.0)
        assert info["mu"] == pytest.approx(mu, rel=1e-9, abs=1e-12)
        drawn.append(name)
    assert set(drawn) == set(names)
    with pytest.raises(ValueError, match=r"unknown preset\(s\) \['slush'\]"):
        resolve_config({"friction_model": "burckhardt", "surface": ["snow", "slush"]})


def test_gymnasium_checker_on_a_surface_profile():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, friction_model="burckhardt",
                   surface=[(0.0, "dry_cobblestone"), (20.0, "ice")]).unwrapped
    check_env(env, skip_render_check=True)


def test_default_p_max_locks_every_preset():
    p_max = default_config()["p_max"]
    for model in SURFACE_MODELS:
        for name in surfaces(model):
            _, mu = make_friction_model(model, surface=name).peak(0.0, 0.5)
            assert VEHICLE.kb * p_max > VEHICLE.r * mu * VEHICLE.m * VEHICLE.g / 4, name


def test_peak_tracking_oracle_reads_each_cars_surface():
    from agents import make_controller

    env = gym.make(ENV_ID, friction_model="burckhardt", surface="snow", theta=1.0, v0=20.0)
    oracle = make_controller("peak_tracking_oracle", env)
    model = make_friction_model("burckhardt")
    records = np.array([model.surface_vector(name) for name in ("dry_cobblestone", "snow")])
    best = oracle.best_slip(model, np.array([20.0, 20.0]), np.ones(2), records)
    np.testing.assert_allclose(best, [0.400, 0.060], atol=3e-4)
    obs, _ = env.reset(seed=0)
    oracle.predict(obs)
    assert oracle.target_slip == pytest.approx(0.06, abs=3e-4)  # snow's, not dry asphalt's


# -- training and the paper accept any registered model ---------------------------------


def test_training_and_paper_accept_the_surface_models():
    from train import paper
    from train.roads import training_groups

    for group in training_groups(SURFACE_MODELS, {}):
        assert resolve_config(group)["friction_model"].name in SURFACE_MODELS
    runs = paper.scenarios(models=["magic_formula", "burckhardt"])
    assert [r.model for r in runs[:3]] == ["magic_formula"] * 3 and len(runs) == 7
    assert runs[-1].model == "magic_formula" and runs[-1].noise > 0
    trace = paper.simulate(paper.PaperScenario("burckhardt", 2.0, duration=0.2))
    assert trace["t"][-1] == pytest.approx(0.2) and np.all(np.isfinite(trace["mu_hat"]))
    with pytest.raises(ValueError, match=r"unknown friction model\(s\) \['slush'\]"):
        paper.scenarios(models=["slush"])
