"""The shipped policy: loads in one call, drives the plain env, beats full
pressure, and its card matches what the suite measures."""

import gymnasium as gym
import numpy as np
import pytest

import envs
from agents import load_pretrained, pretrained_names
from agents.pretrained import pretrained_card
from train.evaluate import in_action_mode, run_episode, unique_labels
from train.scenarios import Scenario, get_suite


def test_the_ppo_policy_is_shipped_with_its_card():
    assert "ppo" in pretrained_names()
    card = pretrained_card("ppo")
    assert card["algo"] == "ppo" and "python -m train train" in card["command"]
    assert set(card["standard_suite"]) >= {"lugre_dynamic", "lugre_pseudo_static",
                                           "parameter_based", "all"}


def test_unknown_name_is_a_clear_error():
    with pytest.raises(ValueError, match="no shipped policy 'sac9'; available:"):
        load_pretrained("sac9")


def test_shipped_policy_drives_single_and_batched_observations():
    policy = load_pretrained("ppo")
    env = gym.make(envs.ENV_ID, friction_model="parameter_based", theta=1.0, v0=20.0)
    obs, _ = env.reset(seed=0)
    policy.reset()
    action, _ = policy.predict(obs, deterministic=True)
    assert action.shape == (1,) and env.action_space.contains(action)
    batch, _ = policy.predict(np.stack([obs, obs]), episode_start=np.ones(2, bool))
    assert batch.shape == (2, 1)
    np.testing.assert_allclose(batch[0], action)


@pytest.mark.parametrize("scenario", get_suite("quick"), ids=lambda s: s.name)
def test_shipped_policy_beats_full_pressure_without_locking(scenario):
    learned, _ = run_episode("pretrained:ppo", scenario, seed=0)
    full, _ = run_episode("full_pressure", scenario, seed=0)
    assert learned["terminated"]
    assert learned["stopping_distance_m"] < full["stopping_distance_m"]
    assert learned["locked_fraction"] < 0.01 < full["locked_fraction"]
    assert learned["distance_ratio"] < 1.1  # within 10 % of the ABS ideal


SLIP_TRACKING_ON_COBBLESTONE = {"pressure": 1.155, "valve": 1.180}  # ratio, per mode


@pytest.mark.parametrize("name", pretrained_names())
def test_every_shipped_policy_beats_slip_tracking_on_a_dry_cobblestone_stop(name):
    """Dry cobblestone (peak slip 0.40) from 20 m/s, where the fixed target 0.2 stops at
    1.155 of the ideal (1.180 on the valves): each shipped policy, in its action mode,
    is at least 3 % shorter than ``slip_tracking`` in the same mode."""
    scenario = Scenario("cobblestone", "burckhardt", 1.0, 20.0, surface="dry_cobblestone")
    learned, _ = run_episode(f"pretrained:{name}", scenario, seed=0)
    mode = pretrained_card(name)["action_mode"]
    assert learned["action_mode"] == mode
    fixed, _ = run_episode("slip_tracking", in_action_mode([scenario], mode)[0], seed=0)
    assert fixed["distance_ratio"] == pytest.approx(SLIP_TRACKING_ON_COBBLESTONE[mode],
                                                    abs=1e-3)
    assert learned["stopping_distance_m"] < 0.97 * fixed["stopping_distance_m"]


def test_the_valve_policy_drives_the_valves_and_beats_rule_based_and_full_pressure():
    """``ppo_valve`` returns valve actions (``Discrete(3)``) and, on the valves of the
    hydraulic modulator, stops every quick scenario shorter than ``rule_based``'s valve
    law and than full pressure."""
    policy = load_pretrained("ppo_valve")
    assert policy.action_mode == "valve" == pretrained_card("ppo_valve")["action_mode"]
    env = gym.make(envs.ENV_ID, action_mode="valve", actuator="hydraulic", v0=20.0)
    obs, _ = env.reset(seed=0)
    policy.reset()
    action, _ = policy.predict(obs, deterministic=True)
    assert env.action_space.contains(int(action))
    for scenario in in_action_mode(get_suite("quick"), "valve"):
        learned, _ = run_episode("pretrained:ppo_valve", scenario, seed=0)
        assert learned["terminated"] and learned["action_mode"] == "valve"
        for baseline in ("rule_based", "full_pressure"):
            row, _ = run_episode(baseline, scenario, seed=0)
            assert learned["stopping_distance_m"] < row["stopping_distance_m"], baseline


def test_card_figures_are_what_the_suite_gives_for_one_scenario():
    """The card's per-scenario distances were measured by the evaluation command: one of
    them is recomputed here (deterministic policy, seeded scenario)."""
    card = pretrained_card("ppo")
    name, expected = next(iter(card["scenario_distance_m"].items()))
    k, scenario = next((k, s) for k, s in enumerate(get_suite("standard")) if s.name == name)
    row, _ = run_episode("pretrained:ppo", scenario, seed=k)
    assert row["stopping_distance_m"] == pytest.approx(expected, rel=1e-6)


def test_labels_tell_shipped_and_saved_models_apart():
    assert unique_labels(["pretrained:ppo", "a/best_model.zip", "b/best_model.zip"]) == [
        "shipped_ppo", "a/best_model", "b/best_model"]


def test_demo_refuses_a_run_of_no_steps(tmp_path):
    """(The pretrained demo's own run and its table: tests/test_readme.py.)"""
    from train.__main__ import main

    assert main(["demo", "--timesteps", "0", "--out", str(tmp_path / "x")]) == 2


@pytest.mark.parametrize("name", ["ppo_peak", "ppo_peak_valve"])
def test_a_peak_policy_names_the_env_it_needs(name):
    """A policy trained on the peak estimator's slots says in one line, made for an env
    without them or given five entries, which env config it needs (its card's
    ``env_kwargs``); with it, it acts."""
    card = pretrained_card(name)
    assert card["env_kwargs"] == {"peak_estimator": "rls"}
    valves = card["action_mode"] == "valve"
    modes = {"action_mode": "valve", "actuator": "hydraulic"} if valves else {}
    plain = gym.make(envs.ENV_ID, v0=15.0, **modes)
    with pytest.raises(ValueError, match=r"trained on the observation .*8 entries.*"
                                         r"peak_estimator='rls'"):
        load_pretrained(name, env=plain)
    obs, _ = plain.reset(seed=0)
    with pytest.raises(ValueError, match=r"got 5 entries: make its env with peak_estimator='rls'"):
        load_pretrained(name).predict(obs, episode_start=[True])
    env = gym.make(envs.ENV_ID, v0=15.0, **modes, **card["env_kwargs"])
    policy = load_pretrained(name, env=env)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert env.action_space.contains(action if card["action_mode"] == "pressure" else int(action))
