"""The agent-interface protocol (agents.inputs, agents.adapters, agents.interfaces): the
shipped policies against an independent reference of their interface, format-1 and
format-2 records giving the same policy, round trips, one-line errors for unknown kinds,
versions and retired interfaces, the registry and a plug-in adapter."""

import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import envs
from agents import make_sb3_vec_env
from agents.adapters import (
    ADAPTERS,
    Adapter,
    DirectAdapter,
    RateAdapter,
    ResidualAdapter,
    adapter_class,
    register_adapter,
)
from agents.controllers import PeakSeeking, make_controller
from agents.inputs import Inputs, ObservationScale
from agents.interface_vec_env import InterfaceVecEnv
from agents.interfaces import AgentInterface, interface_from_dict, saved_interface
from agents.policy import LearnedPolicy
from agents.pretrained import POLICIES_DIR, load_pretrained, load_sb3_model, pretrained_card
from envs.actions import box_action, valve_action
from envs.config import resolve_config
from train.train import agent_interface

SHIPPED = ("ppo", "ppo_valve")
VALVES = {"action_mode": "valve", "actuator": "hydraulic"}
SCALE = ObservationScale([0.4, 0.4, 0.4, 0.2, 0.1], [0.2, 0.3, 0.2, 0.05, 0.05])


def _observations(steps: int = 300, rows: int = 6, seed: int = 0):
    """Fixed observations in the env's ranges and the rows that begin a stop at each."""
    rng = np.random.default_rng(seed)
    obs = rng.uniform(0.0, 1.0, (steps, rows, 5)).astype(np.float32)
    obs[..., 3] *= 0.4  # the slip estimate
    starts = rng.uniform(size=(steps, rows)) < 0.03
    starts[0] = True
    return obs, starts


def _reference(model, record: dict, observations, starts) -> np.ndarray:
    """The actions of a format-1 residual record's policy, built from its description
    alone: the scaled observation, newest first, and its last ``history - 1`` changes,
    restarted at a stop's start; the seeker's target ``(target - 0.2)/0.1`` and climb;
    the network's ``u`` (``a - 1`` on the valves) nudging the target by ``rate*dt*u`` and
    offsetting the tracked one by ``offset*u``."""
    scale = ObservationScale(**record["obs_scale"])
    history, rate, offset = record["history"], record["residual_rate"], record["residual_offset"]
    p_max, dt, steps = record["p_max"], record["control_dt"], record["valve_steps"]
    seeker = PeakSeeking(resolve_config({"p_max": p_max, "control_dt": dt,
                                         "lock_slip": record["lock_slip"]}))
    frames, out = None, []
    for obs, start in zip(observations, starts, strict=True):
        x = scale(obs)
        frames = [x] * history if frames is None else frames[1:] + [x]  # oldest first
        frames = [np.where(start[:, None], x, f) for f in frames]
        newest = frames[::-1]
        stacked = [newest[0]] + [newest[k] - newest[k + 1] for k in range(history - 1)]
        rows = obs.astype(np.float64)
        seeker.clear(start)
        climb = seeker.observe(rows)
        features = np.column_stack([(seeker.target - 0.2) / 0.1, climb]).astype(np.float32)
        action, _ = model.predict(np.concatenate([*stacked, features], axis=1),
                                  episode_start=start, deterministic=True)
        u = np.asarray(action, np.float64).reshape(-1)
        u = np.clip(u, -1.0, 1.0) if steps is None else u - 1.0
        pressure = seeker.track(rows, rate * dt * u, offset * u)
        out.append(box_action(pressure, p_max) if steps is None
                   else valve_action(pressure, rows[:, 4] * p_max, *steps))
    return np.array(out)


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_policy_acts_as_an_independent_reference_of_its_interface(name):
    model = load_sb3_model(POLICIES_DIR / f"{name}.zip")
    obs, starts = _observations()
    policy = load_pretrained(name)
    got = np.array([policy.predict(o, episode_start=s)[0]
                    for o, s in zip(obs, starts, strict=True)])
    np.testing.assert_array_equal(got, _reference(model, model.rate_interface, obs, starts))
    assert policy.action_mode == pretrained_card(name)["action_mode"] and policy.has_memory


@pytest.mark.parametrize("name", SHIPPED)
def test_format_1_and_2_records_of_a_shipped_policy_drive_the_same_stops(name):
    """The zip holds the format-1 ``rate_interface``, the card the format-2
    ``agent_interface``: the same record once read, and the same actions on two stops of
    the env the policies are made for."""
    model = load_sb3_model(POLICIES_DIR / f"{name}.zip")
    assert getattr(model, "agent_interface", None) is None  # an older model: format 1
    card = pretrained_card(name)["agent_interface"]
    assert card["version"] == 2 and card["kind"] == "residual"
    assert interface_from_dict(model.rate_interface).to_dict() == card
    assert saved_interface(model) == interface_from_dict(card)
    env = gym.make(envs.ENV_ID, friction_model="lugre_dynamic", theta=1.5, v0=12.0,
                   **(VALVES if name == "ppo_valve" else {}))
    policies = [LearnedPolicy(model, interface_from_dict(record), env)
                for record in (model.rate_interface, card)]
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        done, steps = False, 0
        while not done:
            first, second = (p.predict(obs)[0] for p in policies)
            np.testing.assert_array_equal(first, second)
            obs, _, terminated, truncated, _ = env.step(first)
            done, steps = terminated or truncated, steps + 1
        assert steps > 100


