"""Warm start (train.warm_start): returns, the recorded expert, the regression."""

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.pressure_rate import ObservationScale, RateInterface
from agents.residual import ResidualInterface
from train.train import make_env, training_groups
from train.warm_start import discounted_returns, fit_policy, record_expert, warm_start

GROUPS = training_groups(["parameter_based"], {"v0": (8.0, 12.0)})


def test_discounted_returns_restart_at_episode_ends_and_mask_cut_episodes():
    rewards = np.array([[1.0], [1.0], [1.0], [1.0], [1.0]])
    dones = np.array([[False], [True], [False], [False], [False]])
    ret, mask = discounted_returns(rewards, dones, gamma=0.5, horizon=2)
    np.testing.assert_allclose(ret[:, 0], [1.5, 1.0, 1.75, 1.5, 1.0])
    # the first episode ended: complete; the second is cut: its last 2 steps are dropped
    assert mask[:, 0].tolist() == [True, True, True, False, False]


def test_expert_rates_reproduce_the_controller_through_the_interface():
    interface = RateInterface(0.05, ObservationScale([0.3] * 5, [0.2] * 5), history=2)
    env = make_env(GROUPS, 4, seed=0)
    obs, rates, rewards, dones = record_expert(env, interface, "slip_tracking", 400)
    assert obs.shape == (400, 4, 10) and rates.shape == (400, 4)
    assert np.all(np.abs(rates) <= 1.0) and np.isfinite(rewards).all()
    # after the first build-up the slip tracker's steps are small: the rate is not clipped
    assert np.mean(np.abs(rates[50:]) < 1.0) > 0.95
    assert dones.any()  # short stops: episodes end and restart within the recording


def test_fit_policy_brings_the_actor_to_the_expert():
    interface = RateInterface(0.05, ObservationScale([0.3, 0.3, 0.3, 0.15, 0.1],
                                                     [0.2, 0.2, 0.2, 0.05, 0.05]))
    env = make_env(GROUPS, 4, seed=0)
    obs, rates, rewards, dones = record_expert(env, interface, "slip_tracking", 300)
    ret, mask = discounted_returns(rewards, dones, 0.99, 100)
    model = PPO("MlpPolicy", interface.wrap(make_env(GROUPS, 4, seed=1)), seed=0,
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
    interface = ResidualInterface(0.1, 8000.0, 0.005, 0.5, None, 1, 0.05, (75.0, 150.0))
    env = make_env(groups, 4, seed=0)
    obs, classes, rewards, dones = record_expert(env, interface, "peak_seeking", 200)
    np.testing.assert_array_equal(classes, 1)
    ret, mask = discounted_returns(rewards, dones, 0.99, 100)
    model = PPO("MlpPolicy", interface.wrap(make_env(groups, 4, seed=1)), seed=0,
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
    interface = RateInterface(0.05)
    model = PPO("MlpPolicy", interface.wrap(env), device="cpu")
    with pytest.raises(ValueError, match=r"warm_start smoothing must be a number in \[0, 1\), got"):
        warm_start(model, env, interface, smoothing=smoothing)


def test_the_oracle_expert_of_a_gain_only_residual_is_refused_naming_the_rate():
    """With ``residual_rate`` 0 (``residual_gain`` alone) no nudge can bring the target to
    the oracle's best slip."""
    interface = ResidualInterface(0.0, 8000.0, 0.005, 0.5, None, 1, gain=4.0)
    env = make_env(GROUPS, 2, seed=0)
    with pytest.raises(ValueError, match="warm_start on peak_tracking_oracle needs "
                                         "residual_rate > 0"):
        record_expert(env, interface, "peak_tracking_oracle", 10)
