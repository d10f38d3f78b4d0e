"""Residual actions on peak_seeking (agents.adapters.ResidualAdapter): ``u = 0`` is the
seeker to the bit, a nudge moves the target by ``rate*dt*u`` per period, the training
VecEnv equals the plain adapter driven by the same map, the interface's save and reload,
the hyperparameter file's keys, and bad input."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import stopping_distance

import envs  # noqa: F401  (registers the env)
from agents.adapters import FEATURES, ResidualAdapter
from agents.controllers import make_controller
from agents.inputs import Inputs
from agents.interface_vec_env import InterfaceVecEnv
from agents.interfaces import AgentInterface, interface_from_dict
from agents.policy import LearnedPolicy
from agents.sb3_vec_env import make_sb3_vec_env
from envs.actions import valve_steps
from train.train import agent_interface

ENV_ID = "QuarterCarBraking-v0"
P_MAX, DT, LOCK = 8000.0, 0.005, 0.5


def _adapter(rate: float = 2.0, offset: float = 0.0, steps=None) -> ResidualAdapter:
    return ResidualAdapter(rate, offset, P_MAX, DT, LOCK, steps)


def _features(adapter: ResidualAdapter, obs: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """The adapter's features at ``obs``, the rows of ``starts`` beginning an episode."""
    adapter.reset(starts)
    return adapter.features(obs)


class _Constant:
    """A stand-in network that always outputs ``u``."""

    def __init__(self, u: float) -> None:
        self.u = u

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((np.asarray(obs).shape[0], 1), self.u, np.float32), state


def _interface(history: int = 1, adapter: ResidualAdapter | None = None) -> AgentInterface:
    return AgentInterface(Inputs(None, history), adapter or _adapter())


def _policy(model, history: int = 1, adapter: ResidualAdapter | None = None):
    return LearnedPolicy(model, _interface(history, adapter))


@pytest.mark.parametrize("road", [
    {"friction_model": "parameter_based", "theta": 1.0, "v0": 25.0},
    {"friction_model": "burckhardt", "surface": "snow", "v0": 20.0},
])
def test_action_zero_brakes_exactly_as_peak_seeking_twice_in_a_row(road):
    env = gym.make(ENV_ID, **road)
    seeker = stopping_distance(make_controller("peak_seeking", env), env)
    policy = _policy(_Constant(0.0), history=3)
    assert policy.has_memory and policy.action_mode == "pressure"
    assert stopping_distance(policy, env) == seeker
    assert stopping_distance(policy, env) == seeker  # the seeker's memory is cleared
    assert stopping_distance(_policy(_Constant(-1.0)), env) != pytest.approx(seeker, rel=1e-3)


def test_a_nudge_moves_the_target_by_rate_dt_u_per_period_in_the_warm_up():
    """In the seeker's warm-up its own climb is 0, so ``u`` alone moves the target:
    ``0.2 + k*rate*dt*u`` after k periods (rate 2/s, dt 5 ms: 0.01 per period at u = 1),
    and the input ``seeker_target`` is ``(target - 0.2)/0.1``."""
    adapter = _adapter()
    obs = np.tile(np.array([0.9, 0.5, 1.0, 0.1, 0.3]), (3, 1))
    u = np.array([[1.0], [-0.5], [0.0]])
    starts = np.ones(3, dtype=bool)
    for k in range(1, 6):
        features = _features(adapter, obs, starts)
        np.testing.assert_array_equal(features[:, 1], 0.0)  # warm-up: no climb
        adapter.to_env(obs, u)
        starts[:] = False
        np.testing.assert_allclose(adapter.seeker.target, 0.2 + k * 0.01 * u[:, 0],
                                   rtol=0, atol=1e-12)
    np.testing.assert_allclose(_features(adapter, obs, starts)[:, 0],
                               (0.2 + 5 * 0.01 * u[:, 0] - 0.2) / 0.1, atol=1e-6)
    assert FEATURES == ("seeker_target", "seeker_climb")


