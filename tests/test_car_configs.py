"""Per-car configs in one batch (``cars=`` of the SB3 adapter, lists of configs in
``BrakingBatch``) against one batch per config, and the training env built from them."""

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from agents import make_sb3_vec_env
from agents.mixed_vec_env import MixedBrakingVecEnv
from agents.sb3_vec_env import BrakingVecEnv
from envs import ENV_ID
from envs.batch import BrakingBatch
from envs.config import resolve_config
from envs.road import piece_table, pieces_now
from train.roads import training_groups
from train.train import TRAINING_MODELS, make_env, merge_groups

SHORT = dict(v0=(4.0, 9.0), reward_energy_weight=0.5)  # many episodes in a few periods
LUGRE_CARS = [
    {"theta": (1.0, 4.0)},
    {"theta": [(0.0, 1.0), (2.0, 4.0)]},
    {"theta": (1.0, 4.0), "omega_noise": 0.03, "observer": {"tau_mu": 0.05}},
    {"theta": [(0.0, 4.0), (1.0, 1.0), (3.0, 2.5)], "v0": 7.0},
    {"theta": (1.0, 4.0), "omega_noise": 0.03, "observer": {"tau_mu": 0.05}},
]
SURFACE_CARS = [
    {"theta": 1.0, "surface": ["dry_asphalt", "snow", "wet_asphalt"]},
    {"theta": 1.0, "surface": [(0.0, "dry_asphalt"), (2.0, "snow")]},
    {"theta": 1.0, "surface": ["dry_asphalt", "snow"], "omega_noise": 0.03},
    {"theta": 1.0, "surface": "dry_cobblestone"},
]


def _runs(env, periods: int, seed: int):
    """Observations, rewards and dones of ``periods`` steps of random actions."""
    out = [env.reset()]
    actions = np.random.default_rng(seed).uniform(-1, 1, (periods, env.num_envs, 1))
    for a in actions:
        obs, rewards, dones, _ = env.step(a.astype(np.float32))
        out += [obs, rewards, dones]
    return out


@pytest.mark.parametrize("model, cars", [("lugre_dynamic", LUGRE_CARS),
                                         ("burckhardt", SURFACE_CARS)])
def test_per_car_configs_give_the_bits_of_one_batch_per_config(model, cars):
    """Five cars of four roads (profiles of two and three pieces, 3 % noise with a filtered
    observer, a fixed speed) in one batch, and the surface model's presets drawn, a preset
    change and noise: every observation, reward and done of 1500 periods, autoresets
    included, equals that of each car alone in a batch of its own config."""
    merged = make_sb3_vec_env(len(cars), seed=7, friction_model=model, cars=cars, **SHORT)
    alone = MixedBrakingVecEnv([BrakingVecEnv(1, friction_model=model, **{**SHORT, **car})
                                for car in cars])
    alone.seed(7)
    a, b = _runs(merged, 1500, 0), _runs(alone, 1500, 0)
    assert sum(int(d.sum()) for d in a[3::3]) >= 2 * len(cars)  # autoresets were exercised
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert merged.car_configs[2]["omega_noise"] == 0.03
    assert merged.car_configs[0]["observer"].tau_mu == 0.0
    assert merged._batch._bounds.size - 1 >= 3  # the observer and noise changes split it


def test_native_vector_env_cars_reproduce_single_envs_of_their_configs():
    """``gymnasium.make_vec(..., cars=...)``: car ``i`` against a single env of its own
    config seeded ``S + i``, reset by hand after each episode as the NEXT_STEP autoreset
    does."""
    n, seed, steps = len(LUGRE_CARS), 5, 900
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    venv = gym.make_vec(ENV_ID, num_envs=n, friction_model="lugre_pseudo_static",
                        cars=LUGRE_CARS, **SHORT)
    rows = [venv.reset(seed=seed)[0]]
    rows += [venv.step(a)[:4] for a in actions]
    ends = 0
    for i, car in enumerate(LUGRE_CARS):
        env = gym.make(ENV_ID, friction_model="lugre_pseudo_static", **{**SHORT, **car})
        obs, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(obs, rows[0][i])
        done = False
        for k, a in enumerate(actions):
            v_obs, v_rew, v_te, v_tr = (x[i] for x in rows[k + 1])
            if done:
                obs, _ = env.reset()
                np.testing.assert_array_equal(v_obs, obs)
                assert v_rew == 0.0 and not v_te
                done = False
                continue
            obs, r, te, tr, _ = env.step(a[i])
            np.testing.assert_array_equal(v_obs, obs)
            assert v_rew == r and v_te == te
            done, ends = te or tr, ends + te
    assert ends >= n  # every car ended an episode at least once


def test_reset_options_apply_on_top_of_every_car():
    env = make_sb3_vec_env(3, seed=0, cars=[{"theta": 1.0}, {"theta": 4.0, "v0": 30.0}, {}])
    env.set_options({"theta": 2.5})
    env.reset()
    np.testing.assert_array_equal(env.simulator.theta, [2.5, 2.5, 2.5])
    assert env.car_configs[1]["v0"] == 30.0
    env.reset()  # without options: the construction's again
    np.testing.assert_array_equal(env.simulator.theta[:2], [1.0, 4.0])


