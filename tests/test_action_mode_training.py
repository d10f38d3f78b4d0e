"""A real short PPO run in every action the agent can take (the env's pressure, pressure
rate and valve modes; slip targets and residuals on peak_seeking in front of the
pressure mode, one of them with a privileged critic; residuals on peak_seeking on the
valves): it trains, saves, reloads through its saved interface and brakes a stop of the
env in its mode (a barely trained valve policy may not stop in the time limit)."""

import numpy as np
import pytest

from agents.asymmetric import AsymmetricActorCriticPolicy
from agents.interfaces import interface_from_dict
from agents.pretrained import as_env_policy, load_sb3_model
from train.evaluate import run_episode
from train.scenarios import Scenario
from train.train import train

COMMON = """
  n_envs: 12
  policy: MlpPolicy
  n_steps: 32
  batch_size: 96
  n_epochs: 2
  policy_kwargs: {net_arch: [16, 16]}
"""
SETUPS = {  # name: (YAML lines, scenario action mode, interface type saved)
    "pressure": ("env_kwargs: {action_mode: pressure}", "pressure", None),
    "pressure_rate": ("env_kwargs: {action_mode: pressure_rate}", "pressure_rate", None),
    "valve": ("env_kwargs: {action_mode: valve, actuator: hydraulic}\n"
              "  scale_observations: true\n  obs_history: 2", "valve", "ValveInterface"),
    "slip_target": ("slip_target: [0.02, 0.38]", "pressure", "SlipTargetInterface"),
    "residual": ("residual_rate: 1.0\n  obs_history: 2\n"
                 "  warm_start: {controller: peak_tracking_oracle, steps: 50, epochs: 1}",
                 "pressure", "ResidualInterface"),
    "residual_privileged_critic": ("residual_gain: 4.0\n  privileged_critic: true",
                                   "pressure", "ResidualInterface"),
    "valve_residual": ("env_kwargs: {action_mode: valve, actuator: hydraulic}\n"
                       "  residual_rate: 0.1\n  residual_offset: 0.05\n"
                       "  warm_start: {controller: peak_seeking, steps: 50, epochs: 1}",
                       "valve", "ResidualInterface"),
}


@pytest.mark.parametrize("name", list(SETUPS))
def test_a_short_run_trains_saves_reloads_and_brakes_in_its_action_mode(tmp_path, name):
    lines, mode, kind = SETUPS[name]
    config = tmp_path / "ppo.yml"
    config.write_text(f"QuarterCarBraking-v0:{COMMON}  {lines}\n")
    out = tmp_path / "run"
    final = train("ppo", seed=0, timesteps=2000, out=out, config=config,
                  models=("parameter_based",), checkpoint_freq=10**6, eval_freq=10**6)
    model = load_sb3_model(final)
    assert model.num_timesteps >= 2000
    saved = model.rate_interface
    assert (saved is None) == (kind is None)
    if kind is not None:
        assert type(interface_from_dict(saved)).__name__ == kind
    privileged = "privileged_critic" in lines
    assert isinstance(model.policy, AsymmetricActorCriticPolicy) == privileged
    actuator = "hydraulic" if mode == "valve" else "ideal"
    scenario = Scenario("t", "parameter_based", 1.0, 8.0, actuator=actuator, action_mode=mode)
    row, trace = run_episode(str(final), scenario, seed=0, policy=as_env_policy(model))
    assert row["action_mode"] == mode and np.isfinite(row["stopping_distance_m"])
    assert row["stopping_time_s"] > 0 and np.all(np.diff(trace["v"]) <= 1e-9)
