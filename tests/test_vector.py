"""The native vector env and the SB3 adapter against single envs."""

import pickle

import gymnasium as gym
import numba
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from agents import make_sb3_vec_env
from envs import ENV_ID, MAX_EPISODE_STEPS, control_period
from envs.batch import BrakingBatch
from envs.config import resolve_config
from envs.friction.example_user_model import BurckhardtExample
from envs.vector_env import QuarterCarBrakingVectorEnv

SHORT = dict(v0=(4.0, 9.0), theta=(1.0, 4.0), omega_noise=0.03,  # many episodes, noisy
             reward_energy_weight=0.5)


def _single_env_runs(n, seed, actions, options=None, **config):
    """Each single env i seeded seed + i, reset by hand after its episode ends, as the
    NEXT_STEP autoreset does, with ``options`` at every reset: returns per-step obs,
    rewards, terminated, truncated and the car's speed."""
    out = []
    for i in range(n):
        env = gym.make(ENV_ID, **config)
        obs, _ = env.reset(seed=seed + i, options=options)
        rows, done = [], False
        for a in actions[:, i]:
            if done:
                obs, info = env.reset(options=options)
                rows.append((obs, 0.0, False, False, info["v"]))
                done = False
                continue
            obs, r, te, tr, info = env.step(a)
            rows.append((obs, r, te, tr, info["v"]))
            done = te or tr
        out.append(rows)
    return out


def _staggered_actions(steps, n):
    """Actions (steps, n, 1) under which the cars stop at different times: car i brakes
    at a pressure of its own (from gentle to locking), with a little jitter."""
    levels = np.linspace(-0.8, 1.0, n)[None, :, None]
    jitter = np.random.default_rng(2).uniform(-0.05, 0.05, (steps, n, 1))
    return np.clip(levels + jitter, -1.0, 1.0).astype(np.float32)


# Reset options that change the physics (a rebuilt simulator), the road and the reward.
OPTIONS = {"friction_model": "parameter_based", "theta": [(0.0, 1.0), (8.0, 3.0)],
           "v0": (6.0, 12.0), "reward_energy_weight": 1.0, "omega_noise": 0.02}


def test_make_vec_uses_the_native_vector_env():
    venv = gym.make_vec(ENV_ID, num_envs=4)
    assert isinstance(venv, QuarterCarBrakingVectorEnv)
    assert venv.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    assert venv.max_episode_steps == MAX_EPISODE_STEPS
    obs, info = venv.reset(seed=0)
    assert obs.shape == (4, 5) and venv.observation_space.contains(obs)
    assert info["v"].shape == (4,) and info["_v"].all()


def test_sub_env_i_reproduces_single_env_seeded_s_plus_i():
    n, seed, steps = 3, 11, 1500
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    venv = gym.make_vec(ENV_ID, num_envs=n, **SHORT)
    obs, _ = venv.reset(seed=seed)
    singles = _single_env_runs(n, seed, actions, **SHORT)
    n_done = 0
    for k in range(steps):
        obs, rew, te, tr, _ = venv.step(actions[k])
        n_done += int(te.sum())
        for i in range(n):
            s_obs, s_r, s_te, s_tr, _ = singles[i][k]
            np.testing.assert_array_equal(obs[i], s_obs)
            assert rew[i] == s_r and te[i] == s_te and tr[i] == s_tr
    assert n_done >= 4  # several autoresets were exercised


