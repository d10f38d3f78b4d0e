"""Rate actions (agents.adapters.RateAdapter): the map, the training VecEnv, the learned
policy; the inputs' history and scaling (agents.inputs)."""

import numpy as np
import pytest

from agents import make_sb3_vec_env
from agents.adapters import RateAdapter, pressure_action
from agents.inputs import Inputs, ObservationHistory, ObservationScale
from agents.interface_vec_env import InterfaceVecEnv
from agents.interfaces import AgentInterface
from agents.policy import LearnedPolicy

SHORT = dict(v0=(4.0, 9.0), theta=(1.0, 4.0), friction_model="parameter_based")


def rate_agent(max_step: float, scale=None, history: int = 1) -> AgentInterface:
    return AgentInterface(Inputs(scale, history), RateAdapter(max_step))


def rate_env(venv, max_step: float, scale=None, history: int = 1) -> InterfaceVecEnv:
    return InterfaceVecEnv(venv, rate_agent(max_step, scale, history))


def test_pressure_action_moves_the_applied_pressure_by_at_most_max_step():
    obs = np.zeros((4, 5), np.float32)
    obs[:, 4] = [0.5, 0.5, 0.99, 0.01]
    act = pressure_action(obs, np.array([1.0, -0.4, 1.0, -3.0]), 0.05)
    # levels 0.55, 0.48, 1 (clipped), 0 (u clipped to -1, level clipped to 0)
    np.testing.assert_allclose(act[:, 0], [0.1, -0.04, 1.0, -1.0], atol=1e-6)
    assert act.shape == (4, 1) and act.dtype == np.float32
    single = pressure_action(obs[0], np.array([1.0]), 0.05)
    assert single.shape == (1,) and single[0] == pytest.approx(0.1, abs=1e-6)


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan"), "0.1", True])
def test_max_step_is_validated(bad):
    with pytest.raises(ValueError, match=r"rate interface max_step must be a number in "
                                         r"\(0, 1\], got"):
        RateAdapter(bad)


def test_full_rate_builds_pressure_linearly():
    """u = +1 from rest: the applied pressure after k periods is k * max_step * p_max."""
    env = rate_env(make_sb3_vec_env(2, seed=0, full_info=True, v0=30.0, theta=1.0), 0.02)
    env.reset()
    for k in range(1, 6):
        _, _, _, infos = env.step(np.ones((2, 1), np.float32))
        assert infos[0]["pressure"] == pytest.approx(k * 0.02 * 8000.0, rel=1e-6)


def test_wrapper_equals_the_plain_adapter_driven_by_pressure_action():
    n, steps, max_step = 3, 1200, 0.05
    rng = np.random.default_rng(1)
    rates = rng.uniform(-0.5, 1, (steps, n, 1)).astype(np.float32)
    wrapped = rate_env(make_sb3_vec_env(n, seed=7, **SHORT), max_step)
    plain = make_sb3_vec_env(n, seed=7, **SHORT)
    obs_w, obs_p = wrapped.reset(), plain.reset()
    episodes = 0
    for u in rates:
        obs_p_next, r_p, d_p, _ = plain.step(pressure_action(obs_p, u, max_step))
        obs_w, r_w, d_w, _ = wrapped.step(u)
        np.testing.assert_array_equal(obs_w, obs_p_next)
        np.testing.assert_array_equal(r_w, r_p)
        np.testing.assert_array_equal(d_w, d_p)
        obs_p = obs_p_next
        episodes += int(d_p.sum())
    assert episodes >= 2  # autoresets were crossed


def test_wrapper_needs_a_reset_first():
    env = rate_env(make_sb3_vec_env(1, seed=0), 0.05)
    with pytest.raises(RuntimeError, match="reset"):
        env.step_async(np.zeros((1, 1)))


class _ConstantModel:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        obs = np.asarray(observation)
        return np.full(obs.shape[:-1] + (1,), 0.5, np.float32), state


def test_rate_policy_returns_pressure_actions_for_one_or_many_observations():
    policy = LearnedPolicy(_ConstantModel(), rate_agent(0.1))
    assert policy.action_mode == "pressure" and not policy.has_memory
    obs = np.zeros((2, 5), np.float32)
    obs[:, 4] = [0.2, 0.97]
    actions, _ = policy.predict(obs)
    np.testing.assert_allclose(actions[:, 0], [2 * 0.25 - 1, 1.0], atol=1e-6)
    one, _ = policy.predict(obs[0])
    assert one.shape == (1,) and one[0] == pytest.approx(-0.5, abs=1e-6)


