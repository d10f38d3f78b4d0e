"""The shipped hyperparameter files: the PPO setups are the shipped policies', every
file's cars split evenly over the training groups with whole minibatches, and an
``n_envs`` that does not split is refused in one line before anything runs. Every key's
checks: tests/test_spec.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from agents.pretrained import POLICIES_DIR
from envs import ENV_ID
from train.__main__ import main
from train.roads import training_groups
from train.spec import HYPERPARAMS_DIR, load_spec
from train.sweep_config import parse_sweep
from train.train import TRAINING_MODELS, check_n_envs

SHIPPED = sorted(HYPERPARAMS_DIR.rglob("*.yml"))
GROUPS = len(training_groups(TRAINING_MODELS, {}))  # the default: five models x four roads


def _entry(path: Path) -> dict:
    return yaml.safe_load(path.read_text())[ENV_ID]


def test_the_default_groups_are_twenty():
    assert GROUPS == 20 == 4 * len(TRAINING_MODELS)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.relative_to(HYPERPARAMS_DIR).as_posix()
                                               for p in SHIPPED])
def test_every_shipped_file_splits_its_cars_evenly_into_whole_minibatches(path):
    entry = _entry(path)
    assert check_n_envs(entry["n_envs"], GROUPS, path.name) == entry["n_envs"]
    if "n_steps" in entry:  # on-policy: SB3 splits n_steps x n_envs into minibatches
        assert entry["n_steps"] * entry["n_envs"] % entry["batch_size"] == 0, path
    text = path.read_text()
    assert "12 groups" not in text and "12 training groups" not in text, path


@pytest.mark.parametrize("name, setup", [("ppo", "ppo.yml"), ("ppo_valve", "ppo_valve.yml")])
def test_the_ppo_setups_are_the_shipped_policies(name, setup):
    """``ppo.yml`` trains what ``agents/policies/ppo.zip`` is, ``ppo_valve.yml`` what
    ``ppo_valve.zip`` is: residual actions on peak_seeking (on the valves) with the card's
    interface and hyperparameters, but for the minibatch: the cards' runs split their
    128 x 40 steps into three minibatches of 1536 and one of 512, the files into four of
    1280."""
    spec = load_spec("ppo", HYPERPARAMS_DIR / setup)
    card = json.loads((POLICIES_DIR / f"{name}.json").read_text())
    interface = card["agent_interface"]
    inputs, adapter = interface["inputs"], interface["adapter"]
    assert spec.interface == {"kind": interface["kind"], "rate": adapter["rate"],
                              "offset": adapter["offset"],
                              "scale_observations": inputs["scale"] is not None,
                              "history": inputs["history"]}
    assert spec.env_kwargs.get("action_mode", "pressure") == card["action_mode"]
    assert {**card["hyperparams"], "batch_size": 1280} == {"policy": spec.policy, **spec.sb3}
    assert spec.n_envs * spec.sb3["n_steps"] == 4 * 1280
    assert card["command"].startswith(f"python -m train train --algo ppo --config "
                                      f"train/hyperparams/{setup} ")


def test_the_rate_action_setup_warm_starts_on_slip_tracking():
    spec = load_spec("ppo", HYPERPARAMS_DIR / "ppo_rate.yml")
    assert spec.interface["kind"] == "rate" and spec.interface["max_step"] == 0.05
    assert spec.warm_start["controller"] == "slip_tracking"


def test_check_n_envs_names_the_file_the_count_and_the_nearest_valid_values():
    with pytest.raises(ValueError) as err:
        check_n_envs(48, 20, "ppo.yml")
    assert str(err.value) == ("ppo.yml: n_envs 48 does not split evenly over the 20 training "
                              "groups (friction models x roads); nearest valid: 40 or 60")
    with pytest.raises(ValueError, match="nearest valid: 20$"):
        check_n_envs(12, 20, "x.yml")
    with pytest.raises(ValueError, match="n_envs must be a whole number of cars >= 1"):
        check_n_envs(0, 20, "x.yml")


def test_train_refuses_an_uneven_n_envs_in_one_line_before_anything_runs(tmp_path, capsys):
    config = tmp_path / "cars.yml"
    config.write_text(yaml.safe_dump({ENV_ID: {**_entry(HYPERPARAMS_DIR / "ppo.yml"),
                                               "n_envs": 48}}))
    out = tmp_path / "run"
    assert main(["train", "--algo", "ppo", "--timesteps", "10", "--config", str(config),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {config}: n_envs 48 does not split evenly over the 20 training "
                   "groups (friction models x roads); nearest valid: 40 or 60\n")
    assert not out.exists()


def test_a_sweep_trains_on_train_s_default_models_and_checks_every_configuration_s_cars():
    spec = parse_sweep({"algo": "ppo", "timesteps": 10, "grid": {"seed": [0]}})
    assert spec.models == TRAINING_MODELS
    with pytest.raises(ValueError, match=r"^tiny\.yml: c1 \(held_out=burckhardt\): n_envs 40 "
                                         r"does not split evenly over the 16 training groups"):
        parse_sweep({"algo": "ppo", "timesteps": 10,
                     "grid": {"seed": [0], "held_out": [None, "burckhardt"]}}, "tiny.yml")