INTERFACES = {
    "direct": AgentInterface(Inputs(SCALE, 2), DirectAdapter("valve")),
    "rate": AgentInterface(Inputs(None, 3), RateAdapter(0.05)),
    "residual": AgentInterface(Inputs(SCALE, 3), ResidualAdapter(0.1, 0.05, 8000.0, 0.005,
                                                                 0.5, (75.0, 150.0))),
}


@pytest.mark.parametrize("kind", list(INTERFACES))
def test_an_interface_record_round_trips_through_json(kind):
    interface = INTERFACES[kind]
    record = json.loads(json.dumps(interface.to_dict()))
    assert set(record) == {"kind", "version", "inputs", "adapter"}
    assert (record["kind"], record["version"]) == (kind, 2)
    again = interface_from_dict(record)
    assert again == interface and again.to_dict() == record
    assert again.adapter is not interface.adapter


@pytest.mark.parametrize("kind, shape, action_space, mode, memory", [
    ("direct", (10,), spaces.Discrete(3), "valve", True),
    ("rate", (15,), spaces.Box(-1.0, 1.0, (1,), np.float32), "pressure", True),
    ("residual", (17,), spaces.Discrete(3), "valve", True),
])
def test_each_kind_s_spaces_mode_and_memory(kind, shape, action_space, mode, memory):
    interface = INTERFACES[kind]
    config = VALVES if mode == "valve" else {}
    env = InterfaceVecEnv(make_sb3_vec_env(2, seed=0, **config), interface)
    assert env.observation_space.shape == shape and env.action_space == action_space
    assert env.reset().shape == (2,) + shape
    policy = LearnedPolicy(None, interface)
    assert (policy.action_mode, policy.has_memory) == (mode, memory)
    plain = AgentInterface(Inputs(), DirectAdapter("pressure"))
    assert not LearnedPolicy(None, plain).has_memory


@pytest.mark.parametrize("record, match", [
    ({"kind": "slip_target", "version": 2, "inputs": {}, "adapter": {}},
     r"unknown interface kind 'slip_target'; valid: \['direct', 'estimate_residual', 'rate', "
     r"'residual'\]"),
    ({"kind": "rate", "version": 3, "inputs": {}, "adapter": {}},
     "agent interface version must be 2, got 3"),
    ({"kind": "rate", "version": "2", "inputs": {}, "adapter": {}},
     "agent interface version must be 2, got '2'"),
    ([0.05], r"an agent interface record is a mapping, got \[0.05\]"),
    ({"obs_scale": None, "history": 3},
     r"format 1\) has residual_rate, valve or max_step; got the keys \['history', "),
])
def test_an_unknown_kind_or_version_is_one_line(record, match):
    with pytest.raises(ValueError, match=match) as err:
        interface_from_dict(record)
    assert "\n" not in str(err.value)


RESIDUAL_1 = {"residual_rate": 0.1, "residual_offset": 0.05, "p_max": 8000.0,
              "control_dt": 0.005, "lock_slip": 0.5, "obs_scale": None, "history": 3,
              "valve_steps": None}


@pytest.mark.parametrize("record, what", [
    ({"slip_target": [0.02, 0.38], "p_max": 8000.0, "control_dt": 0.005, "obs_scale": None,
      "history": 1}, "slip-target actions"),
    ({**RESIDUAL_1, "residual_rate": 0.0, "residual_gain": 4.0}, "residual_gain"),
    ({**RESIDUAL_1, "residual_penalty": 1e-4}, "residual_penalty"),
    ({**RESIDUAL_1, "residual_gain": 4.0, "privileged_critic": True}, "privileged_critic"),
])
def test_a_retired_interface_names_the_commit_that_has_it(record, what):
    with pytest.raises(ValueError, match=f"^the agent interface of .*{what}.* was retired; "
                                         "it is in commit 519511c of the project$"):
        interface_from_dict(record)


def test_format_1_records_of_every_kept_kind_load():
    residual = interface_from_dict({**RESIDUAL_1, "residual_penalty": 0.0, "residual_gain": 1.0,
                                    "privileged_critic": False})
    assert residual.adapter == ResidualAdapter(0.1, 0.05, 8000.0, 0.005, 0.5)
    valve = interface_from_dict({"valve": True, "obs_scale": SCALE.to_dict(), "history": 2})
    assert valve == INTERFACES["direct"]
    rate = interface_from_dict({"max_step": 0.05, "obs_scale": None, "history": 3})
    assert rate == INTERFACES["rate"]