@pytest.mark.parametrize("cars, match", [
    ([{"theta": 1.0}], r"cars must be 2 dicts of per-car overrides \(one per car\), got 1"),
    ([{"theta": 1.0}, {"p_max": 9000.0}], r"cars\[1\] has key\(s\) \['p_max'\] that cannot "
                                          r"differ from car to car; allowed: \['theta'"),
    ([{"theta": 1.0}, {"theta": -1.0}], r"theta must be > 0"),
])
def test_bad_cars_name_what_is_wrong(cars, match):
    with pytest.raises(ValueError, match=match):
        make_sb3_vec_env(2, cars=cars)


def test_a_batch_rejects_configs_that_differ_outside_the_car_keys():
    a, b = resolve_config({"p_max": 8000.0}), resolve_config({"p_max": 9000.0})
    with pytest.raises(ValueError, match=r"car 1 differs from car 0 in \['p_max'\]"):
        BrakingBatch([a, b], 2)
    with pytest.raises(ValueError, match="a batch of 3 cars needs 3 configs, got 2"):
        BrakingBatch([a, a], 3)


def test_pieces_now_is_searchsorted_car_by_car():
    """The compiled lookup of the piece in force against numpy's searchsorted, at and
    around every start, for profiles of one to four pieces."""
    starts = [np.array([0.0]), np.array([0.0, 5.0]), np.array([0.0, 2.0, 7.5, 30.0])]
    values = np.zeros((3, 4, 1))
    for j, s in enumerate(starts):
        values[j, : s.size, 0] = 10 * j + np.arange(s.size)
    table = piece_table(starts)
    assert table[0, 1] == np.inf
    for d in (0.0, 1.9, 2.0, 4.99, 5.0, 7.5, 29.0, 30.0, 1e3):
        out = np.full((5, 1), -1.0)
        pieces_now(np.full(5, d), np.array([4, 0, 2]), table, values, out)
        expect = [10 * j + np.searchsorted(s, d, side="right") - 1 for j, s in enumerate(starts)]
        np.testing.assert_array_equal(out[[4, 0, 2], 0], expect)
        assert out[1, 0] == out[3, 0] == -1.0  # the other cars are left alone


def test_training_env_is_one_batch_per_friction_model():
    """The 20 training groups (five models x four roads) in five batches of their cars,
    each group's cars together, in group order."""
    groups = training_groups(TRAINING_MODELS, {"reward_energy_weight": 1.0})
    assert len(groups) == 20
    batches = merge_groups(groups, 2)
    assert [len(cars) for _, cars in batches] == [8] * 5
    assert [shared["friction_model"] for shared, _ in batches] == list(TRAINING_MODELS)
    env = make_env(groups, 48, seed=3)
    assert env.num_envs == 40 and len(env.groups) == 5
    noisy = [c["omega_noise"] for c in env.groups[0].car_configs]
    assert noisy == [0.0] * 6 + [0.03] * 2


def test_mixed_env_of_several_models_equals_dummy_vec_env_step_for_step():
    """Batches of three friction models behind one ``MixedBrakingVecEnv`` (its actions
    checked once, the SAME_STEP bookkeeping done once for every car) against SB3's
    ``DummyVecEnv`` of single envs: observations, rewards, dones and every info entry,
    ``terminal_observation`` and ``TimeLimit.truncated`` included, over 1500 periods of
    stops and time limits."""
    groups = [("lugre_dynamic", 2, {"theta": (1.0, 4.0)}),
              ("burckhardt", 3, {"theta": 1.0, "surface": ["dry_asphalt", "snow"],
                                 "omega_noise": 0.03}),
              ("parameter_based", 1, {"theta": 2.0})]
    limit = 250  # periods: some stops end at the time limit, some on their own
    mixed = MixedBrakingVecEnv([BrakingVecEnv(n, max_episode_steps=limit, friction_model=m,
                                              **{**SHORT, **c}) for m, n, c in groups])
    dummy = DummyVecEnv([lambda m=m, c=c: gym.make(ENV_ID, max_episode_steps=limit,
                                                   friction_model=m, **{**SHORT, **c})
                         for m, n, c in groups for _ in range(n)])
    mixed.seed(3)
    dummy.seed(3)
    np.testing.assert_array_equal(mixed.reset(), dummy.reset())
    actions = np.random.default_rng(2).uniform(0, 1, (1500, 6, 1)).astype(np.float32)
    ends = {True: 0, False: 0}  # truncated, terminated
    for a in actions:
        o1, r1, d1, i1 = mixed.step(a)
        o2, r2, d2, i2 = dummy.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for ours, theirs in zip(i1, i2, strict=True):
            assert ours.keys() == theirs.keys()
            for key, value in theirs.items():
                np.testing.assert_array_equal(ours[key], value, err_msg=key)
        for i in np.flatnonzero(d1):
            ends[i1[i]["TimeLimit.truncated"]] += 1
    assert ends[True] >= 10 and ends[False] >= 10


def test_mixed_env_refuses_groups_that_differ_in_what_it_shares():
    match = r"group 1 differs from group 0 in \['max_episode_steps'\]"
    with pytest.raises(ValueError, match=match):
        MixedBrakingVecEnv([BrakingVecEnv(1, **SHORT),
                            BrakingVecEnv(1, max_episode_steps=50, **SHORT)])
