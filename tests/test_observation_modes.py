"""``observation="truth"``: the true mu, v and slip in the estimates' slots (an ablation)."""

import gymnasium as gym
import numpy as np
import pytest

from agents import make_controller, make_sb3_vec_env
from envs import ENV_ID
from envs.control_period import OBS_MU_HAT, OBS_SLIP_HAT, OBS_V_HAT

CONFIG = dict(friction_model="parameter_based", theta=1.0, v0=20.0, omega_noise=0.03)


def _stop(env, controller, steps=60):
    obs, info = env.reset(seed=3)
    rows = [(obs, info)]
    for _ in range(steps):
        obs, _, terminated, _, info = env.step(controller.predict(obs)[0])
        rows.append((obs, info))
        if terminated:
            break
    return rows


def test_truth_mode_puts_the_true_values_in_the_slots():
    env = gym.make(ENV_ID, observation="truth", **CONFIG)
    assert env.unwrapped.observation_names == ("wheel_speed", "mu", "v", "slip", "pressure")
    v_scale = env.unwrapped.config["v_scale"]
    for obs, info in _stop(env, make_controller("slip_tracking", env)):
        assert obs[OBS_MU_HAT] == np.float32(info["mu"])
        assert obs[OBS_V_HAT] == np.float32(info["v"] / v_scale)
        assert obs[OBS_SLIP_HAT] == np.float32(min(max(info["slip"], -1.0), 1.0))
    estimates = gym.make(ENV_ID, **CONFIG)
    assert estimates.unwrapped.observation_names[1:4] == ("mu_hat", "v_hat", "slip_hat")
    obs, info = _stop(estimates, make_controller("slip_tracking", estimates))[-1]
    assert obs[OBS_MU_HAT] == np.float32(info["mu_hat"]) != np.float32(info["mu"])


def test_mode_follows_reset_options_and_the_vector_envs():
    env = gym.make(ENV_ID, **CONFIG)
    env.reset(seed=0, options={"observation": "truth"})
    assert env.unwrapped.observation_names[1] == "mu"
    env.reset(seed=0)
    assert env.unwrapped.observation_names[1] == "mu_hat"
    venv = gym.make_vec(ENV_ID, num_envs=2, observation="truth", **CONFIG)
    obs, info = venv.reset(seed=0)
    obs, _, _, _, info = venv.step(np.zeros((2, 1), dtype=np.float32))
    np.testing.assert_array_equal(obs[:, OBS_MU_HAT], info["mu"].astype(np.float32))
    assert make_sb3_vec_env(2, observation="truth", **CONFIG).observation_names[3] == "slip"


def test_unknown_mode_names_the_key_and_the_modes():
    with pytest.raises(ValueError, match=r"'observation' must be one of \['estimates', 'truth'\]"):
        gym.make(ENV_ID, observation="oracle")
