"""The action modes (``envs.actions``): their maps to pressure against closed forms, the
env checkers, vector equals single, and the validation of actions."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import stopping_distance
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs  # noqa: F401  (registers the env)
from agents.adapters import pressure_action
from agents.controllers import make_controller
from agents.sb3_vec_env import make_sb3_vec_env
from envs.actions import VALVE_BUILD, VALVE_DUMP, VALVE_HOLD, valve_steps

ENV_ID = "QuarterCarBraking-v0"
MODES = {
    "pressure": {},
    "pressure_rate": {"action_mode": "pressure_rate"},
    "valve": {"action_mode": "valve", "actuator": "hydraulic"},
}
ROAD = {"friction_model": "parameter_based", "theta": (1.0, 3.0), "v0": (15.0, 25.0)}


@pytest.mark.parametrize("mode", list(MODES))
def test_checkers_pass_in_every_mode(mode):
    env = gym.make(ENV_ID, **ROAD, **MODES[mode])
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    expected = gym.spaces.Discrete(3) if mode == "valve" else gym.spaces.Box(-1, 1, (1,))
    assert env.action_space == expected


def _actions(space, n_steps, seed):
    """Random actions; valves biased to build (dump 10 %, hold 20 %, build 70 %) so that
    the cars stop within the run."""
    if isinstance(space, gym.spaces.Discrete):
        rng = np.random.default_rng(seed)
        return list(rng.choice(3, size=n_steps, p=[0.1, 0.2, 0.7]))
    space.seed(seed)
    return [space.sample() for _ in range(n_steps)]


@pytest.mark.parametrize("mode", list(MODES))
def test_vector_and_sb3_adapter_equal_single_envs_in_every_mode(mode):
    """3 cars for 600 steps of random actions (autoresets included), bit for bit against
    single envs seeded ``S + i`` given the same actions."""
    n, steps, seed = 3, 600, 11
    config = {**ROAD, "theta": 1.0, "v0": (4.0, 7.0), **MODES[mode]}
    single_space = gym.make(ENV_ID, **config).action_space
    per_car = [_actions(single_space, steps, 100 + i) for i in range(n)]
    singles = [gym.make(ENV_ID, **config) for _ in range(n)]
    expected, first_end = [], []
    for i, env in enumerate(singles):
        obs, _ = env.reset(seed=seed + i)
        rows, ends = [obs], []
        for a in per_car[i]:
            obs, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                ends.append((len(rows), obs))
                obs, _ = env.reset()
            rows.append(obs)
        assert ends, "every car must finish an episode in the run"
        expected.append(np.array(rows))
        first_end.append(ends[0])
    vec = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **config)
    sb3 = make_sb3_vec_env(n, **config)
    sb3.seed(seed)
    obs_v, _ = vec.reset(seed=seed)
    obs_s = sb3.reset()
    got_v, got_s = [obs_v], [obs_s]
    for k in range(steps):
        batch = np.array([per_car[i][k] for i in range(n)])
        got_v.append(vec.step(batch)[0])
        got_s.append(sb3.step(batch)[0])
    for i in range(n):
        np.testing.assert_array_equal(np.array(got_s)[:, i], expected[i])
    # the native vector env autoresets at the next step (ignoring that step's action),
    # so it matches the single env up to each car's first episode end, its last
    # observation included
    for i in range(n):
        k, last = first_end[i]
        np.testing.assert_array_equal(np.array(got_v)[:k, i], expected[i][:k])
        np.testing.assert_array_equal(np.array(got_v)[k, i], last)


def test_pressure_rate_mode_moves_the_applied_pressure_by_the_rate_map():
    """Ideal modulator: ``P = clip(P_applied + max_step*p_max*u, 0, p_max)`` is the
    applied pressure at the period's end, exactly; the same map as the rate wrapper's."""
    env = gym.make(ENV_ID, friction_model="parameter_based", theta=1.0, v0=30.0,
                   action_mode="pressure_rate", max_pressure_step=0.1)
    obs, info = env.reset(seed=0)
    p_max = env.unwrapped.config["p_max"]
    applied = 0.0
    for u in (1.0, 0.5, 3.0, -0.25, -1.0, -1.0, -1.0, 0.625):
        wrapper = pressure_action(obs, np.array([u]), 0.1)  # the wrapper's pressure action
        obs, _, _, _, info = env.step(np.array([u], dtype=np.float32))
        applied = min(max(applied + 0.1 * p_max * max(min(u, 1.0), -1.0), 0.0), p_max)
        assert info["pressure"] == applied
        assert (wrapper[0] + 1.0) / 2.0 * p_max == pytest.approx(applied, abs=1e-3)


def test_valve_mode_builds_holds_and_dumps_at_the_modulator_rates():
    """No dead time, no lag: build +75 psi per 5 ms period (15,000 psi/s), hold keeps the
    pressure, dump -150 psi per period (30,000 psi/s) down to 0."""
    env = gym.make(ENV_ID, friction_model="parameter_based", theta=1.0, v0=30.0,
                   action_mode="valve", actuator="hydraulic", actuator_delay=0.0,
                   actuator_tau=0.0)
    env.reset(seed=0)
    plan = [VALVE_BUILD] * 4 + [VALVE_HOLD] * 3 + [VALVE_DUMP] * 3
    got = [env.step(a)[4]["pressure"] for a in plan]
    np.testing.assert_allclose(got, [75, 150, 225, 300, 300, 300, 300, 150, 0, 0], atol=1e-9)


def test_valve_mode_acts_after_the_dead_time():
    env = gym.make(ENV_ID, friction_model="parameter_based", theta=1.0, v0=30.0,
                   action_mode="valve", actuator="hydraulic", actuator_tau=0.0)
    env.reset(seed=0)
    got = [env.step(VALVE_BUILD)[4]["pressure"] for _ in range(4)]
    np.testing.assert_allclose(got, [0, 0, 75, 150], atol=1e-9)  # 10 ms dead time


@pytest.mark.parametrize("action", [3, -1, 1.5, "1", True, None, [1, 2], np.nan])
def test_valve_mode_rejects_what_is_not_a_valve_action(action):
    env = gym.make(ENV_ID, **MODES["valve"])
    env.reset(seed=0)
    with pytest.raises(ValueError, match="0 \\(dump\\), 1 \\(hold\\) or 2 \\(build\\)"):
        env.step(action)


# The accepted forms of one valve action k (envs.actions.action_value).
VALVE_FORMS = {
    "int": int,
    "np.int64": np.int64,
    "np.uint8": np.uint8,
    "0-d array": np.array,
    "(1,) array": lambda k: np.array([k]),
    "float": float,
    "(1,) float32 array": lambda k: np.array([k], dtype=np.float32),
}
# No dead time, no lag: the applied pressure follows the valves within the period.
INSTANT_VALVES = {**MODES["valve"], "actuator_delay": 0.0, "actuator_tau": 0.0}


@pytest.mark.parametrize("form", list(VALVE_FORMS))
def test_each_accepted_valve_action_does_what_it_names(form):
    """Each valve action in each accepted form, at p_max = 200 psi: build raises the
    applied pressure by a period's build (75 psi) or to p_max, hold keeps it, dump lowers
    it by a period's dump (150 psi) or to 0."""
    env = gym.make(ENV_ID, friction_model="parameter_based", theta=1.0, v0=30.0, p_max=200.0,
                   **INSTANT_VALVES)
    env.reset(seed=0)
    assert valve_steps(env.unwrapped.config) == (75.0, 150.0)
    plan = [VALVE_BUILD, VALVE_HOLD, VALVE_BUILD, VALVE_BUILD, VALVE_HOLD, VALVE_DUMP,
            VALVE_HOLD, VALVE_DUMP, VALVE_DUMP]
    got = [env.step(VALVE_FORMS[form](a))[4]["pressure"] for a in plan]
    # +75, hold, +75, to p_max, hold, -150, hold, to 0, stays at 0
    np.testing.assert_allclose(got, [75, 75, 150, 200, 200, 50, 50, 0, 0], atol=1e-9)