def test_reset_options_hold_for_autoresets_and_never_move_a_car_mid_stop():
    """Reset options (physics included) apply to every car at that reset and to its
    autoresets; staggered autoresets leave the other cars' trajectories untouched, bit
    for bit against single envs given the same options at every reset."""
    n, seed, steps = 4, 3, 1200
    actions = _staggered_actions(steps, n)
    venv = gym.make_vec(ENV_ID, num_envs=n, theta=1.0, v0=20.0)
    venv.reset(seed=seed, options=OPTIONS)
    singles = _single_env_runs(n, seed, actions, options=OPTIONS, theta=1.0, v0=20.0)
    restarts = np.zeros(n, dtype=int)
    for k in range(steps):
        obs, rew, te, tr, info = venv.step(actions[k])
        restarts += te
        for i in range(n):
            s_obs, s_r, s_te, s_tr, s_v = singles[i][k]
            np.testing.assert_array_equal(obs[i], s_obs)
            assert (rew[i], te[i], tr[i], info["v"][i]) == (s_r, s_te, s_tr, s_v)
    assert restarts.min() >= 1 and len(set(restarts.tolist())) > 1  # staggered
    assert venv.unwrapped.simulator.model.name == "parameter_based"
    obs, info = venv.reset(seed=seed)  # no options: back to the construction config
    assert venv.unwrapped.simulator.model.name == "lugre_pseudo_static"
    assert np.all(info["v"] == 20.0) and np.all(info["theta"] == 1.0)


def test_sb3_adapter_reset_options_hold_for_autoresets():
    """The SB3 adapter (SAME_STEP autoreset) under reset options and staggered stops
    equals single envs given the same options at every reset, bit for bit."""
    n, seed, steps = 4, 3, 1200
    actions = _staggered_actions(steps, n)
    ours = make_sb3_vec_env(n, seed=seed, theta=1.0, v0=20.0)
    ours.set_options(OPTIONS)
    first = ours.reset()
    singles = [gym.make(ENV_ID, theta=1.0, v0=20.0) for _ in range(n)]
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(first[i], env.reset(seed=seed + i, options=OPTIONS)[0])
    n_done = np.zeros(n, dtype=int)
    for k in range(steps):
        obs, rew, dones, infos = ours.step(actions[k])
        for i, env in enumerate(singles):
            s_obs, s_r, s_te, s_tr, s_info = env.step(actions[k, i])
            assert rew[i] == np.float32(s_r) and dones[i] == (s_te or s_tr)
            assert infos[i]["v"] == s_info["v"]
            if dones[i]:
                n_done[i] += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], s_obs)
                s_obs, _ = env.reset(options=OPTIONS)
            np.testing.assert_array_equal(obs[i], s_obs)
    assert n_done.min() >= 1 and len(set(n_done.tolist())) > 1
    assert ours.simulator.model.name == "parameter_based"
    ours.reset()  # no options: back to the construction config
    assert ours.simulator.model.name == "lugre_pseudo_static"


def test_sb3_adapter_reset_arguments_are_seed_and_set_options_car_by_car():
    """``set_reset_arguments`` (what ``MixedBrakingVecEnv`` gives each of its groups) resets
    like SB3's ``seed`` and ``set_options``; ``is_valve`` is the batch's action check."""
    n, actions = 3, _staggered_actions(40, 3)
    ours = make_sb3_vec_env(n, **SHORT)
    ours.seed(7)
    ours.set_options({"theta": 2.0})
    by_car = make_sb3_vec_env(n, **SHORT)
    by_car.set_reset_arguments([7, 8, 9], [{"theta": 2.0}] * n)
    np.testing.assert_array_equal(ours.reset(), by_car.reset())
    for a in actions:
        np.testing.assert_array_equal(ours.step(a)[0], by_car.step(a)[0])
    assert by_car.car_configs[2]["theta"] == 2.0
    with pytest.raises(ValueError, match="set_reset_arguments needs 3 seeds and options, got 2 "
                       "and 3"):
        by_car.set_reset_arguments([1, 2], [{}] * n)
    assert not ours.is_valve
    assert make_sb3_vec_env(1, action_mode="valve", actuator="hydraulic").is_valve


