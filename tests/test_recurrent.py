"""RecurrentPPO (sb3-contrib) behind the residual interface: a real short run that trains,
saves, reloads and brakes, the LSTM's memory carried through an episode by the evaluation,
and the file told apart from PPO's."""

import sys

import numpy as np
import pytest

from agents.policy import LearnedPolicy
from agents.pretrained import as_env_policy, load_sb3_model, sb3_algorithm, sb3_class
from train.evaluate import run_episode
from train.scenarios import Scenario
from train.spec import load_spec
from train.train import train

pytest.importorskip("sb3_contrib")

TINY = """
QuarterCarBraking-v0:
  n_envs: 12
  policy: MlpLstmPolicy
  interface: {kind: residual, rate: 0.1, offset: 0.05, scale_observations: true, history: 2}
  n_steps: 32
  batch_size: 96
  n_epochs: 2
  policy_kwargs: {net_arch: [16, 16], lstm_hidden_size: 8, enable_critic_lstm: false,
                  log_std_init: -1.5}
"""
SCENARIO = Scenario("t", "lugre_pseudo_static", 1.0, 10.0)


def _rollout(policy, carry: bool) -> float:
    """The stopping distance of SCENARIO's stop [m], the LSTM state carried from step to
    step or started afresh at every step."""
    import gymnasium as gym

    import envs

    env = gym.make(envs.ENV_ID, **SCENARIO.config())
    policy.reset()
    obs, info = env.reset(seed=0)
    state, start, done = None, np.ones(1, dtype=bool), False
    while not done:
        action, new_state = policy.predict(obs, state=state, episode_start=start)
        if carry:
            state, start = new_state, np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info["distance"]


@pytest.fixture(scope="module")
def recurrent_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("recurrent")
    config = folder / "recurrent_ppo.yml"
    config.write_text(TINY)
    return train("recurrent_ppo", seed=0, timesteps=1536, out=folder / "run", config=config,
                 models=("lugre_pseudo_static",), checkpoint_freq=768, eval_freq=768,
                 n_eval_episodes=1)


def test_a_short_recurrent_run_trains_saves_reloads_and_brakes(recurrent_run):
    assert sb3_algorithm(recurrent_run) == "RecurrentPPO"
    model = load_sb3_model(recurrent_run)
    assert type(model).__name__ == "RecurrentPPO" and model.num_timesteps >= 1536
    assert sb3_algorithm(next((recurrent_run.parent / "checkpoints").glob("*.zip"))) == \
        "RecurrentPPO"
    policy = as_env_policy(model)
    assert isinstance(policy, LearnedPolicy) and policy.interface.kind == "residual"
    row, trace = run_episode(str(recurrent_run), SCENARIO, seed=0, policy=policy)
    assert row["terminated"] and np.all(np.diff(trace["v"]) <= 1e-9)
    # the evaluation carries the LSTM's memory: it stops as a rollout that carries it,
    # not as one that forgets it at every step
    assert row["stopping_distance_m"] == pytest.approx(_rollout(policy, carry=True), abs=0.05)
    assert abs(_rollout(policy, carry=True) - _rollout(policy, carry=False)) > 1e-6


def test_recurrent_hyperparameters_load_and_a_missing_sb3_contrib_is_said(monkeypatch):
    spec = load_spec("recurrent_ppo")
    assert spec.policy == "MlpLstmPolicy" and spec.interface["rate"] == 0.1
    monkeypatch.setitem(sys.modules, "sb3_contrib", None)  # as if not installed
    with pytest.raises(ValueError, match=r"RecurrentPPO needs sb3-contrib: pip install "
                                         r"\"abs-smo-gym\[recurrent\]\""):
        sb3_class("RecurrentPPO")
    with pytest.raises(ValueError, match=r"unknown algorithm 'A2C'; valid: \['PPO', 'SAC'"):
        sb3_class("A2C")
