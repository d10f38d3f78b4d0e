"""A policy's memory belongs to one stop: one instance reused over stops in a plain
Gymnasium loop (no ``episode_start``, no ``reset()``) acts on every stop exactly as a fresh
instance, for a single env and for each row of both vector front-ends; a policy that
cannot tell where a stop begins refuses (:mod:`agents.episodes`)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from agents import CONTROLLERS, load_pretrained, make_controller, make_sb3_vec_env
from envs import ENV_ID

# Ten stops in a row on different models, surfaces, roads and speeds (reset options).
STOPS = [
    {"friction_model": "lugre_dynamic", "theta": 1.9, "v0": 12.0},
    {"friction_model": "burckhardt", "surface": "snow", "v0": 9.0},
    {"friction_model": "parameter_based", "theta": 1.0, "v0": 11.0},
    {"friction_model": "magic_formula", "surface": "wet", "v0": 13.0},
    {"friction_model": "lugre_pseudo_static", "theta": 3.0, "v0": 7.0},
    {"friction_model": "burckhardt", "surface": "dry_cobblestone", "v0": 12.0},
    {"friction_model": "magic_formula", "surface": "ice", "v0": 5.0},
    {"friction_model": "lugre_dynamic", "theta": 1.0, "v0": 9.0, "omega_noise": 0.03},
    {"friction_model": "burckhardt", "surface": "wet_asphalt", "v0": 14.0},
    {"friction_model": "parameter_based", "theta": 2.5, "v0": 8.0},
]
VALVES = {"action_mode": "valve", "actuator": "hydraulic"}
MAX_STEPS = 2000  # [periods] 10 s: longer than every stop above


def _stop(env, policy, seed: int, options: dict, episode_start: bool | None = None):
    """One stop of ``env`` reset with ``seed`` and ``options``, driven by ``policy`` in a
    plain loop (``episode_start`` None), or told ``episode_start`` at every step: its
    actions and distance."""
    obs, _ = env.reset(seed=seed, options=options)
    actions, done = [], False
    start = None if episode_start is None else np.array([episode_start])
    while not done:
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        actions.append(np.asarray(action).copy())
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return np.array(actions), info["distance"]


def _reused_and_fresh(make_policy, config: dict):
    """Every stop of ``STOPS`` driven by one reused instance and by a fresh one each."""
    env = gym.make(ENV_ID, max_episode_steps=MAX_STEPS, **config)
    reused = make_policy(env)
    runs = [_stop(env, reused, seed, stop) for seed, stop in enumerate(STOPS)]
    fresh = [_stop(env, make_policy(env), seed, stop) for seed, stop in enumerate(STOPS)]
    return runs, fresh


POLICIES = [(name, {"peak_estimator": "rls"} if name == "peak_estimate_tracking" else {},
             lambda env, name=name: make_controller(name, env)) for name in CONTROLLERS]
POLICIES += [("rule_based valves", VALVES, lambda env: make_controller("rule_based", env)),
             ("peak_seeking valves", VALVES, lambda env: make_controller("peak_seeking", env)),
             ("shipped ppo", {}, lambda env: load_pretrained("ppo", env=env)),
             ("shipped ppo_valve", VALVES, lambda env: load_pretrained("ppo_valve", env=env)),
             ("shipped ppo_peak", {"peak_estimator": "rls"},
              lambda env: load_pretrained("ppo_peak", env=env)),
             ("shipped ppo_peak_valve", {**VALVES, "peak_estimator": "rls"},
              lambda env: load_pretrained("ppo_peak_valve", env=env))]


# The peak policies' ten stops twice (about 10 s each) run with the slow tests; their
# adapter's rows are checked in the default set by the batch test below.
SLOW_REUSE = ("shipped ppo_peak", "shipped ppo_peak_valve")


@pytest.mark.parametrize("config, make_policy", [
    pytest.param(*p[1:], marks=[pytest.mark.slow] if p[0] in SLOW_REUSE else [])
    for p in POLICIES], ids=[p[0] for p in POLICIES])
def test_a_reused_policy_drives_every_stop_as_a_fresh_one(config, make_policy):
    runs, fresh = _reused_and_fresh(make_policy, config)
    for k, (reused, new) in enumerate(zip(runs, fresh, strict=True)):
        assert np.array_equal(reused[0], new[0]), f"stop {k} ({STOPS[k]})"  # every action
        assert reused[1] == new[1], f"stop {k} ({STOPS[k]})"  # the distance


@pytest.mark.parametrize("name", ["peak_seeking", "shipped ppo"])
def test_a_policy_told_no_starts_carries_its_memory(name):
    """The check above can fail: a policy made without an env and told ``episode_start``
    False at every step carries one stop's memory into the next."""
    env = gym.make(ENV_ID, max_episode_steps=MAX_STEPS)
    if name == "peak_seeking":
        blind = make_controller(name, env.unwrapped.config)  # made for no env
        make = lambda: make_controller(name, env)  # noqa: E731
    else:
        blind = load_pretrained("ppo")
        make = lambda: load_pretrained("ppo", env=env)  # noqa: E731
    _stop(env, blind, 0, STOPS[0], episode_start=False)
    carried = _stop(env, blind, 1, STOPS[1], episode_start=False)[1]
    assert carried != _stop(env, make(), 1, STOPS[1])[1]


