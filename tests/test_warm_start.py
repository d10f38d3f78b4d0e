"""Warm start (train.warm_start): returns, the recorded expert, the regression."""

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.adapters import DirectAdapter, RateAdapter, ResidualAdapter
from agents.inputs import Inputs, ObservationScale
from agents.interfaces import AgentInterface
from train.roads import training_groups
from train.train import make_env
from train.warm_start import discounted_returns, fit_policy, record_expert, warm_start

GROUPS = training_groups(["parameter_based"], {"v0": (8.0, 12.0)})


def _rate(max_step: float, scale=None, history: int = 1) -> AgentInterface:
    return AgentInterface(Inputs(scale, history), RateAdapter(max_step))


def _residual(history: int = 1, steps=None) -> AgentInterface:
    return AgentInterface(Inputs(None, history),
                          ResidualAdapter(0.1, 0.05, 8000.0, 0.005, 0.5, steps))


def test_discounted_returns_restart_at_episode_ends_and_mask_cut_episodes():
    rewards = np.array([[1.0], [1.0], [1.0], [1.0], [1.0]])
    dones = np.array([[False], [True], [False], [False], [False]])
    ret, mask = discounted_returns(rewards, dones, gamma=0.5, horizon=2)
    np.testing.assert_allclose(ret[:, 0], [1.5, 1.0, 1.75, 1.5, 1.0])
    # the first episode ended: complete; the second is cut: its last 2 steps are dropped
    assert mask[:, 0].tolist() == [True, True, True, False, False]


def test_expert_rates_reproduce_the_controller_through_the_interface():
    interface = _rate(0.05, ObservationScale([0.3] * 5, [0.2] * 5), history=2)
    env = make_env(GROUPS, 4, seed=0)
    obs, rates, rewards, dones = record_expert(env, interface, "slip_tracking", 400)
    assert obs.shape == (400, 4, 10) and rates.shape == (400, 4)
    assert np.all(np.abs(rates) <= 1.0) and np.isfinite(rewards).all()
    # after the first build-up the slip tracker's steps are small: the rate is not clipped
    assert np.mean(np.abs(rates[50:]) < 1.0) > 0.95
    assert dones.any()  # short stops: episodes end and restart within the recording


def test_fit_policy_brings_the_actor_to_the_expert():
    interface = _rate(0.05, ObservationScale([0.3, 0.3, 0.3, 0.15, 0.1],
                                             [0.2, 0.2, 0.2, 0.05, 0.05]))
    env = make_env(GROUPS, 4, seed=0)
    obs, rates, rewards, dones = record_expert(env, interface, "slip_tracking", 300)
    ret, mask = discounted_returns(rewards, dones, 0.99, 100)
    model = PPO("MlpPolicy", make_env(GROUPS, 4, seed=1, interface=interface), seed=0,
                device="cpu", policy_kwargs={"net_arch": [32, 32]})
    before = fit_policy(model, obs, rates, ret, mask, epochs=0)
    after = fit_policy(model, obs, rates, ret, mask, epochs=60, batch_size=256)
    assert after["actor_mse"] < 0.2 * before["actor_mse"]
    assert after["critic_mse"] < before["critic_mse"]
    assert after["samples"] == 1200


def test_on_the_valves_the_residual_expert_is_a_class_and_smoothing_sets_its_probability():
    """The discrete residual's expert ``peak_seeking`` is class 1 (hold the seeker's own
    target) everywhere; cross-entropy with label smoothing 0.3 has its optimum at the
    probabilities (0.1, 0.8, 0.1), which the fitted actor reaches."""
    import torch as th

    groups = training_groups(["parameter_based"], {"v0": (8.0, 12.0), "action_mode": "valve",
                                                    "actuator": "hydraulic"})
    interface = _residual(steps=(75.0, 150.0))
    env = make_env(groups, 4, seed=0)
    obs, classes, rewards, dones = record_expert(env, interface, "peak_seeking", 200)
    np.testing.assert_array_equal(classes, 1)
    ret, mask = discounted_returns(rewards, dones, 0.99, 100)
    model = PPO("MlpPolicy", make_env(groups, 4, seed=1, interface=interface), seed=0,
                device="cpu", policy_kwargs={"net_arch": [16, 16]})
    fit = fit_policy(model, obs, classes, ret, mask, epochs=150, batch_size=200,
                     smoothing=0.3)
    assert fit["actor_mismatch"] == 0.0
    with th.no_grad():
        x = th.as_tensor(obs.reshape(-1, obs.shape[-1]), dtype=th.float32)
        probs = model.policy.get_distribution(x).distribution.probs.numpy()
    np.testing.assert_allclose(probs.mean(axis=0), [0.1, 0.8, 0.1], atol=0.01)


@pytest.mark.parametrize("smoothing", [1.0, -0.1, float("nan"), True])
def test_a_bad_smoothing_is_refused_naming_it(smoothing):
    env = make_env(GROUPS, 2, seed=0)
    interface = _rate(0.05)
    model = PPO("MlpPolicy", make_env(GROUPS, 2, seed=1, interface=interface), device="cpu")
    with pytest.raises(ValueError, match=r"warm_start smoothing must be a number in \[0, 1\), got"):
        warm_start(model, env, interface, smoothing=smoothing)


def test_the_residual_expert_nudges_the_seekers_target_to_the_oracle_s_best_slip():
    """``peak_tracking_oracle``'s nudge ``clip((s_best - target - gain*dt*climb) /
    (rate*dt), -1, 1)``: in the warm-up (no climb) from the start target 0.2 towards the
    true best slip of parameter_based on its training roads (above 0.2 by more than one
    period's nudge, 0.0005), the full nudge ``u = 1`` at first, and always within
    [-1, 1]."""
    env = make_env(GROUPS, 4, seed=0)
    obs, nudges, _, _ = record_expert(env, _residual(), "peak_tracking_oracle", 100)
    assert obs.shape == (100, 4, 7) and np.all(np.abs(nudges) <= 1.0)
    np.testing.assert_array_equal(nudges[0], 1.0)


@pytest.mark.parametrize("interface, controller, match", [
    (_residual(), "slip_tracking", r"warm_start controller of interface kind 'residual' must "
                                   r"be one of \['peak_tracking_oracle', 'peak_seeking'\]"),
    (AgentInterface(Inputs(None, 2), DirectAdapter("pressure")), "slip_tracking",
     "warm_start controller of interface kind 'direct' must be none: kind 'direct' offers no "
     "expert"),
])
def test_an_expert_the_kind_does_not_offer_is_refused_naming_it(interface, controller, match):
    with pytest.raises(ValueError, match=match):
        record_expert(make_env(GROUPS, 2, seed=0), interface, controller, 10)
