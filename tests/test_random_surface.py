"""Randomised road surfaces (``surface="random"``, ``envs.road.RandomSurface``): the draw
against an independent implementation of its documented distribution, its hull, its
errors, and the same bits for a car in a single env and in a vector env."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env)
from envs.config import resolve_config
from envs.friction import make_friction_model
from envs.friction.burckhardt import BURCKHARDT_PRESETS
from envs.friction.magic_formula import MAGIC_FORMULA_PRESETS
from envs.road import RandomSurface

TABLES = {"burckhardt": BURCKHARDT_PRESETS, "magic_formula": MAGIC_FORMULA_PRESETS}
# the parameter order and the fixed values besides the presets' (docs/model.md section 9)
ORDER = {"burckhardt": ("c1", "c2", "c3", "c4"), "magic_formula": ("B", "C", "D", "E")}
FIXED = {"burckhardt": {"c4": 0.02}, "magic_formula": {}}


def reference_draw(name, presets, spread, rng):
    """The distribution of docs/model.md's paragraph, written out again from the preset
    tables: presets a, b uniform, w ~ U(0, 1), geometric (or arithmetic) interpolation,
    times exp(N(0, spread)); redrawn while E > 1 (the Magic Formula's check)."""
    table = TABLES[name]
    names = presets or tuple(table)
    while True:
        a = table[names[int(rng.integers(len(names)))]]
        b = table[names[int(rng.integers(len(names)))]]
        w = float(rng.uniform())
        keys = [k for k in ORDER[name] if k in a]
        jitter = np.exp(rng.normal(0.0, spread, size=len(keys)))
        values = dict(FIXED[name])
        for key, scale in zip(keys, jitter, strict=True):
            xa, xb = a[key], b[key]
            x = xa ** (1 - w) * xb**w if xa > 0 and xb > 0 else (1 - w) * xa + w * xb
            values[key] = x * scale
        if name == "magic_formula" and values["E"] > 1:
            continue
        if name == "burckhardt" and not values["c3"] < values["c1"] * values["c2"]:
            continue
        return np.array([values[k] for k in ORDER[name]])


@pytest.mark.parametrize("name", ["burckhardt", "magic_formula"])
def test_draw_is_the_documented_distribution(name):
    model = make_friction_model(name)
    surface = RandomSurface()
    for seed in range(50):
        got = surface.draw(model, np.random.default_rng(seed))
        want = reference_draw(name, None, 0.1, np.random.default_rng(seed))
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
        model.with_record(got)  # the model accepts it


def test_draws_reproduce_per_seed_and_differ_between_seeds():
    model = make_friction_model("burckhardt")
    surface = RandomSurface()
    first = [surface.draw(model, np.random.default_rng(s)) for s in range(20)]
    again = [surface.draw(model, np.random.default_rng(s)) for s in range(20)]
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert len({tuple(r) for r in first}) == 20


@pytest.mark.parametrize("name", ["burckhardt", "magic_formula"])
def test_draws_lie_in_the_interpolation_hull_times_the_jitter(name):
    model = make_friction_model(name)
    table = TABLES[name]
    keys = list(next(iter(table.values())))
    low = {k: min(p[k] for p in table.values()) for k in keys}
    high = {k: max(p[k] for p in table.values()) for k in keys}
    rng = np.random.default_rng(7)
    hull = RandomSurface(spread=0.0)
    jittered = RandomSurface(spread=0.05)
    bound = math.exp(5 * 0.05)  # 5 standard deviations of the jitter
    for _ in range(300):
        exact = dict(zip(ORDER[name], hull.draw(model, rng), strict=True))
        loose = dict(zip(ORDER[name], jittered.draw(model, rng), strict=True))
        for k in keys:
            assert low[k] * (1 - 1e-14) <= exact[k] <= high[k] * (1 + 1e-14)
            assert low[k] / bound <= loose[k] <= high[k] * bound
        for k, value in FIXED[name].items():
            assert exact[k] == value == loose[k]


def test_one_preset_without_jitter_is_that_preset():
    model = make_friction_model("burckhardt")
    record = RandomSurface(presets=("snow",), spread=0.0).draw(model, np.random.default_rng(0))
    np.testing.assert_array_equal(record, model.surface_vector("snow"))


def test_two_presets_without_jitter_lie_on_the_geometric_path():
    model = make_friction_model("burckhardt")
    a, b = BURCKHARDT_PRESETS["dry_asphalt"], BURCKHARDT_PRESETS["snow"]
    surface = RandomSurface(presets=("dry_asphalt", "snow"), spread=0.0)
    for seed in range(30):
        c1, c2, c3, _ = surface.draw(model, np.random.default_rng(seed))
        # one w for every coefficient: ln(x/a)/ln(b/a) is the same for c1, c2 and c3
        ws = [math.log(x / a[k]) / math.log(b[k] / a[k]) for x, k in
              ((c1, "c1"), (c2, "c2"), (c3, "c3"))]
        assert -1e-12 <= ws[0] <= 1 + 1e-12
        assert ws[1] == pytest.approx(ws[0], abs=1e-12)
        assert ws[2] == pytest.approx(ws[0], abs=1e-12)


@pytest.mark.parametrize("kwargs, word", [
    ({"presets": "snow"}, "presets"), ({"presets": ()}, "presets"),
    ({"presets": ("snow", 3)}, "presets"), ({"spread": -0.1}, "spread"),
    ({"spread": math.nan}, "spread"), ({"spread": "wide"}, "spread"),
    ({"spread": True}, "spread"),
])
def test_bad_arguments_are_one_line_errors(kwargs, word):
    with pytest.raises(ValueError, match=word) as err:
        RandomSurface(**kwargs)
    assert "\n" not in str(err.value)


def test_config_checks_the_presets_and_the_model():
    config = resolve_config({"friction_model": "burckhardt", "surface": "random"})
    assert config["surface"] == RandomSurface()
    with pytest.raises(ValueError, match="'surface'.*tarmac") as err:
        resolve_config({"friction_model": "burckhardt",
                        "surface": RandomSurface(presets=("snow", "tarmac"))})
    assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="'surface'"):
        resolve_config({"friction_model": "parameter_based", "surface": "random"})


