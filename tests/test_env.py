"""QuarterCarBraking-v0: registration, config, spaces, reward, episode end, rendering."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from envs import ENV_ID, MAX_EPISODE_STEPS, default_config
from envs.friction import SEED_MODELS, SURFACE_MODELS
from envs.friction.example_user_model import BurckhardtExample
from envs.params import VehicleParams


def _episode(env, policy, seed=0, options=None, max_steps=10_000):
    obs, info = env.reset(seed=seed, options=options)
    rows = [(obs, 0.0, False, False, info)]
    for _ in range(max_steps):
        obs, r, te, tr, info = env.step(policy(obs))
        rows.append((obs, r, te, tr, info))
        if te or tr:
            break
    return rows


def test_make_without_prior_import_and_registering_twice_is_silent():
    env = gym.make("envs:QuarterCarBraking-v0")
    assert env.spec.max_episode_steps == MAX_EPISODE_STEPS == 6000
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        import importlib

        importlib.reload(envs)
    assert ENV_ID in gym.registry


@pytest.mark.parametrize("model", SEED_MODELS)
def test_gymnasium_and_sb3_checkers(model):
    env = gym.make(ENV_ID, friction_model=model).unwrapped
    gym_check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)


def test_spaces_and_observation_names():
    env = gym.make(ENV_ID)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert env.observation_space.dtype == np.float32 and env.observation_space.shape == (5,)
    assert env.unwrapped.observation_names == (
        "wheel_speed", "mu_hat", "v_hat", "slip_hat", "pressure"
    )
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    r = VehicleParams().r
    assert obs[0] == pytest.approx(r * info["omega_measured"] / 40.0, rel=1e-6)
    assert obs[2] == pytest.approx(info["v_hat"] / 40.0, rel=1e-6)


def test_action_mapping_clipping_and_nan():
    env = gym.make(ENV_ID, theta=1.0, v0=30.0, p_max=6000.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.0], np.float32))
    assert info["pressure"] == pytest.approx(3000.0)
    _, _, _, _, info = env.step(np.array([5.0], np.float32))
    assert info["pressure"] == pytest.approx(6000.0)
    _, _, _, _, info = env.step(np.array([-9.0], np.float32))
    assert info["pressure"] == 0.0
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="action must be one finite number"):
            env.step(np.array([bad], np.float32))


@pytest.mark.parametrize("action", [
    0.25, 1, np.float32(0.25), np.array(0.25), [0.25], (0.25,), np.array([0.25]),
    np.array([0.25], np.float32),
])
def test_accepted_action_forms_are_one_and_the_same(action):
    env = gym.make(ENV_ID, p_max=6000.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(action)
    value = float(np.asarray(action).item())
    assert info["pressure"] == pytest.approx((min(value, 1.0) + 1.0) * 3000.0)


@pytest.mark.parametrize("action", [
    "a", "0.5", b"1", ["x"], np.array(["1"]), None, True, np.array([False]), 1 + 2j,
    [0.1, 0.2], np.array([[0.1]]), [[1.0], [2.0, 3.0]], {"a": 1}, np.zeros(100),
])
def test_other_actions_get_the_envs_own_message_through_make(action):
    env = gym.make(ENV_ID)  # the checker and order wrappers pass the action on unchanged
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"^action must be one finite number: a float, a "
                       r"1-element list or an array of shape \(1,\) \(clipped to \[-1, 1\]\); "
                       rf"got .* \({type(action).__name__}\)$"):
        env.step(action)


def test_a_string_action_is_named_in_the_message():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"got 'brake' \(str\)$"):
        env.step("brake")


def test_info_keys_at_reset_and_step():
    env = gym.make(ENV_ID)
    _, info = env.reset(seed=0)
    keys = {"v", "omega", "slip", "mu", "mu_hat", "v_hat", "distance", "time", "theta",
            "pressure", "reward_terms"}
    assert keys <= set(info)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert keys <= set(info)
    assert set(info["reward_terms"]) == {"distance", "lock", "pressure_rate", "energy"}


def test_reward_is_the_weighted_sum_of_its_terms():
    env = gym.make(ENV_ID, reward_distance_weight=2.0, reward_lock_weight=3.0,
                   reward_pressure_rate_weight=0.5, reward_energy_weight=0.25, theta=1.0)
    rows = _episode(env, lambda o: np.array([0.6 if o[4] < 0.5 else -0.2], np.float32))
    assert rows[-1][2]  # terminated
    for _, r, _, _, info in rows[1:]:
        t = info["reward_terms"]
        assert r == pytest.approx(2 * t["distance"] + 3 * t["lock"] + 0.5 * t["pressure_rate"]
                                  + 0.25 * t["energy"])
    # the distance terms add up to minus the stopping distance over v0^2/(2 g)
    info0, info_end = rows[0][4], rows[-1][4]
    d_ref = info0["v"] ** 2 / (2 * 9.81)
    total = sum(row[4]["reward_terms"]["distance"] for row in rows[1:])
    assert total == pytest.approx(-info_end["distance"] / d_ref, rel=1e-9)
    # the energy terms telescope to 1 - v_stop^2/v0^2 whatever the policy did
    energy = sum(row[4]["reward_terms"]["energy"] for row in rows[1:])
    assert energy == pytest.approx(1 - info_end["v"] ** 2 / info0["v"] ** 2, rel=1e-12)
    assert info_end["v"] == pytest.approx(0.5)


def test_reward_prefers_a_shorter_unlocked_stop():
    env = gym.make(ENV_ID, theta=1.0, v0=30.0, friction_model="parameter_based")
    p = VehicleParams()
    def returns(pressure):
        a = np.array([2 * pressure / 8000.0 - 1], np.float32)
        rows = _episode(env, lambda o: a)
        return sum(r[1] for r in rows), rows[-1][4]
    firm, firm_info = returns(p.lock_pressure(0.78))  # near the 0.82 peak: no lock
    soft, soft_info = returns(p.lock_pressure(0.5))
    locked, locked_info = returns(8000.0)
    assert firm_info["distance"] < soft_info["distance"] and firm > soft
    assert locked_info["locked"] and firm > locked


def test_episode_end_terminates_at_stop_speed_and_truncates_at_time_limit():
    env = gym.make(ENV_ID, v0=20.0, theta=1.0)
    rows = _episode(env, lambda o: np.array([-0.6], np.float32))
    assert rows[-1][2] and not rows[-1][3]
    assert rows[-1][4]["v"] == pytest.approx(0.5)
    coast = gym.make(ENV_ID, v0=20.0, theta=1.0)
    rows = _episode(coast, lambda o: np.array([-1.0], np.float32))
    assert rows[-1][3] and not rows[-1][2] and len(rows) - 1 == MAX_EPISODE_STEPS


def test_stepping_after_the_stop_warns_once_and_the_car_stays_at_rest():
    env = gym.make(ENV_ID, v0=5.0, theta=1.0)
    rows = _episode(env, lambda o: np.array([0.0], np.float32))
    assert rows[-1][2]
    with pytest.warns(UserWarning, match="step\\(\\) called after the episode terminated"):
        _, _, terminated, _, info = env.step(np.array([0.0], np.float32))
    assert terminated and info["distance"] == rows[-1][4]["distance"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # once: no second warning
        env.step(np.array([0.0], np.float32))
        env.reset(seed=1)
        env.step(np.array([0.0], np.float32))


def test_default_p_max_locks_every_model_and_road_in_range():
    p_max = default_config()["p_max"]
    for model in SEED_MODELS + SURFACE_MODELS:
        env = gym.make(ENV_ID, friction_model=model, theta=0.5, v0=60.0)
        env.reset(seed=0)
        for _ in range(200):
            _, _, _, _, info = env.step(np.array([1.0], np.float32))
        assert info["omega"] == 0.0, model
    assert p_max == 8000.0


def test_determinism_under_seeds_and_pickling():
    env = gym.make(ENV_ID, omega_noise=0.03)
    policy = lambda o: np.array([0.1], np.float32)  # noqa: E731
    a = _episode(env, policy, seed=3, max_steps=300)
    b = _episode(env, policy, seed=3, max_steps=300)
    for ra, rb in zip(a, b, strict=True):
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[4] == rb[4]
    c = _episode(env, policy, seed=4, max_steps=5)
    assert c[0][4]["v"] != a[0][4]["v"]
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    obs, _ = clone.reset(seed=3)
    np.testing.assert_array_equal(obs, a[0][0])


def test_road_profile_switches_theta_at_the_distance():
    env = gym.make(ENV_ID, theta=[(0.0, 1.0), (30.0, 4.0)], v0=30.0)
    rows = _episode(env, lambda o: np.array([-0.7], np.float32))
    for (_, _, _, _, before), (_, _, _, _, after) in zip(rows, rows[1:], strict=False):
        # theta for a step is taken from the distance at its start
        assert after["theta"] == (1.0 if before["distance"] < 30.0 else 4.0)
    assert {r[4]["theta"] for r in rows} == {1.0, 4.0}


def test_reset_options_override_one_episode():
    env = gym.make(ENV_ID, theta=1.0, v0=30.0)
    _, info = env.reset(seed=0, options={"theta": 2.5, "v0": 20.0})
    assert (info["theta"], info["v"]) == (2.5, 20.0)
    assert env.unwrapped.config["theta"] == 2.5
    _, info = env.reset(seed=0)
    assert (info["theta"], info["v"]) == (1.0, 30.0)
    user_model = BurckhardtExample()
    _, info = env.reset(options={"friction_model": user_model, "observer": {"tau_mu": 0.02}})
    assert isinstance(env.unwrapped.simulator.model, BurckhardtExample)


def test_paper_initialisation_offsets():
    env = gym.make(ENV_ID, v0=40.0, theta=1.0, v_hat0_offset=10.0, omega_hat0_offset=31.0)
    _, info = env.reset(seed=0)
    assert info["v_hat"] == pytest.approx(50.0)
    assert info["omega_hat"] == pytest.approx(40.0 / 0.323 + 31.0)


@pytest.mark.parametrize("config, match", [
    (dict(frictionmodel="lugre_dynamic"), r"unknown config key\(s\) \['frictionmodel'\]"),
    (dict(friction_model="magic"), "config key 'friction_model' must be one of"),
    (dict(friction_model=3), "config key 'friction_model' must be a registered name"),
    (dict(theta=0.0), "theta must be > 0"),
    (dict(theta=(3.0, 1.0)), r"theta range must satisfy 0 < low <= high"),
    (dict(theta=[(5.0, 1.0)]), "theta: theta profile must start at distance 0 m"),
    (dict(theta=[(0.0, 1.0), (0.0, 2.0)]), "distances must increase strictly"),
    (dict(theta="icy"), "theta must be a number > 0, a \\(low, high\\) range"),
    (dict(v0=0.2), r"config key 'v0' must exceed v_stop"),
    (dict(v0=(30.0, 20.0)), r"config key 'v0' range must satisfy"),
    (dict(control_dt=0.005, physics_dt=0.0007), "must be a whole multiple of 'physics_dt'"),
    (dict(physics_dt=0.0), "config key 'physics_dt' must be > 0"),
    (dict(p_max=-1.0), "config key 'p_max' must be > 0"),
    (dict(p_max=float("nan")), "config key 'p_max' must be finite"),
    (dict(actuator_tau=-0.01), "config key 'actuator_tau' must be finite and >= 0"),
    (dict(omega_noise=-0.1), "config key 'omega_noise' must be >= 0"),
    (dict(actuator="pneumatic"), "config key 'actuator' must be one of"),
    (dict(actuator_delay=0.01), "config key 'actuator_delay' needs actuator='hydraulic'"),
    (dict(build_rate=1e4), "config key 'build_rate' needs actuator='hydraulic'"),
    (dict(actuator="hydraulic", actuator_delay=3e-4), "whole multiple of 'physics_dt'"),
    (dict(actuator="hydraulic", build_rate=0.0), "config key 'build_rate' must be > 0"),
    (dict(actuator="hydraulic", dump_rate=float("nan")), "config key 'dump_rate' must be a"),
    (dict(actuator="hydraulic", actuator_delay=-0.01), "'actuator_delay' must be finite and"),
    (dict(action_mode="torque"), "config key 'action_mode' must be one of"),
    (dict(action_mode="valve"), "'action_mode' 'valve' needs actuator='hydraulic'"),
    (dict(max_pressure_step=0.0), r"config key 'max_pressure_step' must be in \(0, 1\]"),
    (dict(observer={"alpha": 0.0}), "config key 'observer': ObserverParams.alpha must be"),
    (dict(observer={"gain": 1.0}), r"config key 'observer' has unknown entries \['gain'\]"),
    (dict(observer=5), "config key 'observer' must be a dict or ObserverParams"),
    (dict(v_hat0_offset=float("inf")), "config key 'v_hat0_offset' must be finite"),
    (dict(lock_slip=1.5), r"config key 'lock_slip' must be in \(0, 1\]"),
    (dict(reward_lock_weight=-1.0), "config key 'reward_lock_weight' must be >= 0"),
    (dict(v_scale="fast"), "config key 'v_scale' must be a number"),
])
def test_every_config_error(config, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make(ENV_ID, **config)
    env = gym.make(ENV_ID)
    with pytest.raises((ValueError, TypeError), match=match):
        env.reset(options=config)


VALVE_ON_IDEAL = ("config key 'action_mode' 'valve' needs actuator='hydraulic' (the valves' "
                  "flow is the modulator's build_rate and dump_rate), got actuator='ideal'")


@pytest.mark.parametrize("mode, actuator, error", [
    ("pressure", "ideal", None), ("pressure", "hydraulic", None),
    ("pressure_rate", "ideal", None), ("pressure_rate", "hydraulic", None),
    ("valve", "hydraulic", None), ("valve", "ideal", VALVE_ON_IDEAL),
])
def test_each_action_mode_on_each_actuator_is_the_one_rule(mode, actuator, error):
    """``envs.actions.check_action_mode`` (the table ``MODE_NEEDS``) accepts every mode on
    every actuator but ``valve`` on the ideal modulator, with one line; ``resolve_config``,
    ``gym.make`` and the native vector env say the same."""
    from envs.actions import check_action_mode, mode_id
    from envs.config import resolve_config

    config = {"action_mode": mode, "actuator": actuator}
    if error is None:
        assert check_action_mode(config) == mode_id(mode)
        assert resolve_config(config)["action_mode"] == mode
        return
    for make in (lambda: check_action_mode(config), lambda: resolve_config(config),
                 lambda: gym.make(ENV_ID, **config),
                 lambda: gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point",
                                      **config)):
        with pytest.raises(ValueError) as err:
            make()
        assert str(err.value) == error


def test_rgb_array_rendering_headless():
    env = gym.make(ENV_ID, render_mode="rgb_array", theta=1.0)
    env.reset(seed=0)
    for _ in range(50):
        env.step(np.array([0.0], np.float32))
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # something is drawn
    with pytest.raises(ValueError, match="render_mode must be one of"):
        gym.make(ENV_ID, render_mode="ascii")