def test_training_wrapper_equals_the_plain_adapter_driven_by_the_same_map():
    """The wrapper's cars brake as the plain SB3 adapter under the same seeker and
    nudges, autoresets included; what the agent sees is the observation, then the
    seeker's two inputs."""
    n, steps = 3, 700
    config = {"friction_model": "parameter_based", "theta": 1.0, "v0": (4.0, 7.0)}
    wrapped = InterfaceVecEnv(make_sb3_vec_env(n, seed=0, **config), _interface())
    plain = make_sb3_vec_env(n, seed=0, **config)
    adapter = _adapter()
    assert wrapped.observation_space.shape == (5 + len(FEATURES),)
    seen = wrapped.reset()
    obs = plain.reset()
    starts = np.ones(n, dtype=bool)
    np.testing.assert_array_equal(seen, np.column_stack([obs, _features(adapter, obs, starts)]))
    u = np.random.default_rng(3).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    finished = 0
    for k in range(steps):
        seen, rw, dw, infos = wrapped.step(u[k])
        obs, rp, dp, _ = plain.step(adapter.to_env(obs, u[k]))
        starts = dp
        finished += int(dp.sum())
        np.testing.assert_array_equal(seen, np.column_stack([obs, _features(adapter, obs,
                                                                            starts)]))
        np.testing.assert_array_equal(rw, rp)
        np.testing.assert_array_equal(dw, dp)
        for i in np.flatnonzero(dw):
            assert infos[i]["terminal_observation"].shape == (5 + len(FEATURES),)
    assert finished >= 3


def test_an_offset_moves_the_tracked_target_at_once_and_is_not_kept():
    """With ``offset`` the PI tracks ``clip(target + offset*u)`` plus the dither, while
    the kept target moves by ``rate*dt*u`` only (warm-up: no climb)."""
    adapter = _adapter(offset=0.1)
    seeker = adapter.seeker
    obs = np.tile(np.array([0.9, 0.5, 1.0, 0.1, 0.3]), (3, 1))
    u = np.array([[1.0], [-0.5], [-1.0]])
    _features(adapter, obs, np.ones(3, dtype=bool))
    adapter.to_env(obs, u)
    np.testing.assert_allclose(seeker.target, 0.2 + 0.01 * u[:, 0], atol=1e-12)
    dither = seeker.dither * np.sin(seeker.dither_step * 1.0)
    tracked = np.clip(seeker.target + 0.1 * u[:, 0], seeker.s_min, seeker.s_max)
    np.testing.assert_allclose(seeker.target_slip, tracked + dither, atol=1e-12)


def test_interface_round_trip():
    interface = AgentInterface(Inputs(None, 3), ResidualAdapter(1.5, 0.05, 7000.0, 0.005, 0.45))
    record = interface.to_dict()
    assert record["kind"] == "residual" and record["version"] == 2
    assert interface_from_dict(record) == interface
    assert record["adapter"] == {"rate": 1.5, "offset": 0.05, "p_max": 7000.0,
                                 "control_dt": 0.005, "lock_slip": 0.45, "valve_steps": None}


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf"), True, "2"])
def test_a_bad_rate_is_refused_naming_it(rate):
    with pytest.raises(ValueError, match=r"residual interface rate must be a number > 0 "
                                         r"\[1/s\], got"):
        _adapter(rate)


@pytest.mark.parametrize("offset", [-0.1, 0.5, float("nan"), False])
def test_a_bad_offset_is_refused_naming_it(offset):
    with pytest.raises(ValueError, match=r"residual interface offset must be a number in "
                                         r"\[0, 0.5\), got"):
        _adapter(offset=offset)


GROUPS = [{"friction_model": "parameter_based"}]


@pytest.mark.parametrize("keys, mode", [
    ({"rate": 0.1, "offset": 0.05}, "pressure"),
    ({"rate": 0.1}, "pressure"),
    ({"rate": 0.1, "offset": 0.05}, "valve"),
])
def test_the_interface_keys_build_a_residual_in_the_env_s_action_mode(keys, mode):
    groups = [{**GROUPS[0], "action_mode": mode, "actuator": "hydraulic"}]
    interface = agent_interface({"kind": "residual", "history": 3, **keys}, groups, 2, 0)
    adapter = interface.adapter
    assert (adapter.rate, adapter.offset) == (0.1, keys.get("offset", 0.0))
    assert interface.inputs.history == 3 and interface.inputs.scale is None
    assert adapter.action_mode == mode
    assert adapter.valve_steps == ((75.0, 150.0) if mode == "valve" else None)


@pytest.mark.parametrize("keys, match", [
    ({"kind": "residual"}, "interface kind 'residual' needs rate"),
    ({"kind": "residual", "rate": 0.1, "max_step": 0.05},
     r"interface kind 'residual' does not take \['max_step'\]"),
    ({"kind": "residual", "rate": 0.1, "gain": 4.0},
     r"interface kind 'residual' does not take \['gain'\]"),
    ({"kind": "seeker", "rate": 0.1}, r"unknown interface kind 'seeker'; valid: \['direct', "),
    ({"kind": "residual", "rate": 0.1, "history": 0}, "history must be an integer >= 1"),
])
def test_bad_interface_keys_are_refused_in_one_line(keys, match):
    with pytest.raises(ValueError, match=match):
        agent_interface(keys, GROUPS, 2, 0)