def test_history_shifts_and_restarts_rows():
    h = ObservationHistory(3)  # newest frame, then the last two one-step changes
    first = np.array([[1.0, 10.0], [2.0, 20.0]], np.float32)
    np.testing.assert_array_equal(h.start(first), [[1, 10, 0, 0, 0, 0], [2, 20, 0, 0, 0, 0]])
    np.testing.assert_array_equal(h.push(first + 1)[0], [2, 11, 1, 1, 0, 0])
    np.testing.assert_array_equal(h.push(first + 4)[0], [5, 14, 3, 3, 1, 1])
    out = h.start(np.array([[7.0, 70.0], [9.0, 90.0]], np.float32), rows=np.array([1]))
    np.testing.assert_array_equal(out, [[5, 14, 3, 3, 1, 1], [9, 90, 0, 0, 0, 0]])
    with pytest.raises(ValueError, match="history must be an integer >= 1"):
        ObservationHistory(0)


def test_observation_scale_measures_and_rejects_bad_scales():
    obs = np.array([[0.0, 1.0], [2.0, 1.0]])
    scale = ObservationScale.measure(obs, floor=0.5)
    np.testing.assert_allclose(scale.center, [1.0, 1.0])
    np.testing.assert_allclose(scale.scale, [1.0, 0.5])  # std 1, and 0 floored to 0.5
    np.testing.assert_allclose(scale(obs), [[-1.0, 0.0], [1.0, 0.0]])
    assert ObservationScale(**scale.to_dict())(obs).tolist() == scale(obs).tolist()
    with pytest.raises(ValueError, match="positive scales"):
        ObservationScale([0.0], [0.0])


class _LinearModel:
    """A deterministic 'network': rate = tanh(w . x), with x the stacked input."""

    def __init__(self, dim):
        self.w = np.random.default_rng(3).normal(size=dim)
        self.seen = []

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        x = np.asarray(observation, np.float64).reshape(-1, self.w.size)
        self.seen.append(x.copy())
        return np.tanh(x @ self.w + 1.0).reshape(-1, 1).astype(np.float32), state


def test_rate_policy_on_the_plain_env_replays_training_on_the_wrapper():
    """What the network sees through LearnedPolicy on the plain env (history 3, scaled) is
    what it saw on the training wrapper: both runs give the same trajectory, autoresets
    included, and the wrapper's terminal observation starts with the last frame."""
    n, steps, max_step, history = 2, 900, 0.05, 3
    scale = ObservationScale([0.4, 0.4, 0.4, 0.2, 0.1], [0.2, 0.3, 0.2, 0.05, 0.05])
    wrapped = rate_env(make_sb3_vec_env(n, seed=5, **SHORT), max_step, scale, history)
    assert wrapped.observation_space.shape == (5 * history,)
    plain = make_sb3_vec_env(n, seed=5, **SHORT)
    model = _LinearModel(5 * history)
    policy = LearnedPolicy(model, rate_agent(max_step, scale, history))
    obs_w, obs_p = wrapped.reset(), plain.reset()
    starts = np.ones(n, bool)
    ends = 0
    for _ in range(steps):
        np.testing.assert_allclose(obs_w[:, :5], scale(obs_p), rtol=1e-6)
        rate, _ = model.predict(obs_w)
        action, _ = policy.predict(obs_p, episode_start=starts)
        np.testing.assert_allclose(model.seen[-1], model.seen[-2], rtol=1e-6)
        np.testing.assert_array_equal(action, pressure_action(obs_p, rate, max_step))
        obs_w, r_w, d_w, info_w = wrapped.step(rate)
        obs_p, r_p, d_p, info_p = plain.step(action)
        np.testing.assert_array_equal(r_w, r_p)
        for i in np.flatnonzero(d_w):
            last = info_w[i]["terminal_observation"][:5]
            np.testing.assert_allclose(last, scale(info_p[i]["terminal_observation"]), rtol=1e-6)
        starts = d_p
        ends += int(d_p.sum())
    assert ends >= 2