def test_without_an_env_or_episode_start_a_policy_with_memory_refuses():
    env = gym.make(ENV_ID, v0=15.0)
    obs, _ = env.reset(seed=0)
    policy = load_pretrained("ppo")
    policy.predict(obs)  # the first look: a fresh policy has nothing to carry
    obs, *_ = env.step(policy.predict(obs, episode_start=[False])[0])
    with pytest.raises(ValueError, match="cannot tell where a new stop begins.*episode_start"):
        policy.predict(obs)
    full = make_controller("full_pressure", gym.make(ENV_ID))
    full.predict(obs)
    full.predict(obs)  # no memory: nothing to tell


def test_a_controller_given_another_envs_observation_refuses():
    env, other = gym.make(ENV_ID, v0=15.0), gym.make(ENV_ID, v0=25.0)
    env.reset(seed=0)
    obs, _ = other.reset(seed=0)
    controller = make_controller("slip_tracking", env)
    controller.predict(obs)
    with pytest.raises(ValueError, match="not the current one of the env it was made for"):
        controller.predict(obs)
    controller.predict(obs, episode_start=[True])  # told: it trusts episode_start


# -- batches: each row its own stops, staggered autoresets ----------------------------
CARS = [{"theta": 1.0, "v0": 7.0}, {"theta": 1.2, "v0": 8.5},
        {"theta": 1.5, "v0": 6.0, "omega_noise": 0.03}, {"theta": 1.0, "v0": 5.0}]
STEPS = 800  # [periods] stops of every car, ending at different steps


def _native(policy_of, told: bool, config: dict | None = None):
    """The native vector env's actions over ``STEPS`` periods (NEXT_STEP autoreset), the
    policy told the starts or not; and each car's finished stops."""
    env = gym.make_vec(ENV_ID, num_envs=len(CARS), cars=CARS, friction_model="lugre_dynamic",
                       **(config or {}))
    policy = policy_of(env)
    obs, _ = env.reset(seed=3)
    start = finished = np.ones(len(CARS), dtype=bool)
    actions, stops = [], np.zeros(len(CARS), dtype=int)
    for _ in range(STEPS):
        action, _ = policy.predict(obs, episode_start=start if told else None)
        actions.append(np.asarray(action).copy())
        obs, _, terminated, truncated, _ = env.step(action)
        start = finished & (stops > 0)  # this step restarted the cars finished at the last
        finished = terminated | truncated
        stops += finished
    return np.array(actions), stops


def _sb3(policy_of, told: bool, config: dict | None = None):
    """The same through the SB3 adapter (SAME_STEP autoreset)."""
    env = make_sb3_vec_env(len(CARS), seed=3, cars=CARS, friction_model="lugre_dynamic",
                           **(config or {}))
    policy = policy_of(env)
    obs = env.reset()
    start = np.ones(len(CARS), dtype=bool)
    actions, stops = [], np.zeros(len(CARS), dtype=int)
    for _ in range(STEPS):
        action, _ = policy.predict(obs, episode_start=start if told else None)
        actions.append(np.asarray(action).copy())
        obs, _, start, _ = env.step(action)
        stops += start
    return np.array(actions), stops


@pytest.mark.parametrize("front_end", [_native, _sb3], ids=["native", "sb3"])
@pytest.mark.parametrize("config, make_policy", [p[1:] for p in POLICIES],
                         ids=[p[0] for p in POLICIES])
def test_each_row_of_a_batch_starts_its_own_stops(front_end, config, make_policy):
    """Made for the vector env, a policy in a plain loop acts as one told the starts by
    ``episode_start`` (SB3's convention), which clears each row's memory alone."""
    plain, stops = front_end(make_policy, told=False, config=config)
    told, _ = front_end(make_policy, told=True, config=config)
    assert stops.min() >= 1 and len(set(stops.tolist())) > 1  # staggered autoresets
    assert np.array_equal(plain, told)


def test_a_batch_row_drives_its_stops_as_a_fresh_single_env_controller():
    """Row ``i`` of the native vector env seeded ``S`` reproduces a single env of its own
    config seeded ``S + i``, stop after stop; a reused controller on the batch acts on each
    of its stops as a fresh controller of that single env."""
    plain, stops = _native(lambda env: make_controller("peak_seeking", env), told=False)
    for i, car in enumerate(CARS):
        env = gym.make(ENV_ID, friction_model="lugre_dynamic", **car)
        obs, _ = env.reset(seed=3 + i)
        row = []
        for _ in range(int(stops[i])):
            controller, done = make_controller("peak_seeking", env), False
            while not done:
                action, _ = controller.predict(obs)
                row.append(action)
                obs, _, terminated, truncated, _ = env.step(action)
                done = terminated or truncated
            row.append(plain[len(row), i] if len(row) < STEPS else None)  # the reset step
            obs, _ = env.reset()  # ignores its action; the next stop continues the rng
        n = min(len(row), STEPS)
        assert np.array_equal(plain[:n, i], np.array(row[:n]))