def test_vector_truncation_and_action_errors():
    venv = QuarterCarBrakingVectorEnv(num_envs=2, max_episode_steps=5, v0=30.0)
    venv.reset(seed=0)
    for _ in range(4):
        _, _, te, tr, _ = venv.step(np.full((2, 1), -1.0))
        assert not tr.any()
    _, _, te, tr, _ = venv.step(np.full((2, 1), -1.0))
    assert tr.all() and not te.any()
    obs, rew, te, tr, info = venv.step(np.full((2, 1), -1.0))  # NEXT_STEP reset
    assert not (te.any() or tr.any()) and np.all(rew == 0.0) and np.all(info["time"] == 0.0)
    with pytest.raises(ValueError, match="actions must be finite"):
        venv.step(np.full((2, 1), np.nan))
    with pytest.raises(ValueError, match=r"actions must be 2 finite numbers .* dtype <U3"):
        venv.step(np.array([["0.5"], ["abc"]]))
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        QuarterCarBrakingVectorEnv(num_envs=0)


def test_sb3_adapter_equals_dummy_vec_env_step_for_step():
    n, seed = 3, 5
    ours = make_sb3_vec_env(n, seed=seed, **SHORT)
    dummy = DummyVecEnv([lambda: gym.make(ENV_ID, **SHORT) for _ in range(n)])
    dummy.seed(seed)
    np.testing.assert_array_equal(ours.reset(), dummy.reset())
    for a, b in zip(ours.reset_infos, dummy.reset_infos, strict=True):
        assert a == b
    rng = np.random.default_rng(1)
    n_done = 0
    for _ in range(1500):
        act = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(act)
        o2, r2, d2, i2 = dummy.step(act)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        n_done += int(d1.sum())
        for a, b in zip(i1, i2, strict=True):
            assert a.keys() == b.keys()
            for key in b:
                if isinstance(b[key], np.ndarray):
                    np.testing.assert_array_equal(a[key], b[key])
                else:
                    assert a[key] == b[key], key
    assert n_done >= 4


def test_sb3_adapter_truncation_flag():
    ours = make_sb3_vec_env(2, seed=0, max_episode_steps=3, v0=30.0)
    ours.reset()
    for _ in range(2):
        _, _, dones, _ = ours.step(np.zeros((2, 1)))
        assert not dones.any()
    obs, _, dones, infos = ours.step(np.zeros((2, 1)))
    assert dones.all() and all(i["TimeLimit.truncated"] for i in infos)
    assert all("terminal_observation" in i for i in infos)
    assert not np.array_equal(obs[0], infos[0]["terminal_observation"])


def test_vec_monitor_and_evaluate_policy_work_on_the_adapter():
    venv = VecMonitor(make_sb3_vec_env(4, seed=0, full_info=False, v0=(5.0, 8.0)))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    mean, std = evaluate_policy(model, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and mean < 0


def _assert_same_info(ours: dict, theirs: dict):
    assert ours.keys() == theirs.keys()
    for key, value in theirs.items():
        if isinstance(value, dict):
            _assert_same_info(ours[key], value)
        else:
            np.testing.assert_array_equal(ours[key], value, err_msg=key)
            assert ours[key].dtype == value.dtype, key


def test_vector_info_equals_sync_vector_env_with_its_masks():
    n, seed = 3, 7
    ours = gym.make_vec(ENV_ID, num_envs=n, **SHORT)
    sync = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="sync", **SHORT)
    _assert_same_info(ours.reset(seed=seed)[1], sync.reset(seed=seed)[1])
    rng = np.random.default_rng(3)
    for _ in range(300):
        act = rng.uniform(-1, 1, (n, 1)).astype(np.float32)
        *_, info = ours.step(act)
        *_, sync_info = sync.step(act)
        _assert_same_info(info, sync_info)
    assert "_distance" in info["reward_terms"]
    with pytest.raises(ValueError, match="read-only"):
        info["_v"][0] = False  # the shared mask cannot be changed in place


