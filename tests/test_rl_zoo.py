"""rl-baselines3-zoo: ``train/hyperparams/zoo/*.yml`` agree with the project's files and
train from zoo's command line in a fresh subprocess. zoo/ppo.yml mirrors the rate-action
setup (ppo_rate.yml): the default PPO setup's residual actions, like
recurrent_ppo.yml's, have no zoo wrapper."""

import subprocess
import sys

import pytest
import yaml

from train.spec import ALGOS, HYPERPARAMS_DIR

ZOO_DIR = HYPERPARAMS_DIR / "zoo"
# the algorithms with a zoo file: recurrent_ppo.yml's residual actions have no zoo wrapper
# (the zoo files' is the rate interface's)
ZOO_ALGOS = tuple(a for a in ALGOS if a != "recurrent_ppo")
# the project's file each zoo file mirrors
MIRRORED = {"ppo": HYPERPARAMS_DIR / "ppo_rate.yml"}
# keys of train/hyperparams/*.yml that only python -m train train reads (train.train)
PROJECT_ONLY = {"interface", "warm_start"}
# keys of the zoo files that the project's files express otherwise (or not at all)
ZOO_ONLY = {"n_timesteps", "vec_env_wrapper", "callback"}
RATE_WRAPPER = "agents.zoo.rate_vec_env"
RATE_CALLBACK = "agents.zoo.SaveAgentInterface"
# the zoo's rate interface has no input scaling nor warm start (the zoo files' header)
LEFT_OUT = {"scale_observations", "warm_start"}


def _tables(algo: str) -> tuple[dict, dict]:
    ours = yaml.safe_load(MIRRORED.get(algo, HYPERPARAMS_DIR / f"{algo}.yml").read_text())
    zoo = yaml.safe_load((ZOO_DIR / f"{algo}.yml").read_text())
    return ours, zoo


@pytest.mark.parametrize("algo", ZOO_ALGOS)
def test_zoo_hyperparameters_agree_with_the_project_files(algo):
    ours, zoo = _tables(algo)
    header = (ZOO_DIR / f"{algo}.yml").read_text().split("\n" + next(iter(zoo)), 1)[0]
    assert set(zoo) == set(ours)
    for env_id, mine in ours.items():
        theirs = zoo[env_id]
        shared = {k: v for k, v in mine.items() if k not in PROJECT_ONLY}
        assert {k: v for k, v in theirs.items() if k not in ZOO_ONLY} == shared, env_id
        # zoo reads n_timesteps with int(); YAML reads "3.0e6" as a string
        assert isinstance(theirs["n_timesteps"], int) and theirs["n_timesteps"] > 0
        interface = mine.get("interface") or {}
        if interface.get("kind") == "rate":
            kwargs = {"max_step": interface["max_step"], "history": interface.get("history", 1)}
            assert theirs["vec_env_wrapper"] == [{RATE_WRAPPER: kwargs}], env_id
            assert theirs["callback"] == RATE_CALLBACK, env_id
        else:
            assert "vec_env_wrapper" not in theirs and "callback" not in theirs, env_id
        for key in LEFT_OUT & {*mine, *(k for k, v in interface.items() if v is True)}:
            assert key in header, f"{algo}: the header must say why {key} is left out"


# the shipped files with smaller sizes, so that a few hundred steps train and evaluate
SMALL = {
    "ppo": ["n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1"],
    "sac": ["n_envs:2", "learning_starts:64", "buffer_size:1000", "batch_size:32"],
    "td3": ["n_envs:2", "learning_starts:64", "buffer_size:1000", "batch_size:32"],
}


def _zoo_train(algo: str, folder, steps: int = 256):
    """``python -m rl_zoo3.train`` on the zoo file, in a fresh subprocess; the saved model."""
    command = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", algo, "--env", "QuarterCarBraking-v0",
        "--gym-packages", "envs", "-conf", str(ZOO_DIR / f"{algo}.yml"), "-n", str(steps),
        "-f", str(folder), "--seed", "0", "--device", "cpu", "--num-threads", "1",
        "--eval-freq", str(steps), "--eval-episodes", "1", "-params", *SMALL[algo],
    ]
    done = subprocess.run(command, cwd=folder, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    run = folder / algo / "QuarterCarBraking-v0_1"  # zoo's run folder: <algo>/<env id>_<n>
    assert (run / "QuarterCarBraking-v0.zip").is_file(), done.stdout[-3000:]
    assert (run / "best_model.zip").is_file(), done.stdout[-3000:]
    return run / "QuarterCarBraking-v0.zip"


@pytest.mark.parametrize("algo", [a if a == "ppo" else pytest.param(a, marks=pytest.mark.slow)
                                  for a in ZOO_ALGOS])
def test_rl_zoo_trains_from_the_zoo_file(algo, tmp_path):
    pytest.importorskip("rl_zoo3")
    import stable_baselines3 as sb3

    from train.evaluate import run_episode
    from train.scenarios import Scenario

    path = _zoo_train(algo, tmp_path)
    model = getattr(sb3, algo.upper()).load(path, device="cpu")
    assert model.num_timesteps >= 256
    interface = _tables(algo)[0]["QuarterCarBraking-v0"].get("interface") or {}
    if interface.get("kind") == "rate":
        # the rate interface travels with the model, so the project's evaluation reads it
        history = interface.get("history", 1)
        expected = {"kind": "rate", "version": 2, "inputs": {"scale": None, "history": history},
                    "adapter": {"max_step": interface["max_step"]}}
        assert model.agent_interface == expected
        assert model.observation_space.shape == (5 * history,)
        best = getattr(sb3, algo.upper()).load(path.parent / "best_model.zip", device="cpu")
        assert best.agent_interface == expected
    row, _ = run_episode(str(path), Scenario("t", "parameter_based", 1.0, 10.0), seed=0)
    assert row["terminated"] or row["stopping_time_s"] > 0
