"""The evaluation command: files, columns, determinism, errors."""

import csv
import json
import subprocess
import sys
import zipfile

import pytest

from agents.pretrained import POLICIES_DIR
from train.__main__ import main
from train.evaluate import RESULT_COLUMNS, load_policy


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_evaluate_writes_the_files_and_is_deterministic(tmp_path, capsys):
    args = ["evaluate", "--policy", "slip_tracking", "rule_based", "--suite", "quick"]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    out = capsys.readouterr().out
    assert "| policy | friction_model |" in out
    assert "| friction_model | rule_based | slip_tracking |" in out  # side by side
    a = tmp_path / "a"
    for name in ("results.csv", "summary.csv", "summary.md", "distance_ratio.png",
                 "run.json", "traces/parameter_based_noise3_v15.png"):
        assert (a / name).exists(), name
    rows = _rows(a / "results.csv")
    assert len(rows) == 6 and list(rows[0]) == list(RESULT_COLUMNS)
    for required in ("scenario", "policy", "friction_model", "theta", "v0",
                     "stopping_distance_m", "ideal_distance_m", "locked_fraction",
                     "mu_hat_rmse", "v_hat_rmse"):
        assert required in rows[0]
    for r in rows:
        assert float(r["distance_ratio"]) > 1.0
        assert float(r["stopping_distance_m"]) == pytest.approx(
            float(r["distance_ratio"]) * float(r["ideal_distance_m"]))
    assert main(args + ["--out", str(tmp_path / "b"), "--no-plots"]) == 0
    assert _rows(tmp_path / "b" / "results.csv") == rows


def test_bad_policy_gives_a_clear_error_and_exit_code(tmp_path, capsys):
    assert main(["evaluate", "--policy", "nonsense", "--suite", "quick", "--out",
                 str(tmp_path)]) == 2
    assert "neither a controller" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["evaluate", "--policy", "slip_tracking", "--suite", "huge", "--out",
              str(tmp_path)])
    assert main(["evaluate", "--policy", "pretrained:ppo", "--suite", "quick", "--out",
                 str(tmp_path / "t"), "--torch-threads", "0"]) == 2
    assert "--torch-threads must be >= 1, got 0" in capsys.readouterr().err


def _zip(path, members):
    with zipfile.ZipFile(path, "w") as archive:
        for name, text in members.items():
            archive.writestr(name, text)
    return path


def test_a_corrupt_zip_is_one_line_saying_what_it_is(tmp_path):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(bytes(range(256)) * 8)
    done = subprocess.run(
        [sys.executable, "-m", "train", "evaluate", "--policy", str(junk), "--suite", "quick",
         "--out", str(tmp_path / "out")], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == [
        f"error: {str(junk)!r} is not a zip archive; expected a PPO, SAC, TD3 or RecurrentPPO "
        "(sb3-contrib) model saved by stable-baselines3 (model.save)"]
    assert not (tmp_path / "out").exists()  # refused before anything is written


def test_foreign_and_broken_zips_say_what_they_are(tmp_path):
    data = json.loads(zipfile.ZipFile(POLICIES_DIR / "ppo.zip").read("data"))
    on_policy = {k: v for k, v in data.items() if k not in ("clip_range", "n_steps")}
    cases = {
        "foreign": ({"notes.txt": "hi"}, "a zip archive without stable-baselines3's data "
                    "and policy.pth (it holds notes.txt)"),
        "text": ({"data": "{not json", "policy.pth": ""}, "a zip archive whose 'data' is "
                 "not stable-baselines3's JSON"),
        "a2c": ({"data": json.dumps(on_policy), "policy.pth": ""}, "a stable-baselines3 "
                "model of another algorithm (policy class ActorCriticPolicy)"),
        "broken": ({"data": json.dumps(data), "policy.pth": "garbage"},
                   "a PPO model that stable-baselines3 cannot load: "),
    }
    for name, (members, what) in cases.items():
        path = _zip(tmp_path / f"{name}.zip", members)
        with pytest.raises(ValueError) as err:
            load_policy(str(path), None)
        message = str(err.value)
        assert message.startswith(f"{str(path)!r} is {what}"), message
        assert "\n" not in message and message.count(str(path)) == 1


def test_action_mode_runs_the_suite_on_the_valves(tmp_path):
    """``--action-mode valve`` puts every scenario on the valves and the hydraulic
    modulator; each row is the episode a user gets from that env config and seed."""
    import gymnasium as gym
    from conftest import stopping_distance

    import envs
    from agents.controllers import make_controller
    from train.evaluate import in_action_mode
    from train.scenarios import Scenario, get_suite

    out = tmp_path / "valve"
    assert main(["evaluate", "--policy", "rule_based", "--suite", "quick", "--out", str(out),
                 "--no-plots", "--action-mode", "valve"]) == 0
    rows = _rows(out / "results.csv")
    assert {(r["action_mode"], r["actuator"]) for r in rows} == {("valve", "hydraulic")}
    scenario = in_action_mode(get_suite("quick"), "valve")[0]
    assert scenario.config()["action_mode"] == "valve"
    env = gym.make(envs.ENV_ID, **scenario.config())
    distance = stopping_distance(make_controller("rule_based", env), env, seed=0)
    assert float(rows[0]["stopping_distance_m"]) == distance
    with pytest.raises(ValueError, match="^Scenario 'x': config key 'action_mode' 'valve' "
                       "needs actuator='hydraulic'"):
        Scenario("x", "parameter_based", 1.0, 20.0, action_mode="valve")