def _vector_run(steps, seed, **kwargs):
    """Observations, rewards, flags and the true speeds of a vector env run."""
    venv = gym.make_vec(ENV_ID, **kwargs)
    venv.reset(seed=seed)
    actions = np.random.default_rng(2).uniform(-1, 1, (steps, venv.num_envs, 1))
    rows = []
    for a in actions.astype(np.float32):
        obs, rew, te, tr, info = venv.step(a)
        rows.append((obs, rew, te, tr, info["v"], info["mu_hat"]))
    return rows


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
@pytest.mark.parametrize("model", ["lugre_pseudo_static", BurckhardtExample()])
def test_threaded_vector_env_equals_one_thread_to_the_bit(model):
    """Threads split the cars into groups (13 cars: groups of 6 and 7); every output of
    every step, autoresets and noise included, is the same as on one thread, for a
    built-in and a user model."""
    kwargs = dict(num_envs=13, max_episode_steps=300, friction_model=model, **SHORT)
    one = _vector_run(900, 4, num_threads=1, **kwargs)
    two = _vector_run(900, 4, num_threads=2, **kwargs)
    assert sum(int(r[2].sum() + r[3].sum()) for r in one) >= 13  # resets were exercised
    for a, b in zip(one, two, strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_any_grouping_of_the_cars_gives_the_same_bits():
    """The batch with 1, 3 and 13 groups (on however many threads numba has), on a road
    that turns icy mid-stop, against single cars run alone; and a threaded batch pickles."""
    config = resolve_config(dict(theta=[(0.0, 1.0), (15.0, 4.0)], v0=(8.0, 20.0)))
    n, periods = 13, 400
    actions = np.random.default_rng(3).uniform(-1, 1, (periods, n, 1))
    runs = []
    for groups in (1, 3, 13):
        batch = BrakingBatch(config, n, num_threads=groups)
        for i in range(n):
            batch.reset_car(i, np.random.default_rng(100 + i))
        if groups == 3:
            batch = pickle.loads(pickle.dumps(batch))
        values = []
        for a in actions:
            batch.step(batch.load_actions(a))
            values.append(batch.info_values.copy())
        runs.append(np.array(values))
    assert np.all(runs[0][-1, control_period.I_V] < runs[0][0, control_period.I_V])
    for other in runs[1:]:
        np.testing.assert_array_equal(runs[0], other)
    alone = BrakingBatch(config, 1)
    alone.reset_car(0, np.random.default_rng(100 + 7))
    for k, a in enumerate(actions):
        alone.step(alone.load_actions(a[7]))
        np.testing.assert_array_equal(alone.info_values[:, 0], runs[0][k, :, 7])


def test_num_threads_and_action_shape_errors():
    for bad in (0, 1.5, True, numba.config.NUMBA_NUM_THREADS + 1):
        with pytest.raises(ValueError, match="num_threads must be an integer from 1 to"):
            gym.make_vec(ENV_ID, num_envs=4, num_threads=bad)
        with pytest.raises(ValueError, match="num_threads must be an integer from 1 to"):
            make_sb3_vec_env(4, num_threads=bad)
    venv = gym.make_vec(ENV_ID, num_envs=4)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"actions must have shape \(4, 1\), got \(4, 2\)"):
        venv.step(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"sub-envs \[2\] got \[inf\]"):
        venv.step(np.array([[0.0], [0.0], [np.inf], [0.0]]))
    with pytest.raises(ValueError, match="num_threads"):
        gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="sync", num_threads=2)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_threaded_sb3_adapter_equals_one_thread():
    envs_ = [make_sb3_vec_env(5, seed=9, num_threads=t, **SHORT) for t in (1, 2)]
    for env in envs_:
        env.reset()
    rng = np.random.default_rng(4)
    for _ in range(600):
        act = rng.uniform(-1, 1, (5, 1)).astype(np.float32)
        (o1, r1, d1, i1), (o2, r2, d2, i2) = (env.step(act) for env in envs_)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert [i["v"] for i in i1] == [i["v"] for i in i2]
