"""Slip-target actions (agents/slip_target.py): the map to the PI, equality with the
slip-tracking baseline at the default target, the save and reload of the interface, and
a real short training run through the training command."""

import gymnasium as gym
import numpy as np
import pytest
import yaml
from conftest import stopping_distance

import envs  # noqa: F401  (registers the env)
from agents.controllers import make_controller
from agents.interfaces import interface_from_dict
from agents.pretrained import as_env_policy, load_sb3_model
from agents.sb3_vec_env import make_sb3_vec_env
from agents.slip_target import SlipTargetInterface, SlipTargetMap
from train.__main__ import main
from train.train import HYPERPARAMS_DIR

ENV_ID = "QuarterCarBraking-v0"
ROAD = {"friction_model": "parameter_based", "theta": 1.0, "v0": 20.0}


def test_targets_span_the_range_and_zero_is_the_baseline_target():
    slip_map = SlipTargetMap(0.02, 0.38, 8000.0, 0.005)
    np.testing.assert_allclose(slip_map.targets([-1.0, 0.0, 1.0, 3.0, -7.0]),
                               [0.02, 0.2, 0.38, 0.38, 0.02])
    for low, high in ((0.0, 0.3), (0.3, 0.2), (0.1, 1.0), (float("nan"), 0.3)):
        with pytest.raises(ValueError, match="slip_target must be \\(low, high\\)"):
            SlipTargetMap(low, high, 8000.0, 0.005)


class _Constant:
    """A stand-in network that always outputs ``u``."""

    def __init__(self, u: float) -> None:
        self.u = u

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return np.full((np.asarray(obs).shape[0], 1), self.u, np.float32), state




def test_action_zero_brakes_exactly_as_slip_tracking_and_a_higher_target_differs():
    """The PI of the interface is the baseline's law: ``u = 0`` (target 0.2) reproduces
    ``slip_tracking``'s stop to the bit, twice in a row (the integrator is cleared at
    the new episode); ``u = 1`` (target 0.38) stops elsewhere."""
    env = gym.make(ENV_ID, **ROAD)
    interface = SlipTargetInterface(0.02, 0.38, 8000.0, 0.005)
    policy = interface.policy(_Constant(0.0))
    baseline = stopping_distance(make_controller("slip_tracking", env), env)
    assert stopping_distance(policy, env) == baseline
    assert stopping_distance(policy, env) == baseline
    higher = stopping_distance(interface.policy(_Constant(1.0)), env)
    assert higher != pytest.approx(baseline, rel=1e-3)


def test_training_wrapper_equals_the_plain_adapter_driven_by_the_pi():
    """The wrapper's cars brake as the plain SB3 adapter under the same PI and targets,
    autoresets included (the PI's memory cleared at each new episode)."""
    n, steps = 3, 700
    config = {**ROAD, "v0": (4.0, 7.0)}
    interface = SlipTargetInterface(0.02, 0.38, 8000.0, 0.005)
    wrapped = interface.wrap(make_sb3_vec_env(n, seed=0, **config))
    plain = make_sb3_vec_env(n, seed=0, **config)
    pi = SlipTargetMap(0.02, 0.38, 8000.0, 0.005)
    wrapped.reset()
    obs = plain.reset()
    starts = np.ones(n, dtype=bool)
    u = np.random.default_rng(3).uniform(-1, 1, (steps, n, 1)).astype(np.float32)
    finished = 0
    for k in range(steps):
        seen, rw, dw, _ = wrapped.step(u[k])
        obs, rp, dp, _ = plain.step(pi(obs, u[k], starts))
        starts = dp
        finished += int(dp.sum())
        np.testing.assert_array_equal(seen, obs)
        np.testing.assert_array_equal(rw, rp)
        np.testing.assert_array_equal(dw, dp)
    assert finished >= 3


def test_interface_round_trip_and_the_rate_interface_still_loads():
    interface = SlipTargetInterface(0.05, 0.35, 7000.0, 0.005, None, 3)
    assert interface_from_dict(interface.to_dict()) == interface
    rate = interface_from_dict({"max_step": 0.05, "obs_scale": None, "history": 3})
    assert type(rate).__name__ == "RateInterface" and rate.max_step == 0.05


def test_a_short_slip_target_training_run_saves_reloads_and_evaluates(tmp_path):
    """``slip_target: [low, high]`` in the hyperparameters trains on slip-target actions;
    the saved model carries its interface and brakes the plain env through the PI."""
    base = yaml.safe_load((HYPERPARAMS_DIR / "experiments" / "ppo_rate.yml").read_text())
    entry = dict(base["QuarterCarBraking-v0"])
    entry.pop("max_pressure_step")
    entry.pop("warm_start")
    entry.update(slip_target=[0.02, 0.38], n_envs=12, n_steps=64, batch_size=384)
    config = tmp_path / "ppo.yml"
    config.write_text(yaml.safe_dump({"QuarterCarBraking-v0": entry}))
    out = tmp_path / "run"
    main(["train", "--algo", "ppo", "--seed", "0", "--timesteps", "1000", "--config",
          str(config), "--models", "parameter_based", "--out", str(out)])
    model = load_sb3_model(out / "final_model.zip")
    assert model.rate_interface["slip_target"] == [0.02, 0.38]
    policy = as_env_policy(model)
    env = gym.make(ENV_ID, **ROAD)
    distance = stopping_distance(policy, env)
    full = stopping_distance(make_controller("full_pressure", env), env)
    assert distance < full  # the PI keeps the wheel turning: shorter than a locked stop


@pytest.mark.parametrize("drop, match", [
    ((), "max_pressure_step and slip_target exclude each other"),
    (("max_pressure_step",), "warm_start needs PPO with rate actions"),
])
def test_slip_target_excludes_rate_actions_and_the_warm_start(tmp_path, capsys, drop, match):
    base = yaml.safe_load((HYPERPARAMS_DIR / "experiments" / "ppo_rate.yml").read_text())
    entry = dict(base["QuarterCarBraking-v0"], slip_target=[0.02, 0.38], n_envs=12)
    for key in drop:
        entry.pop(key)
    config = tmp_path / "ppo.yml"
    config.write_text(yaml.safe_dump({"QuarterCarBraking-v0": entry}))
    assert main(["train", "--algo", "ppo", "--timesteps", "1000", "--config", str(config),
                 "--models", "parameter_based", "--out", str(tmp_path / "run")]) == 2
    assert match in capsys.readouterr().err