def test_the_residual_drives_no_pressure_rate_env():
    groups = [{**GROUPS[0], "action_mode": "pressure_rate"}]
    with pytest.raises(ValueError, match="interface kind 'residual' drives the env's "
                                         "action_mode pressure or valve, got 'pressure_rate'"):
        agent_interface({"kind": "residual", "rate": 0.1}, groups, 2, 0)


class _Valve:
    """A stand-in categorical network that always outputs the action ``a``."""

    def __init__(self, a: int) -> None:
        self.a = a

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full(np.asarray(obs).shape[0], self.a, np.int64), state


def _valve_interface(env, offset: float = 0.05) -> AgentInterface:
    return _interface(3, _adapter(0.1, offset, valve_steps(env.unwrapped.config)))


@pytest.mark.parametrize("road", [
    {"friction_model": "lugre_pseudo_static", "theta": 0.8, "v0": 25.0},
    {"friction_model": "magic_formula", "surface": "wet", "v0": 20.0},
])
def test_on_the_valves_hold_is_peak_seeking_in_the_valve_mode_to_the_bit(road):
    env = gym.make(ENV_ID, action_mode="valve", actuator="hydraulic", **road)
    seeker = stopping_distance(make_controller("peak_seeking", env), env)
    interface = _valve_interface(env)
    assert interface.adapter.valve_steps == (75.0, 150.0)  # 15,000 and 30,000 psi/s, 5 ms
    policy = LearnedPolicy(_Valve(1), interface)
    assert policy.action_mode == "valve"
    assert stopping_distance(policy, env) == seeker
    assert stopping_distance(policy, env) == seeker
    lowered = stopping_distance(LearnedPolicy(_Valve(0), interface), env)
    assert abs(lowered / seeker - 1) > 1e-4  # a lower target: another stop


def test_on_the_valves_the_seekers_pressure_goes_through_the_valve_map():
    """The valve residual's action is the env's valve map of the pressure the Box
    residual commands for the same ``u = a - 1``: build above the applied pressure by more
    than half a period's build, dump below by more than half a dump, else hold."""
    obs = np.array([[0.9, 0.5, 1.0, 0.1, 0.30], [0.9, 0.5, 1.0, 0.4, 0.30],
                    [0.9, 0.5, 1.0, 0.1, 0.01]])
    starts = np.ones(3, dtype=bool)
    for a in (0, 1, 2):
        box = _adapter(0.1, 0.05)
        valves = _adapter(0.1, 0.05, (75.0, 150.0))
        _features(box, obs, starts)
        _features(valves, obs, starts)
        pressure = (box.to_env(obs, np.full((3, 1), a - 1.0))[:, 0] + 1.0) / 2.0 * P_MAX
        got = valves.to_env(obs, np.full(3, a))
        gap = pressure - obs[:, 4] * P_MAX
        want = np.where(gap > 37.5, 2, np.where(gap < -75.0, 0, 1))
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(valves.seeker.target, box.seeker.target)


@pytest.mark.parametrize("action", [3, -1, 0.5, float("nan")])
def test_on_the_valves_a_bad_action_is_refused_naming_it(action):
    adapter = _adapter(0.1, 0.05, (75.0, 150.0))
    obs = np.array([[0.9, 0.5, 1.0, 0.1, 0.3]])
    _features(adapter, obs, np.ones(1, dtype=bool))
    with pytest.raises(ValueError, match="valve actions must be 0 .dump., 1 .hold. or 2"):
        adapter.to_env(obs, np.array([action]))


@pytest.mark.parametrize("steps", [(75.0,), (0.0, 150.0), (75.0, float("nan")), "75"])
def test_bad_valve_steps_are_refused_naming_them(steps):
    with pytest.raises(ValueError, match=r"valve_steps must be two numbers > 0 \[psi\], got"):
        _adapter(0.1, steps=steps)


def test_valve_interface_round_trip():
    interface = _interface(3, _adapter(0.1, 0.05, (75.0, 150.0)))
    assert interface_from_dict(interface.to_dict()) == interface
    assert interface.to_dict()["adapter"]["valve_steps"] == [75.0, 150.0]
    assert interface_from_dict(_interface().to_dict()).adapter.valve_steps is None
