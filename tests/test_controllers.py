"""Baseline controllers: interface, physics of their stops, the truth rule."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import VEHICLE
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecMonitor

from agents import make_sb3_vec_env
from agents.controllers import CONTROLLERS, make_controller
from envs import ENV_ID
from envs.config import resolve_config
from envs.friction import make_friction_model
from train.evaluate import run_episode
from train.scenarios import NOISE_OBSERVER, Scenario, ideal_distance, locked_ideal_distance


def test_names_and_errors():
    env = gym.make(ENV_ID)
    assert set(CONTROLLERS) == {"slip_tracking", "slip_tracking_oracle", "full_pressure",
                                "rule_based", "peak_tracking_oracle", "peak_seeking",
                                "peak_estimate_tracking"}
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        make_controller("pid", env)
    with pytest.raises(ValueError, match="target_slip out of range"):
        make_controller("slip_tracking", env, target_slip=1.5)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
@pytest.mark.parametrize("config", [{}, {"peak_estimator": "rls"}])
def test_predict_has_the_sb3_signature_on_single_and_vector_envs(name, config):
    if name == "peak_estimate_tracking" and not config:
        pytest.skip("needs the peak slots of the observation")
    env = gym.make(ENV_ID, **config)
    obs, _ = env.reset(seed=0)
    ctl = make_controller(name, env)
    action, state = ctl.predict(obs, state=None, episode_start=None, deterministic=True)
    assert action.shape == (1,) and action.dtype == np.float32 and state is None
    assert env.action_space.contains(action)
    venv = gym.make_vec(ENV_ID, num_envs=3, **config)
    obs, _ = venv.reset(seed=0)
    ctl = make_controller(name, venv)
    actions, _ = ctl.predict(obs, episode_start=np.ones(3, bool))
    assert actions.shape == (3, 1)
    venv.step(actions)


def test_full_pressure_is_plus_one():
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=0)
    assert make_controller("full_pressure", env).predict(obs)[0][0] == 1.0


@pytest.mark.parametrize("theta", [1.0, 2.5, 4.0])
@pytest.mark.parametrize("model", ["lugre_pseudo_static", "parameter_based"])
def test_slip_tracking_beats_full_pressure_without_locking(model, theta):
    scenario = Scenario("t", model, theta, 25.0)
    tracked, _ = run_episode("slip_tracking", scenario, seed=0)
    full, _ = run_episode("full_pressure", scenario, seed=0)
    assert tracked["stopping_distance_m"] < full["stopping_distance_m"]
    assert tracked["locked_fraction"] < 0.01 and full["locked_fraction"] > 0.9


@pytest.mark.parametrize("name", ["slip_tracking", "full_pressure", "rule_based",
                                  "peak_seeking"])
@pytest.mark.parametrize("config", [{}, {"action_mode": "valve", "actuator": "hydraulic"}])
def test_a_controller_made_from_the_resolved_config_acts_as_one_made_for_the_env(name, config):
    """Made from ``env.unwrapped.config`` (no env) and told ``episode_start``, a controller
    gives the actions of one made for the env, to the bit, over a stop."""
    env = gym.make(ENV_ID, friction_model="lugre_dynamic", theta=1.5, v0=12.0, **config)
    made_for_env = make_controller(name, env)
    from_config = make_controller(name, env.unwrapped.config)
    assert from_config.env is None
    obs, _ = env.reset(seed=0)
    start, done, steps = np.ones(1, bool), False, 0
    while not done:
        action, _ = made_for_env.predict(obs)
        np.testing.assert_array_equal(from_config.predict(obs, episode_start=start)[0], action)
        obs, _, terminated, truncated, _ = env.step(action)
        start, done, steps = np.zeros(1, bool), terminated or truncated, steps + 1
    assert steps > 100


@pytest.mark.parametrize("name", ["slip_tracking_oracle", "peak_tracking_oracle"])
def test_an_oracle_refuses_a_config_for_the_env_it_reads(name):
    with pytest.raises(ValueError, match="reads the true state of the env it is made for: "
                                         "give it the env, not a config mapping"):
        make_controller(name, resolve_config({}))


@pytest.mark.parametrize("theta", [1.0, 2.5, 4.0])
def test_oracle_is_near_the_ideal_slip_distance_on_the_parameter_based_model(theta):
    row, _ = run_episode("slip_tracking_oracle", Scenario("t", "parameter_based", theta, 40.0),
                         seed=0)
    assert 1.0 < row["distance_ratio"] < 1.03


def test_oracle_reads_the_truth_from_its_env_not_the_observation():
    env = gym.make(ENV_ID, theta=1.0, v0=30.0, v_hat0_offset=5.0)  # slip_hat is wrong here
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([-0.5], np.float32))
    fake = obs.copy()
    fake[3] = 0.9  # a corrupted slip estimate
    def first_action(name, observation):  # fresh controllers: their integrators are state
        return make_controller(name, env).predict(observation)[0]

    assert first_action("slip_tracking_oracle", fake) == first_action("slip_tracking_oracle", obs)
    assert first_action("slip_tracking", fake) != first_action("slip_tracking", obs)


def test_rule_based_cycles_without_locking():
    row, trace = run_episode("rule_based", Scenario("t", "parameter_based", 1.0, 30.0), seed=0)
    assert row["locked_fraction"] < 0.01 and row["terminated"]
    assert np.any(np.diff(trace["pressure"]) < 0) and np.any(np.diff(trace["pressure"]) > 0)
    full, _ = run_episode("full_pressure", Scenario("t", "parameter_based", 1.0, 30.0), seed=0)
    assert row["stopping_distance_m"] < full["stopping_distance_m"]


def test_controllers_run_on_the_sb3_adapter_with_evaluate_policy():
    venv = VecMonitor(make_sb3_vec_env(4, seed=0, full_info=False, v0=(10.0, 15.0), theta=1.0))
    ctl = make_controller("slip_tracking", venv)
    mean, _ = evaluate_policy(ctl, venv, n_eval_episodes=4)
    oracle = make_controller("slip_tracking_oracle", venv)
    mean_oracle, _ = evaluate_policy(oracle, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and np.isfinite(mean_oracle)


def test_ideal_distance_closed_forms():
    # the dynamic LuGre steady state peaks at lock: the locked ideal is the integral of
    # the sliding friction
    s = Scenario("t", "lugre_dynamic", 2.0, 30.0)
    from envs.friction import make_friction_model

    model = make_friction_model("lugre_dynamic")
    v = np.linspace(0.5, 30.0, 20001)
    f = v / (VEHICLE.g * model.mu_steady(1.0, v, 2.0) + VEHICLE.sigma_v * VEHICLE.g * v)
    assert locked_ideal_distance(s) == pytest.approx(
        np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(v)), rel=1e-3)
    # the ABS ideal takes the best slip in [0, lock_slip]: the curve's maximum there, on
    # a fine slip grid at every speed
    slips = np.linspace(0.0, 0.5, 5001)[1:]
    mu_abs = np.array([model.mu_steady(slips, x, 2.0).max() for x in v[::50]])
    f = v[::50] / (VEHICLE.g * mu_abs + VEHICLE.sigma_v * VEHICLE.g * v[::50])
    assert ideal_distance(s) == pytest.approx(
        np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(v[::50])), rel=2e-3)
    assert ideal_distance(s, max_slip=1.0) == locked_ideal_distance(s)
    # a profile with one theta is the constant road
    same = Scenario("t", "parameter_based", ((0.0, 2.0), (10.0, 2.0)), 30.0)
    assert ideal_distance(same) == pytest.approx(
        ideal_distance(Scenario("t", "parameter_based", 2.0, 30.0)), rel=1e-5)
    # dry then icy lies between the two constant roads
    mixed = ideal_distance(Scenario("t", "parameter_based", ((0.0, 1.0), (20.0, 4.0)), 30.0))
    dry = ideal_distance(Scenario("t", "parameter_based", 1.0, 30.0))
    icy = ideal_distance(Scenario("t", "parameter_based", 4.0, 30.0))
    assert dry < mixed < icy


def test_abs_ideal_against_the_locked_ideal_model_md_values():
    """docs/model.md 8: dynamic LuGre at theta 2.5 from 40 m/s, 196.0 m for the ABS ideal
    (slip at most 0.5) against 153.1 m for the locked wheel; the parameter-based model
    peaks at 0.2125 < 0.5 for every speed, so both ideals agree."""
    s = Scenario("t", "lugre_dynamic", 2.5, 40.0)
    assert ideal_distance(s) == pytest.approx(196.0, abs=0.05)
    assert locked_ideal_distance(s) == pytest.approx(153.1, abs=0.05)
    pb = Scenario("t", "parameter_based", 1.0, 40.0)
    assert ideal_distance(pb) == locked_ideal_distance(pb)
    with pytest.raises(ValueError, match="max_slip must be in"):
        ideal_distance(pb, max_slip=0.0)


def test_peak_tracking_oracle_targets_the_constrained_optimal_slip():
    """docs/model.md 3.3: the parameter-based peak is at slip 0.2125 for every speed; 3.2: the
    pseudo-static one at 0.2093 at 20 m/s on theta 1; dynamic LuGre rises with slip at
    20 m/s, so its best slip is the upper bound lock_slip - slip_margin = 0.45."""
    env = gym.make("QuarterCarBraking-v0")
    oracle = make_controller("peak_tracking_oracle", env)
    v = np.array([5.0, 20.0, 40.0])
    pb = oracle.best_slip(make_friction_model("parameter_based"), v, np.ones(3))
    np.testing.assert_allclose(pb, 0.2125, atol=3e-4)
    ps = oracle.best_slip(make_friction_model("lugre_pseudo_static"), v[1:2], np.ones(1))
    assert ps[0] == pytest.approx(0.2093, abs=3e-4)
    dyn = oracle.best_slip(make_friction_model("lugre_dynamic"), v[1:2], np.ones(1))
    assert dyn[0] == pytest.approx(0.45)
    with pytest.raises(ValueError, match="slip_margin"):
        make_controller("peak_tracking_oracle", env, slip_margin=0.49)


@pytest.mark.parametrize("model, theta", [("lugre_dynamic", 2.5), ("lugre_pseudo_static", 4.0)])
def test_peak_tracking_oracle_stops_shorter_than_slip_tracking(model, theta):
    scenario = Scenario("t", model, theta, 30.0)
    oracle, _ = run_episode("peak_tracking_oracle", scenario, seed=0)
    fixed, _ = run_episode("slip_tracking", scenario, seed=0)
    assert oracle["terminated"] and oracle["stopping_distance_m"] < fixed["stopping_distance_m"]
    assert oracle["distance_ratio"] < 1.05


def _surface_ideal_distance(surface: str, v0: float, v_stop: float = 0.5) -> float:
    """The ABS ideal on a Burckhardt surface (theta 1, slip at most 0.5): the integral of
    ``v/(g*mu_star + sigma_v*g*v) dv`` with the peak friction ``mu_star(v)``."""
    model = make_friction_model("burckhardt", surface=surface)
    v = np.linspace(v_stop, v0, 240)
    mu = np.array([model.peak(x, 1.0, 0.5)[1] for x in v])
    f = v / (VEHICLE.g * mu + VEHICLE.sigma_v * VEHICLE.g * v)
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(v)))


@pytest.mark.parametrize("surface, fraction, bound", [
    ("dry_cobblestone", 0.92, 1.05),  # peak at slip 0.40 (docs/model.md 9)
    ("snow", 0.99, 1.02),  # peak at slip 0.06
])
def test_peak_seeking_finds_a_peak_far_from_the_fixed_target(surface, fraction, bound):
    """On Burckhardt surfaces whose peak lies far from slip 0.2, the adaptive controller
    stops shorter than fixed-target slip tracking (14 % off the ideal on dry cobblestone)
    and within ``bound`` of the ABS ideal."""
    env = gym.make(ENV_ID, friction_model="burckhardt", surface=surface, theta=1.0, v0=30.0)
    distance = {}
    for name in ("slip_tracking", "peak_seeking"):
        ctl = make_controller(name, env)
        obs, info = env.reset(seed=0)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(ctl.predict(obs)[0])
            done = terminated or truncated
        distance[name] = info["distance"]
    assert distance["peak_seeking"] < fraction * distance["slip_tracking"]
    ideal = _surface_ideal_distance(surface, 30.0)
    assert 1.0 < distance["peak_seeking"] / ideal < bound
    with pytest.raises(ValueError, match="PeakSeeking.scatter out of range"):
        make_controller("peak_seeking", env, scatter=-1.0)


@pytest.mark.parametrize("model, margin", [
    ("lugre_pseudo_static", 0.005),  # peak slip 0.21 at 20 m/s, nearer 0.17 at low speed
    ("parameter_based", 0.012),  # peak slip 0.2125: the fixed target is nearly optimal
])
def test_peak_seeking_under_wheel_speed_noise_stays_near_slip_tracking(model, margin):
    """With 3 % wheel-speed noise (mu_hat filtered with 50 ms) the dither's lock-in keeps
    the slope estimate, and so the target, from wandering: the distance ratio to the ABS
    ideal is within ``margin`` of slip tracking's, without locking."""
    scenario = Scenario("t", model, 1.0, 20.0, 0.03, NOISE_OBSERVER)
    seeking, _ = run_episode("peak_seeking", scenario, seed=0)
    fixed, _ = run_episode("slip_tracking", scenario, seed=0)
    assert seeking["terminated"] and seeking["locked_fraction"] < 0.03
    assert 1.0 < seeking["distance_ratio"] < fixed["distance_ratio"] + margin