def test_the_registry_holds_the_four_kinds_and_refuses_a_clash():
    assert {k: c.__name__ for k, c in ADAPTERS.items()} == {
        "direct": "DirectAdapter", "rate": "RateAdapter", "residual": "ResidualAdapter",
        "estimate_residual": "EstimateResidualAdapter"}
    assert register_adapter(RateAdapter) is RateAdapter  # the same class again: no change

    class OtherRate(RateAdapter):
        pass

    with pytest.raises(ValueError, match="kind 'rate' is taken by RateAdapter"):
        register_adapter(OtherRate)
    with pytest.raises(ValueError, match="takes an Adapter subclass"):
        register_adapter(dict)

    class Nameless(Adapter):
        pass

    with pytest.raises(ValueError, match="Nameless.kind must be a non-empty string"):
        register_adapter(Nameless)
    assert set(ADAPTERS) == {"direct", "rate", "residual", "estimate_residual"}


class CappedPressure(Adapter):
    """A plug-in example: the env's pressure action, at most ``cap``."""

    kind = "capped_pressure"

    def __init__(self, cap: float) -> None:
        self.cap = float(cap)

    @property
    def action_space(self):
        return spaces.Box(-1.0, 1.0, (1,), np.float32)

    def to_env(self, obs, action):
        return np.minimum(np.asarray(action, np.float32).reshape(-1, 1), np.float32(self.cap))

    def to_dict(self):
        return {"cap": self.cap}

    @classmethod
    def from_dict(cls, data):
        return cls(data["cap"])

    @classmethod
    def from_config(cls, keys, config):
        return cls(keys["cap"])


@pytest.fixture
def plug_in():
    register_adapter(CappedPressure)
    yield CappedPressure
    ADAPTERS.pop(CappedPressure.kind)


def test_a_plug_in_adapter_trains_saves_and_loads_through_the_registry(plug_in):
    """One class and one registration: the hyperparameter keys build it, the training
    VecEnv drives the cars through it (as the plain env driven by the cap), its record
    loads it back, and the learned policy acts through it."""
    groups = [{"friction_model": "parameter_based"}]
    interface = agent_interface({"kind": "capped_pressure", "history": 2, "cap": 0.2},
                                groups, 2, 0)
    assert interface.adapter == CappedPressure(0.2) and interface.inputs.history == 2
    assert interface_from_dict(interface.to_dict()) == interface
    config = {"friction_model": "parameter_based", "theta": 1.0, "v0": (4.0, 7.0)}
    wrapped = InterfaceVecEnv(make_sb3_vec_env(3, seed=0, **config), interface)
    plain = make_sb3_vec_env(3, seed=0, **config)
    wrapped.reset()
    plain.reset()
    actions = np.random.default_rng(2).uniform(-1, 1, (300, 3, 1)).astype(np.float32)
    for a in actions:
        seen, rewards, dones, _ = wrapped.step(a)
        obs, rewards_p, dones_p, _ = plain.step(np.minimum(a, np.float32(0.2)))
        np.testing.assert_array_equal(seen[:, :5], obs)
        np.testing.assert_array_equal(rewards, rewards_p)
        np.testing.assert_array_equal(dones, dones_p)

    class Full:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.ones((np.asarray(observation).shape[0], 1), np.float32), state

    policy = LearnedPolicy(Full(), interface_from_dict(interface.to_dict()))
    action, _ = policy.predict(obs[0], episode_start=np.ones(1, bool))
    assert action.tolist() == [np.float32(0.2)]


@pytest.mark.parametrize("valves", [False, True])
def test_an_estimate_residual_of_zero_is_peak_estimate_tracking(valves):
    """``u = 0`` (the class 1 on the valves) drives a stop exactly as
    ``peak_estimate_tracking`` does, action for action; the record round-trips."""
    from agents.adapters import EstimateResidualAdapter

    modes = {"action_mode": "valve", "actuator": "hydraulic"} if valves else {}
    config = dict(friction_model="burckhardt", surface="wet_asphalt", theta=1.0, v0=20.0,
                  peak_estimator="rls", **modes)
    actions = []
    for use_adapter in (True, False):
        env = gym.make("QuarterCarBraking-v0", **config)
        adapter = adapter_class("estimate_residual").from_config(
            {"offset": 0.03}, env.unwrapped.config)
        tracker = make_controller("peak_estimate_tracking", env)
        obs, _ = env.reset(seed=0)
        adapter.reset(np.ones(1, dtype=bool))
        taken = []
        for _ in range(300):
            if use_adapter:
                zero = np.ones((1, 1)) if valves else np.zeros((1, 1))
                action = adapter.to_env(obs[None, :], zero)[0]
            else:
                action, _ = tracker.predict(obs)
            taken.append(np.asarray(action).copy())
            obs, _, terminated, _, _ = env.step(action)
            if terminated:
                break
        actions.append(np.array(taken))
    np.testing.assert_array_equal(actions[0], actions[1])
    assert EstimateResidualAdapter.from_dict(adapter.to_dict()) == adapter


def test_an_estimate_residual_needs_the_estimator():
    with pytest.raises(ValueError, match="'estimate_residual' needs a peak estimator"):
        adapter_class("estimate_residual").from_config({"offset": 0.03},
                                                       resolve_config({}))
