"""Training command: a real short run, checkpoints, resume, errors."""

import json

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.adapters import RateAdapter
from agents.interfaces import saved_interface
from agents.policy import LearnedPolicy
from agents.pretrained import as_env_policy
from envs.friction import surfaces
from train.__main__ import main
from train.evaluate import run_episode
from train.scenarios import Scenario
from train.spec import load_spec
from train.train import train

TINY = """
QuarterCarBraking-v0:
  n_envs: 20
  policy: MlpPolicy
  env_kwargs: {reward_energy_weight: 1.0}
  interface: {kind: rate, max_step: 0.05, scale_observations: true, history: 2}
  warm_start: {controller: slip_tracking, steps: 50, epochs: 1}
  n_steps: 32
  batch_size: 160
  n_epochs: 2
  learning_rate: lin_3.0e-4
  policy_kwargs: {net_arch: [16, 16]}
"""


@pytest.fixture
def tiny_config(tmp_path):
    path = tmp_path / "tiny.yml"
    path.write_text(TINY)
    return path


def test_shipped_hyperparameters_load():
    for algo in ("ppo", "sac", "td3"):
        spec = load_spec(algo)
        assert spec.policy == "MlpPolicy" and spec.n_envs >= 20  # a car per group


def test_short_training_run_saves_reloads_evaluates_and_resumes(tmp_path, tiny_config):
    out = tmp_path / "run"
    final = train("ppo", seed=0, timesteps=768, out=out, config=tiny_config,
                  checkpoint_freq=384, eval_freq=384, n_eval_episodes=1)
    assert final.exists() and (out / "best" / "best_model.zip").exists()
    assert (out / "tb").is_dir() and json.loads((out / "run.json").read_text())["seed"] == 0
    checkpoints = sorted((out / "checkpoints").glob("model_*_steps.zip"))
    assert checkpoints
    model = PPO.load(final, device="cpu")
    assert model.num_timesteps >= 768
    assert model.learning_rate(0.25) == pytest.approx(0.75e-4)  # lin_3.0e-4, saved
    # the agent interface travels with the model: as_env_policy rebuilds it
    interface = saved_interface(model)
    assert model.agent_interface["kind"] == "rate" and model.agent_interface["version"] == 2
    assert interface.adapter == RateAdapter(0.05) and interface.inputs.history == 2
    assert interface.inputs.scale is not None and model.observation_space.shape == (10,)
    policy = as_env_policy(model)
    assert isinstance(policy, LearnedPolicy) and policy.interface == interface
    warm = json.loads((out / "warm_start.json").read_text())
    # the default models: five, four roads each, a car per group
    assert warm["samples"] == 50 * 20 and warm["actor_mse"] < 1.0
    timing = json.loads((out / "timing.json").read_text())
    assert timing["steps"] >= 768 and timing["steps_per_s"] > 0
    run = json.loads((out / "run.json").read_text())
    assert run["agent_interface"] == model.agent_interface
    assert run["hyperparams"]["learning_rate"] == "lin_3.0e-4"  # as written
    row, _ = run_episode(str(final), Scenario("t", "parameter_based", 1.0, 10.0), seed=0)
    assert row["terminated"] or row["stopping_time_s"] > 0
    # resume from the first checkpoint: the step count continues to the new target
    first = checkpoints[0]
    done_before = PPO.load(first, device="cpu").num_timesteps
    resumed = train("ppo", seed=0, timesteps=done_before + 768, out=tmp_path / "resumed",
                    config=tiny_config, resume=first, checkpoint_freq=10**6,
                    eval_freq=10**6)
    assert PPO.load(resumed, device="cpu").num_timesteps >= done_before + 768
    assert PPO.load(resumed, device="cpu").agent_interface == model.agent_interface
    assert np.isfinite(PPO.load(resumed, device="cpu").policy.parameters().__next__().sum().item())


