"""Residual actions on peak_seeking (agents/residual.py): ``u = 0`` is the seeker to the
bit, a nudge moves the target by ``rate*dt*u`` per period, a gain scales the seeker's own
step by ``G**u``, the training wrapper equals the plain adapter driven by the same map, the
interface's save and reload, and bad input."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import stopping_distance

import envs  # noqa: F401  (registers the env)
from agents.controllers import make_controller
from agents.interfaces import interface_from_dict
from agents.residual import INPUTS, ResidualInterface, SeekerResidual
from agents.sb3_vec_env import make_sb3_vec_env
from envs.actions import valve_steps
from train.train import rate_interface

ENV_ID = "QuarterCarBraking-v0"
P_MAX, DT, LOCK = 8000.0, 0.005, 0.5


class _Constant:
    """A stand-in network that always outputs ``u``."""

    def __init__(self, u: float) -> None:
        self.u = u

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((np.asarray(obs).shape[0], 1), self.u, np.float32), state


def _interface(history: int = 1) -> ResidualInterface:
    return ResidualInterface(2.0, P_MAX, DT, LOCK, None, history)


@pytest.mark.parametrize("road", [
    {"friction_model": "parameter_based", "theta": 1.0, "v0": 25.0},
    {"friction_model": "burckhardt", "surface": "snow", "v0": 20.0},
])
def test_action_zero_brakes_exactly_as_peak_seeking_twice_in_a_row(road):
    env = gym.make(ENV_ID, **road)
    seeker = stopping_distance(make_controller("peak_seeking", env), env)
    policy = _interface(history=3).policy(_Constant(0.0))
    assert stopping_distance(policy, env) == seeker
    assert stopping_distance(policy, env) == seeker  # the seeker's memory is cleared
    assert stopping_distance(_interface().policy(_Constant(-1.0)), env) != pytest.approx(
        seeker, rel=1e-3)
    gain = ResidualInterface(0.0, P_MAX, DT, LOCK, None, 3, gain=4.0)
    assert stopping_distance(gain.policy(_Constant(0.0)), env) == seeker
    assert stopping_distance(gain.policy(_Constant(1.0)), env) != pytest.approx(seeker, rel=1e-4)


def test_a_gain_scales_the_seekers_own_step_by_g_to_the_u():
    """With ``rate`` 0 and ``G`` 4 each period moves the target by ``gain*dt*climb*4**u``
    (the seeker's gain 0.5 /s, dt 5 ms), clipped to ``[s_min, s_max]``: nothing in the
    warm-up, where the climb is 0, and the seeker's own step at ``u = 0``."""
    env = gym.make(ENV_ID, friction_model="lugre_dynamic", theta=2.5, v0=25.0)
    residual = SeekerResidual(0.0, P_MAX, DT, LOCK, gain=4.0)
    seeker = residual.seeker
    u = np.array([[1.0], [-1.0], [0.0], [0.5]])
    obs, _ = env.reset(seed=0)
    starts, moved = np.ones(4, dtype=bool), 0
    for _ in range(400):
        rows = np.tile(obs, (4, 1))
        climb = residual.inputs(rows, starts)[:, 1].astype(np.float64)
        np.testing.assert_array_equal(climb, seeker.climb.astype(np.float32))
        before = seeker.target.copy()
        action = residual(rows, u)
        expected = np.clip(before + 0.5 * DT * seeker.climb * 4.0 ** u[:, 0], seeker.s_min,
                           seeker.s_max)
        np.testing.assert_allclose(seeker.target, expected, rtol=0, atol=1e-15)
        moved += int(np.any(seeker.climb != 0))
        starts[:] = False
        obs, *_ = env.step(action[0])  # the car follows row 0's target (u = 1)
    assert moved > 300  # past the warm-up of 60 periods the seeker climbs


def test_a_nudge_moves_the_target_by_rate_dt_u_per_period_in_the_warm_up():
    """In the seeker's warm-up its own climb is 0, so ``u`` alone moves the target:
    ``0.2 + k*rate*dt*u`` after k periods (rate 2/s, dt 5 ms: 0.01 per period at u = 1),
    and the input ``seeker_target`` is ``(target - 0.2)/0.1``."""
    residual = SeekerResidual(2.0, P_MAX, DT, LOCK)
    obs = np.tile(np.array([0.9, 0.5, 1.0, 0.1, 0.3]), (3, 1))
    u = np.array([[1.0], [-0.5], [0.0]])
    starts = np.ones(3, dtype=bool)
    for k in range(1, 6):
        inputs = residual.inputs(obs, starts)
        np.testing.assert_array_equal(inputs[:, 1], 0.0)  # warm-up: no climb
        residual(obs, u)
        starts[:] = False
        np.testing.assert_allclose(residual.seeker.target, 0.2 + k * 0.01 * u[:, 0],
                                   rtol=0, atol=1e-12)
    np.testing.assert_allclose(residual.inputs(obs, starts)[:, 0],
                               (0.2 + 5 * 0.01 * u[:, 0] - 0.2) / 0.1, atol=1e-6)
    assert INPUTS == ("seeker_target", "seeker_climb")


def test_training_wrapper_equals_the_plain_adapter_driven_by_the_same_map():
    """The wrapper's cars brake as the plain SB3 adapter under the same seeker and
    nudges, autoresets included; what the agent sees is the observation, then the
    seeker's two inputs."""
    n, steps = 3, 700
    config = {"friction_model": "parameter_based", "theta": 1.0, "v0": (4.0, 7.0)}
    wrapped = _interface().wrap(make_sb3_vec_env(n, seed=0, **config))
    plain = make_sb3_vec_env(n, seed=0, **config)
    residual = SeekerResidual(2.0, P_MAX, DT, LOCK)
    assert wrapped.observation_space.shape == (5 + len(INPUTS),)
    seen = wrapped.reset()
    obs = plain.reset()
    starts = np.ones(n, dtype=bool)
    np.testing.assert_array_equal(seen, np.column_stack([obs, residual.inputs(obs, starts)]))
    u = np.random.default_rng(3).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    finished = 0
    for k in range(steps):
        seen, rw, dw, infos = wrapped.step(u[k])
        obs, rp, dp, _ = plain.step(residual(obs, u[k]))
        starts = dp
        finished += int(dp.sum())
        np.testing.assert_array_equal(seen, np.column_stack([obs, residual.inputs(obs, starts)]))
        np.testing.assert_array_equal(rw, rp)
        np.testing.assert_array_equal(dw, dp)
        for i in np.flatnonzero(dw):
            assert infos[i]["terminal_observation"].shape == (5 + len(INPUTS),)
    assert finished >= 3


def test_a_penalty_takes_penalty_times_u_squared_off_each_reward():
    """With ``penalty`` the training wrapper's rewards are the plain wrapper's minus
    ``penalty*u^2`` of the step's clipped residual, on the same cars (autoresets included);
    the cars brake the same."""
    n, steps, penalty = 3, 500, 2.0e-3
    config = {"friction_model": "parameter_based", "theta": 1.0, "v0": (4.0, 7.0)}
    plain = _interface().wrap(make_sb3_vec_env(n, seed=0, **config))
    interface = ResidualInterface(2.0, P_MAX, DT, LOCK, penalty=penalty)
    penalised = interface.wrap(make_sb3_vec_env(n, seed=0, **config))
    np.testing.assert_array_equal(plain.reset(), penalised.reset())
    actions = np.random.default_rng(4).uniform(-1.5, 1.5, (steps, n, 1)).astype(np.float32)
    finished = 0
    for a in actions:
        seen, rewards, dones, _ = plain.step(a)
        seen_p, rewards_p, dones_p, _ = penalised.step(a)
        np.testing.assert_array_equal(seen, seen_p)
        np.testing.assert_array_equal(dones, dones_p)
        u = np.clip(a[:, 0].astype(np.float64), -1.0, 1.0)
        np.testing.assert_allclose(rewards - rewards_p, penalty * u**2, rtol=1e-5, atol=1e-9)
        finished += int(dones.sum())
    assert finished >= 3


@pytest.mark.parametrize("penalty", [-1e-5, float("nan"), float("inf"), "0.1"])
def test_a_bad_penalty_is_refused_naming_it(penalty):
    with pytest.raises(ValueError, match=r"residual_penalty must be a number >= 0, got"):
        ResidualInterface(1.0, P_MAX, DT, LOCK, penalty=penalty)


def test_an_offset_moves_the_tracked_target_at_once_and_is_not_kept():
    """With ``offset`` the PI tracks ``clip(target + offset*u)`` plus the dither, while
    the kept target moves by ``rate*dt*u`` only (warm-up: no climb)."""
    residual = SeekerResidual(2.0, P_MAX, DT, LOCK, offset=0.1)
    seeker = residual.seeker
    obs = np.tile(np.array([0.9, 0.5, 1.0, 0.1, 0.3]), (3, 1))
    u = np.array([[1.0], [-0.5], [-1.0]])
    residual.inputs(obs, np.ones(3, dtype=bool))
    residual(obs, u)
    np.testing.assert_allclose(seeker.target, 0.2 + 0.01 * u[:, 0], atol=1e-12)
    dither = seeker.dither * np.sin(seeker.dither_step * 1.0)
    tracked = np.clip(seeker.target + 0.1 * u[:, 0], seeker.s_min, seeker.s_max)
    np.testing.assert_allclose(seeker.target_slip, tracked + dither, atol=1e-12)


def test_interface_round_trip():
    interface = ResidualInterface(1.5, 7000.0, 0.005, 0.45, None, 3, offset=0.05,
                                  penalty=1e-4, gain=3.0)
    assert interface_from_dict(interface.to_dict()) == interface
    saved = interface.to_dict()
    for key in ("residual_offset", "residual_penalty", "residual_gain"):
        saved.pop(key)  # a dict without the keys: no offset, no penalty, no gain
    assert interface_from_dict(saved).offset == 0.0
    assert interface_from_dict(saved).penalty == 0.0
    assert interface_from_dict(saved).gain == 1.0


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf"), True, "2"])
def test_a_bad_rate_is_refused_naming_it(rate):
    with pytest.raises(ValueError, match=r"residual_rate must be a number > 0 \[1/s\] \(or >= 0 "
                       r"with residual_gain > 1\), got"):
        ResidualInterface(rate, P_MAX, DT, LOCK)


@pytest.mark.parametrize("gain", [0.5, 101.0, float("nan"), True, "4"])
def test_a_bad_gain_is_refused_naming_it(gain):
    with pytest.raises(ValueError, match=r"residual_gain must be a number in \[1, 100\]"):
        ResidualInterface(0.1, P_MAX, DT, LOCK, gain=gain)
    with pytest.raises(ValueError, match=r"residual_rate must be a number >= 0 \[1/s\] with "
                       r"residual_gain, got -0.1"):
        ResidualInterface(-0.1, P_MAX, DT, LOCK, gain=4.0)


@pytest.mark.parametrize("keys, rate, gain", [
    ({"residual_gain": 4.0}, 0.0, 4.0),
    ({"residual_gain": 4.0, "residual_rate": 0.1}, 0.1, 4.0),
    ({"residual_rate": 0.1}, 0.1, 1.0),
])
def test_the_yaml_keys_of_residual_actions(keys, rate, gain):
    interface = rate_interface(dict(keys), [{"friction_model": "parameter_based"}], 2, 0)
    assert (interface.rate, interface.gain) == (rate, gain)
    with pytest.raises(ValueError, match="exclude each other"):
        rate_interface({**keys, "max_pressure_step": 0.05},
                       [{"friction_model": "parameter_based"}], 2, 0)


@pytest.mark.parametrize("offset", [-0.1, 0.5, float("nan"), False])
def test_a_bad_offset_is_refused_naming_it(offset):
    with pytest.raises(ValueError, match=r"residual_offset must be a number in \[0, 0.5\), got"):
        ResidualInterface(1.0, P_MAX, DT, LOCK, offset=offset)


class _Valve:
    """A stand-in categorical network that always outputs the action ``a``."""

    def __init__(self, a: int) -> None:
        self.a = a

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full(np.asarray(obs).shape[0], self.a, np.int64), state


def _valve_interface(env, offset: float = 0.05) -> ResidualInterface:
    return ResidualInterface(0.1, P_MAX, DT, LOCK, None, 3, offset,
                             valve_steps(env.unwrapped.config))


@pytest.mark.parametrize("road", [
    {"friction_model": "lugre_pseudo_static", "theta": 0.8, "v0": 25.0},
    {"friction_model": "magic_formula", "surface": "wet", "v0": 20.0},
])
def test_on_the_valves_hold_is_peak_seeking_in_the_valve_mode_to_the_bit(road):
    env = gym.make(ENV_ID, action_mode="valve", actuator="hydraulic", **road)
    seeker = stopping_distance(make_controller("peak_seeking", env), env)
    interface = _valve_interface(env)
    assert interface.valve_steps == (75.0, 150.0)  # 15,000 and 30,000 psi/s over 5 ms
    assert stopping_distance(interface.policy(_Valve(1)), env) == seeker
    assert stopping_distance(interface.policy(_Valve(1)), env) == seeker
    lowered = stopping_distance(interface.policy(_Valve(0)), env)
    assert abs(lowered / seeker - 1) > 1e-4  # a lower target: another stop


def test_on_the_valves_the_seekers_pressure_goes_through_the_valve_map():
    """The valve residual's action is the env's valve map of the pressure the Box
    residual commands for the same ``u = a - 1``: build above the applied pressure by more
    than half a period's build, dump below by more than half a dump, else hold."""
    obs = np.array([[0.9, 0.5, 1.0, 0.1, 0.30], [0.9, 0.5, 1.0, 0.4, 0.30],
                    [0.9, 0.5, 1.0, 0.1, 0.01]])
    starts = np.ones(3, dtype=bool)
    for a in (0, 1, 2):
        box = SeekerResidual(0.1, P_MAX, DT, LOCK, 0.05)
        valves = SeekerResidual(0.1, P_MAX, DT, LOCK, 0.05, (75.0, 150.0))
        box.inputs(obs, starts)
        valves.inputs(obs, starts)
        pressure = (box(obs, np.full((3, 1), a - 1.0))[:, 0] + 1.0) / 2.0 * P_MAX
        got = valves(obs, np.full(3, a))
        gap = pressure - obs[:, 4] * P_MAX
        want = np.where(gap > 37.5, 2, np.where(gap < -75.0, 0, 1))
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(valves.seeker.target, box.seeker.target)


@pytest.mark.parametrize("action", [3, -1, 0.5, float("nan")])
def test_on_the_valves_a_bad_action_is_refused_naming_it(action):
    residual = SeekerResidual(0.1, P_MAX, DT, LOCK, 0.05, (75.0, 150.0))
    obs = np.array([[0.9, 0.5, 1.0, 0.1, 0.3]])
    residual.inputs(obs, np.ones(1, dtype=bool))
    with pytest.raises(ValueError, match="valve actions must be 0 .dump., 1 .hold. or 2"):
        residual(obs, np.array([action]))


@pytest.mark.parametrize("steps", [(75.0,), (0.0, 150.0), (75.0, float("nan")), "75"])
def test_bad_valve_steps_are_refused_naming_them(steps):
    with pytest.raises(ValueError, match=r"valve_steps must be two numbers > 0 \[psi\], got"):
        ResidualInterface(0.1, P_MAX, DT, LOCK, valve_steps=steps)


def test_valve_interface_round_trip():
    interface = ResidualInterface(0.1, P_MAX, DT, LOCK, None, 3, 0.05, (75.0, 150.0))
    assert interface_from_dict(interface.to_dict()) == interface
    assert interface_from_dict(_interface().to_dict()).valve_steps is None


@pytest.mark.parametrize("key", ["residual_offset", "residual_penalty"])
def test_the_residual_keys_need_residual_actions(key):
    params = {"max_pressure_step": 0.05, key: 0.01}
    with pytest.raises(ValueError, match=f"{key} needs residual_rate"):
        rate_interface(params, [{"friction_model": "parameter_based"}], 2, 0)


def test_the_gain_setup_yaml_builds_a_gain_interface():
    """``experiments/ppo_seeker_gain.yml``: the seeker's step scaled by ``4**u``, no
    nudge nor offset, scaled observations with their history."""
    from train.train import HYPERPARAMS_DIR, load_hyperparams

    params = load_hyperparams("ppo", HYPERPARAMS_DIR / "experiments" / "ppo_seeker_gain.yml")
    interface = rate_interface(params, [{"friction_model": "parameter_based"}], 2, 0)
    assert (interface.rate, interface.gain, interface.offset) == (0.0, 4.0, 0.0)
    assert interface.history == 3 and interface.obs_scale is not None
    assert "residual_gain" not in params  # popped: SB3 never sees it