@pytest.mark.parametrize("name", ["burckhardt", "magic_formula"])
def test_a_car_gives_the_same_bits_in_a_single_and_a_vector_env(name):
    kwargs = {"friction_model": name, "surface": "random", "theta": 1.0, "v0": (20.0, 30.0),
              "omega_noise": 0.02, "peak_estimator": "rls"}
    n, seed, steps = 3, 11, 60
    vec = gym.make_vec("QuarterCarBraking-v0", num_envs=n,
                       vectorization_mode="vector_entry_point", **kwargs)
    vec.reset(seed=seed)
    actions = np.full((n, 1), -0.85)
    vec_obs = []
    for _ in range(steps):
        obs, *_ = vec.step(actions)
        vec_obs.append(obs.copy())
    records = vec.unwrapped._batch.sim.surface_params.copy()
    assert len({tuple(r) for r in records}) == n  # each car its own surface
    for i in range(n):
        env = gym.make("QuarterCarBraking-v0", **kwargs)
        env.reset(seed=seed + i)
        assert np.array_equal(env.unwrapped._batch.sim.surface_params[0], records[i])
        for t in range(steps):
            obs, *_ = env.step(actions[i])
            assert np.array_equal(obs, vec_obs[t][i]), (i, t)
        env.close()
    vec.close()


def test_the_truth_follows_the_drawn_record():
    env = gym.make("QuarterCarBraking-v0", friction_model="burckhardt", surface="random",
                   theta=1.0, v0=30.0, peak_estimator="rls")
    env.reset(seed=4)
    _, _, _, _, info = env.step(np.array([-0.5]))
    record = env.unwrapped._batch.sim.surface_params[0]
    c1, c2, c3, c4 = record
    # Burckhardt's closed form (docs/model.md section 9): the peak slip does not depend
    # on the speed, the peak mu scales with exp(-c4*v)
    lam = math.log(c1 * c2 / c3) / c2
    assert info["lambda_star"] == pytest.approx(lam, abs=2e-4)
    v = info["v"]
    mu = (c1 * (1 - math.exp(-c2 * lam)) - c3 * lam) * math.exp(-c4 * v)
    assert info["mu_max"] == pytest.approx(mu, rel=1e-3)