def test_a_warm_start_the_interface_kind_cannot_give_is_refused_before_anything_runs(
        tmp_path, capsys):
    config = tmp_path / "direct.yml"
    config.write_text(TINY.replace("kind: rate, max_step: 0.05", "kind: direct"))
    argv = ["train", "--algo", "ppo", "--timesteps", "10", "--config", str(config),
            "--models", "parameter_based", "--out", str(tmp_path / "x")]
    assert main(argv) == 2
    assert ("warm_start controller of interface kind 'direct' must be none: kind 'direct' "
            "offers no expert, got 'slip_tracking'") in capsys.readouterr().err
    assert not (tmp_path / "x" / "run.json").exists()


@pytest.mark.parametrize("argv, match", [
    (["--algo", "ppo", "--seed", "0", "--timesteps", "10", "--config", "missing.yml"],
     "does not exist"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "10", "--env-kwargs", "thetta=2"],
     "unknown config key"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "10", "--env-kwargs", "p_max=-1"],
     "'p_max' must be > 0"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "10", "--models", "magic"],
     "unknown friction model"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "10", "--resume", "nope.zip"],
     "does not exist"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "0"], "--timesteps must be >= 1"),
    (["--algo", "ppo", "--seed", "0", "--timesteps", "9", "--torch-threads", "0"],
     "--torch-threads must be >= 1"),
])
def test_bad_arguments_give_a_clear_error_and_exit_code(tmp_path, capsys, argv, match):
    assert main(["train", *argv, "--out", str(tmp_path / "x")]) == 2
    assert match in capsys.readouterr().err


def test_unknown_algorithm_is_rejected(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["train", "--algo", "a2c", "--seed", "0", "--timesteps", "10", "--out",
              str(tmp_path)])
    assert exc.value.code == 2


def test_surface_models_train_on_every_preset_and_their_changes():
    from envs.config import resolve_config
    from envs.friction import surfaces
    from train.roads import training_groups

    groups = training_groups(["burckhardt", "parameter_based"], {"v0": (15.0, 45.0)})
    assert len(groups) == 8
    burckhardt = [resolve_config(g) for g in groups[:4]]
    assert burckhardt[0]["surface"] == tuple(surfaces("burckhardt"))
    assert [c["surface"].names for c in burckhardt[1:3]] == [("dry_asphalt", "snow"),
                                                             ("snow", "dry_asphalt")]
    assert burckhardt[3]["omega_noise"] == 0.03 and burckhardt[3]["observer"].tau_mu == 0.05
    assert all(c["v0"] == (15.0, 45.0) and c["theta"] == 1.0 for c in burckhardt)
    assert resolve_config(groups[4])["theta"] == (1.0, 4.0)  # the seed models' roads


def test_held_out_surfaces_leave_the_draws_and_their_changes_use_the_nearest_kept_preset():
    from train.roads import training_groups

    groups = training_groups(["burckhardt", "parameter_based"], {}, ("dry_cobblestone", "snow"))
    draws = ["dry_asphalt", "wet_asphalt", "dry_concrete", "wet_cobblestone", "ice"]
    assert groups[0]["surface"] == groups[3]["surface"] == draws
    # snow's peak friction at 20 m/s, 0.127, is nearer ice's (0.034) than wet cobblestone's
    # (0.255), the nearest kept presets
    assert groups[1]["surface"] == [(0.0, "dry_asphalt"), (25.0, "ice")]
    assert groups[2]["surface"] == [(0.0, "ice"), (15.0, "dry_asphalt")]
    assert training_groups(["burckhardt"], {})[0]["surface"] == list(surfaces("burckhardt"))


@pytest.mark.parametrize("held, match", [
    (["dry"], "are not presets of the surface models trained on"),
    (["dry_asphalt", "wet_asphalt", "dry_concrete", "dry_cobblestone", "wet_cobblestone",
      "snow", "ice"], "holds out every preset of 'burckhardt'"),
])
def test_bad_held_out_surfaces_give_one_clear_line(tmp_path, capsys, held, match):
    argv = ["train", "--algo", "ppo", "--timesteps", "10", "--models", "burckhardt",
            "--hold-out-surfaces", *held, "--out", str(tmp_path / "x")]
    assert main(argv) == 2
    assert match in capsys.readouterr().err
