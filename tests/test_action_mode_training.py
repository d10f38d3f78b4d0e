"""A real short PPO run in every action the agent can take (the env's pressure, pressure
rate and valve modes, the direct interface on the valves, rate actions and residuals on
peak_seeking in front of the pressure mode, residuals on peak_seeking on the valves): it
trains, saves, reloads through its saved interface and brakes a stop of the env in its
mode (a barely trained valve policy may not stop in the time limit)."""

import numpy as np
import pytest

from agents.interfaces import saved_interface
from agents.policy import LearnedPolicy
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
VALVES = "env_kwargs: {action_mode: valve, actuator: hydraulic}"
SETUPS = {  # name: (YAML lines, scenario action mode, interface kind saved)
    "pressure": ("env_kwargs: {action_mode: pressure}", "pressure", None),
    "pressure_rate": ("env_kwargs: {action_mode: pressure_rate}", "pressure_rate", None),
    "valve": (f"{VALVES}\n  interface: {{kind: direct, scale_observations: true, "
              "history: 2}", "valve", "direct"),
    "rate": ("interface: {kind: rate, max_step: 0.05}\n"
             "  warm_start: {controller: rule_based, steps: 50, epochs: 1}", "pressure", "rate"),
    "residual": ("interface: {kind: residual, rate: 1.0, history: 2}\n"
                 "  warm_start: {controller: peak_tracking_oracle, steps: 50, epochs: 1}",
                 "pressure", "residual"),
    "valve_residual": (f"{VALVES}\n  interface: {{kind: residual, rate: 0.1, offset: 0.05}}\n"
                       "  warm_start: {controller: peak_seeking, steps: 50, epochs: 1}",
                       "valve", "residual"),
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
    interface = saved_interface(model)
    assert (None if interface is None else interface.kind) == kind
    policy = as_env_policy(model)
    assert isinstance(policy, LearnedPolicy) == (kind is not None)
    actuator = "hydraulic" if mode == "valve" else "ideal"
    scenario = Scenario("t", "parameter_based", 1.0, 8.0, actuator=actuator, action_mode=mode)
    row, trace = run_episode(str(final), scenario, seed=0, policy=policy)
    assert row["action_mode"] == mode and np.isfinite(row["stopping_distance_m"])
    assert row["stopping_time_s"] > 0 and np.all(np.diff(trace["v"]) <= 1e-9)