def test_vector_valve_actions_are_checked_per_sub_env():
    """Each sub-env's valve acts on its own car (dump, hold, build from 75 psi); a bad
    entry is named by its sub-env."""
    vec = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                       **INSTANT_VALVES)
    vec.reset(seed=0)
    np.testing.assert_allclose(vec.step(np.full(3, VALVE_BUILD))[4]["pressure"], [75] * 3)
    pressure = vec.step(np.array([VALVE_DUMP, VALVE_HOLD, VALVE_BUILD]))[4]["pressure"]
    np.testing.assert_allclose(pressure, [0, 75, 150], atol=1e-9)
    with pytest.raises(ValueError, match=r"sub-envs \[1\] got \[5.0\]"):
        vec.step(np.array([0, 5, 2]))


def test_reset_options_cannot_change_the_action_mode():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match="cannot change 'action_mode'"):
        env.reset(options={"action_mode": "pressure_rate"})


def _stop(mode_config, controller, **road):
    env = gym.make(ENV_ID, **road, **mode_config)
    return stopping_distance(make_controller(controller, env), env)


@pytest.mark.parametrize("mode", ["pressure_rate", "valve"])
def test_slip_tracking_brakes_through_every_mode(mode):
    """The PI's pressures through the mode's inverse map: a stop within 2 % of the
    pressure-mode stop under the same modulator."""
    road = {"friction_model": "parameter_based", "theta": 1.0, "v0": 25.0}
    actuator = {"actuator": "hydraulic"} if mode == "valve" else {}
    base = _stop(actuator, "slip_tracking", **road)
    got = _stop({**MODES[mode], **actuator}, "slip_tracking", **road)
    assert got == pytest.approx(base, rel=0.02)
