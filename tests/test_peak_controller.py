"""The peak-estimate-tracking controller: its target law, its refusal without a peak
estimator, its memory per stop, and a closed-loop stop against slip tracking."""

import gymnasium as gym
import numpy as np
import pytest

from agents.controllers import CONTROLLERS, PeakEstimateTracking, make_controller
from envs import ENV_ID
from envs.config import resolve_config
from envs.control_period import (
    OBS_LAMBDA_STAR_HAT,
    OBS_LAMBDA_STAR_STD,
    OBS_MU_HAT,
    OBS_PRESSURE,
    OBS_SLIP_HAT,
)
from train.evaluate import run_episode
from train.scenarios import Scenario

RLS = {"peak_estimator": "rls"}


def _observations(lam, std, slip=0.1):
    """A batch of 8-entry observations with the given peak slots."""
    obs = np.zeros((len(lam), 8))
    obs[:, OBS_MU_HAT] = 0.5
    obs[:, OBS_SLIP_HAT] = slip
    obs[:, OBS_PRESSURE] = 0.3
    obs[:, OBS_LAMBDA_STAR_HAT] = lam
    obs[:, OBS_LAMBDA_STAR_STD] = std
    return obs


def test_the_target_is_the_clipped_estimate_less_the_margin_rate_limited():
    config = resolve_config(RLS)
    dt, lock = config["control_dt"], config["lock_slip"]
    base, gain, rate, lock_margin = 0.01, 2.0, 3.0, 0.05
    ctl = PeakEstimateTracking(config, base_margin=base, std_gain=gain, target_rate=rate,
                               lock_margin=lock_margin, dither=0.0)
    # rows: an ordinary estimate, one over the lock bound, one under S_MIN, a wide std
    lam = np.array([0.17, 0.60, 0.01, 0.30])
    std = np.array([0.002, 0.0, 0.0, 0.05])
    wanted = []
    for lam_i, std_i in zip(lam, std, strict=True):  # by hand, row by row
        w = lam_i - (base + gain * std_i)
        wanted.append(min(max(w, 0.02), lock - lock_margin))
    wanted = np.array(wanted)
    np.testing.assert_allclose(wanted, [0.156, 0.45, 0.02, 0.19])
    ctl.predict(_observations(lam, std), episode_start=np.ones(4, bool))
    first = np.minimum(wanted, 0.2)  # min(target, START), then one rate-limited step
    expected = first + np.clip(wanted - first, -rate * dt, rate * dt)
    np.testing.assert_allclose(ctl.target, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(ctl.target_slip, expected, rtol=0, atol=1e-15)
    # the estimate jumps: the target moves rate*dt per period towards it
    lam2 = np.array([0.40, 0.10, 0.30, 0.30])
    wanted2 = np.clip(lam2 - (base + gain * std), 0.02, lock - lock_margin)
    for _ in range(5):
        ctl.predict(_observations(lam2, std), episode_start=np.zeros(4, bool))
        expected = expected + np.clip(wanted2 - expected, -rate * dt, rate * dt)
        np.testing.assert_allclose(ctl.target, expected, rtol=0, atol=1e-12)


def test_the_pi_tracks_the_target_as_slip_tracking_does():
    """With the dither off, the pressure is SlipTracking's at the same target."""
    config = resolve_config(RLS)
    ctl = PeakEstimateTracking(config, dither=0.0)
    obs = _observations(np.array([0.17]), np.array([0.0]), slip=0.12)
    ctl.predict(obs, episode_start=[True])
    veh = ctl.vehicle
    p = ctl.pressures(obs)  # the second period, the integral of the first in it
    e = ctl.target_slip[0] - 0.12
    first_e = 0.17 - 0.12  # min(0.17, START) at the start: already at the estimate
    expected = (veh.r * 0.5 * veh.Fn / veh.kb + ctl.kp * e
                + ctl.ki * first_e * ctl.dt)
    np.testing.assert_allclose(p, [expected], rtol=1e-12)


def test_without_a_peak_estimator_it_refuses_in_one_line():
    assert CONTROLLERS["peak_estimate_tracking"] is PeakEstimateTracking
    for env in (gym.make(ENV_ID), resolve_config({})):
        with pytest.raises(ValueError, match="set the env's config key peak_estimator") as err:
            make_controller("peak_estimate_tracking", env)
        assert "\n" not in str(err.value)
    with pytest.raises(ValueError, match="target_rate must be > 0, got -1"):
        make_controller("peak_estimate_tracking", resolve_config(RLS), target_rate=-1.0)
    with pytest.raises(ValueError, match="dither must be in"):
        make_controller("peak_estimate_tracking", resolve_config(RLS), dither=0.5)


def _stop(env, policy, seed, v0):
    obs, _ = env.reset(seed=seed, options={"v0": v0})
    actions, done = [], False
    while not done:
        action, _ = policy.predict(obs)
        actions.append(np.asarray(action).copy())
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return np.array(actions), info["distance"]


def test_a_reused_controller_drives_each_stop_as_a_fresh_one():
    env = gym.make(ENV_ID, friction_model="burckhardt", surface="wet_asphalt", v0=12.0,
                   **RLS)
    reused = make_controller("peak_estimate_tracking", env)
    stops = [(0, 12.0), (1, 9.0)]
    runs = [_stop(env, reused, seed, v0) for seed, v0 in stops]
    fresh = [_stop(env, make_controller("peak_estimate_tracking", env), seed, v0)
             for seed, v0 in stops]
    for (a, d), (b, e) in zip(runs, fresh, strict=True):
        assert np.array_equal(a, b) and d == e


DRY_ASPHALT_V30 = Scenario("dry_asphalt_v30", "burckhardt", 1.0, 30.0, surface="dry_asphalt")


def test_on_dry_asphalt_with_the_true_peak_it_stops_shorter_than_slip_tracking():
    """Burckhardt dry asphalt (lambda* = 0.17, MODEL.md 11) from 30 m/s, the peak slots
    holding the truth: the distance ratio to the ABS ideal beats slip tracking's (whose
    target 0.2 is past the peak), without locking."""
    tracked, _ = run_episode("peak_estimate_tracking", DRY_ASPHALT_V30, 0,
                             env_kwargs={**RLS, "observation": "truth"})
    slip, _ = run_episode("slip_tracking", DRY_ASPHALT_V30, 0)
    assert tracked["distance_ratio"] < slip["distance_ratio"]
    assert tracked["locked_fraction"] == 0.0


def test_on_dry_asphalt_with_the_rls_estimate_it_is_within_half_a_percent_of_the_oracle():
    """The target on a stop outside both suites: the distance within 0.5 % of
    peak_tracking_oracle's (measured 0.38 %), no locked period."""
    tracked, _ = run_episode("peak_estimate_tracking", DRY_ASPHALT_V30, 0, env_kwargs=RLS)
    oracle, _ = run_episode("peak_tracking_oracle", DRY_ASPHALT_V30, 0)
    assert tracked["distance_ratio"] < 1.005 * oracle["distance_ratio"]
    assert tracked["locked_fraction"] == 0.0
