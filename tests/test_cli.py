"""What every command does first (train.cli): a non-empty --out refused before any heavy
import, --overwrite replacing a command's own files only, --out naming a file, a missing
learning stack said in one line; and Ctrl-C during training: a checkpoint, one line, exit
code 130, and the resume it names."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from train.__main__ import main
from train.cli import ACTION_MODE_NAMES, OUTPUTS, SUITE_NAMES, prepare_out

ROOT = Path(__file__).resolve().parents[1]
# one tiny PPO setup on one friction model: pressure actions, no scaling, no warm start
TINY = """
QuarterCarBraking-v0:
  n_envs: 4
  policy: MlpPolicy
  n_steps: 32
  batch_size: 64
  n_epochs: 1
  policy_kwargs: {net_arch: [8]}
"""
# every command that writes an --out, with arguments that would otherwise run it
COMMANDS = {
    "train": ["train", "--algo", "ppo", "--timesteps", "10"],
    "evaluate": ["evaluate", "--policy", "slip_tracking", "--suite", "quick"],
    "demo": ["demo", "--suite", "quick"],
    "paper": ["paper", "--quick"],
    "sweep": ["sweep", "--config", str(ROOT / "train" / "sweeps" / "smoke.yml")],
    "study": ["study", "--runs", "a"],
}
REFUSAL = (r"^error: --out '.*full' is not empty \(notes\.txt\); give --overwrite to replace "
           r"the {} command's files there(, --resume [^,]+)?, or another folder$")


def _fresh(code: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout)


def test_argparse_names_are_the_code_s():
    from envs.actions import ACTION_MODES
    from train.scenarios import SUITES

    assert ACTION_MODE_NAMES == tuple(ACTION_MODES)
    assert set(SUITE_NAMES) == set(SUITES)


def test_every_command_refuses_a_non_empty_out_before_any_heavy_import(tmp_path):
    """In a fresh interpreter each command answers a non-empty --out with one line and
    exit code 2, and has imported neither the env (numba) nor torch nor Ray by then."""
    full = tmp_path / "full"
    full.mkdir()
    (full / "notes.txt").write_text("mine")
    code = (
        "import contextlib, io, json, sys\n"
        "from train.__main__ import main\n"
        f"commands = {json.dumps(COMMANDS)}\n"
        "codes = {}\n"
        "for name, argv in commands.items():\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err):\n"
        f"        codes[name] = main(argv + ['--out', {str(full)!r}]), err.getvalue()\n"
        "heavy = {'numba', 'torch', 'ray', 'stable_baselines3', 'envs'} & set(sys.modules)\n"
        "print(json.dumps({'codes': codes, 'heavy': sorted(heavy)}))\n"
    )
    start = time.perf_counter()
    done = _fresh(code, tmp_path)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert result["heavy"] == []
    for name, (rc, err) in result["codes"].items():
        assert rc == 2, (name, err)
        assert re.match(REFUSAL.format(name), err.strip()) and err.count("\n") == 1, err
    assert [p.name for p in full.iterdir()] == ["notes.txt"]  # nothing written
    assert time.perf_counter() - start < 60


@pytest.mark.parametrize("command", ["study", "ship"])
def test_study_and_ship_are_subcommands_of_python_m_train(command, tmp_path):
    """``python -m train study --help`` and ``python -m train ship --help`` in a fresh
    interpreter, outside the repository."""
    done = subprocess.run([sys.executable, "-m", "train", command, "--help"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"usage: python -m train {command} ")
    assert "--overwrite" in done.stdout


def test_out_naming_a_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "results.csv"
    path.write_text("a,b\n")
    for out in (path, path / "sub"):
        assert main(["evaluate", "--policy", "slip_tracking", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: --out {str(out)!r}") and "is a file, not a folder" in err
        assert err.count("\n") == 1
    assert path.read_text() == "a,b\n"


def test_overwrite_removes_the_command_s_own_files_and_keeps_others(tmp_path, capsys):
    out = tmp_path / "eval"
    (out / "traces").mkdir(parents=True)
    (out / "traces" / "stale_scenario.png").write_bytes(b"old")
    (out / "observer.csv").write_text("old")  # the quick suite writes none: it must go
    (out / "notes.txt").write_text("mine")
    argv = ["evaluate", "--policy", "slip_tracking", "--suite", "quick", "--no-plots",
            "--out", str(out)]
    assert main(argv) == 2
    assert "is not empty" in capsys.readouterr().err
    assert main([*argv, "--overwrite"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [
        "notes.txt", "results.csv", "run.json", "summary.csv", "summary.md"]
    assert (out / "notes.txt").read_text() == "mine"


def test_prepare_out_clears_the_paper_figures_its_run_json_names(tmp_path):
    out = tmp_path / "paper"
    (out / "traces").mkdir(parents=True)
    info = {"scenarios": [{"name": "lugre_dynamic_theta1"}], "args": {"models": ["lugre_dynamic"]}}
    (out / "run.json").write_text(json.dumps(info))
    for name in ("lugre_dynamic_theta1.png", "mu_lugre_dynamic.png", "mine.png"):
        (out / name).write_bytes(b"png")
    prepare_out(out, "paper", overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == ["mine.png"]
    with pytest.raises(ValueError, match="--overwrite and --resume exclude each other"):
        prepare_out(out, "train", overwrite=True, resume=True)
    assert set(OUTPUTS) >= {"train", "evaluate", "demo", "paper", "sweep", "study"}


BLOCKER = """
import runpy, sys

class Hide:  # as if stable-baselines3 were not installed
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "stable_baselines3":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, Hide())
sys.argv = ["train", *sys.argv[1:]]
runpy.run_module("train", run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("argv", [["demo"], ["train", "--algo", "ppo", "--timesteps", "10"],
                                  ["evaluate", "--policy", "slip_tracking"]])
def test_a_missing_learning_stack_is_one_line_naming_the_extra(tmp_path, argv):
    done = subprocess.run([sys.executable, "-c", BLOCKER, *argv, "--out", str(tmp_path / "o")],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        f"error: python -m train {argv[0]} needs stable_baselines3, which is not installed: "
        "pip install \"abs-smo-gym[rl]\""]
    assert not (tmp_path / "o").exists()


def _train_command(out: Path, config: Path, timesteps: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "train", "train", "--algo", "ppo", "--config", str(config),
            "--models", "parameter_based", "--seed", "0", "--timesteps", str(timesteps),
            "--checkpoint-freq", "100000000", "--eval-freq", "100000000", "--out", str(out),
            *extra]


def _interrupt_once_stepping(command: list[str], cwd: Path, timeout: float = 240):
    """Start ``command``, SIGINT it once its training bar has counted steps; its exit
    code and stderr."""
    proc = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    os.set_blocking(proc.stderr.fileno(), False)
    seen, end = b"", time.monotonic() + timeout
    try:
        while time.monotonic() < end and proc.poll() is None:
            seen += proc.stderr.read() or b""
            if re.search(rb"PPO: [^\r\n]*\| *[1-9]\d*/", seen):
                break
            time.sleep(0.05)
        assert proc.poll() is None, seen.decode()[-2000:]
        proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, (seen + (rest or b"")).decode().replace("\r", "\n")


def test_ctrl_c_saves_a_checkpoint_says_how_to_resume_and_the_resume_says_so(tmp_path):
    config = tmp_path / "tiny.yml"
    config.write_text(TINY)
    out = tmp_path / "run"
    code, err = _interrupt_once_stepping(_train_command(out, config, 10**8), tmp_path)
    print(err[-3000:])
    assert code == 130
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith("PPO:")]
    match = re.fullmatch(r"interrupted at step ([\d,]+): saved (\S+); continue with: (.+)",
                         lines[-1])
    assert match, lines[-1]
    assert "Traceback" not in err
    steps = int(match[1].replace(",", ""))
    checkpoint = tmp_path / match[2]
    assert checkpoint == out / "checkpoints" / f"model_{steps}_steps.zip" and steps > 0
    from train.checkpoints import complete_model, latest_checkpoint

    assert complete_model(checkpoint) and latest_checkpoint(out) == checkpoint
    again = match[3].split()
    assert again[:4] == ["python", "-m", "train", "train"]
    assert again[-2:] == ["--resume", str(checkpoint)] and "--overwrite" not in again
    assert "--timesteps" in again and again[again.index("--timesteps") + 1] == str(10**8)

    # the command it names, with a smaller target, and the run folder in place of the zip
    resume = _train_command(out, config, steps + 256, "--resume", str(out))
    done = subprocess.run(resume, cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    said = [ln for ln in done.stderr.replace("\r", "\n").splitlines() if "resumed from" in ln]
    assert len(said) == 1 and said[0].endswith(f"resumed from {checkpoint} at step {steps:,}")
    assert f"newest complete checkpoint, {checkpoint}" in done.stderr
    assert (out / "final_model.zip").is_file()

    # the checkpoint is PPO's: --algo sac (with a SAC file) is one line before anything runs
    sac_config = tmp_path / "tiny_sac.yml"
    sac_config.write_text("QuarterCarBraking-v0:\n  n_envs: 4\n  policy: MlpPolicy\n")
    sac = [w if w != "ppo" else "sac" for w in resume]
    sac[sac.index("--resume") + 1] = str(checkpoint)
    sac[sac.index("--config") + 1] = str(sac_config)
    done = subprocess.run(sac, cwd=tmp_path, capture_output=True, text=True, timeout=240)
    assert done.returncode == 2
    assert done.stderr.splitlines() == [
        f"error: --resume {str(checkpoint)!r} is a PPO model and --algo says sac; give "
        "--algo ppo"]


def test_resume_from_a_folder_without_a_checkpoint_is_one_line(tmp_path, capsys):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    (tmp_path / "run" / "checkpoints" / "model_512_steps.zip").write_bytes(b"torn")
    assert main(["train", "--algo", "ppo", "--timesteps", "10", "--models", "parameter_based",
                 "--out", str(tmp_path / "new"), "--resume", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "is a folder without a complete checkpoint" in err and err.count("\n") == 1


def test_the_latest_complete_checkpoint_skips_torn_ones_and_needs_the_replay_buffer(tmp_path):
    import zipfile

    from train.checkpoints import latest_checkpoint, replay_buffer_path

    folder = tmp_path / "checkpoints"
    folder.mkdir()
    for steps in (100, 200, 300):
        with zipfile.ZipFile(folder / f"model_{steps}_steps.zip", "w") as archive:
            archive.writestr("data", "{}")
            archive.writestr("policy.pth", "")
    (folder / "model_400_steps.zip").write_bytes(b"PK\x05\x06" + bytes(18))  # torn
    assert latest_checkpoint(tmp_path) == folder / "model_300_steps.zip"
    assert latest_checkpoint(tmp_path, replay_buffer=True) is None
    buffer = replay_buffer_path(folder / "model_200_steps.zip")
    assert buffer.name == "model_replay_buffer_200_steps.pkl"
    buffer.write_bytes(b"\x80\x05N.")  # pickle of None
    replay_buffer_path(folder / "model_300_steps.zip").write_bytes(b"\x80\x05")  # torn
    assert latest_checkpoint(tmp_path, replay_buffer=True) == folder / "model_200_steps.zip"


def test_ship_refuses_to_replace_a_shipped_policy_unless_told(tmp_path, capsys):
    from agents.pretrained import POLICIES_DIR
    before = (POLICIES_DIR / "ppo.json").read_bytes()
    assert main(["ship", str(tmp_path / "model.zip"), "--name", "ppo", "--command", "x"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --name 'ppo': the package ships a policy of that name "
                          "already (ppo.zip, ppo.json in ") and err.count("\n") == 1
    assert "give --overwrite to replace it" in err
    assert (POLICIES_DIR / "ppo.json").read_bytes() == before


def test_a_sweep_folder_left_by_a_failed_start_is_reused_and_a_started_one_is_not(tmp_path):
    from train.cli import sweep_unstarted

    out = tmp_path / "sweep"
    (out / "ray" / "tmp").mkdir(parents=True)
    (out / "sweep.yml").write_text("algo: ppo\n")
    (out / "sweep.json").write_text("{}")
    assert sweep_unstarted(out)
    (out / "ray" / "tune").mkdir()
    assert not sweep_unstarted(out)
    with pytest.raises(ValueError, match="is not empty"):
        prepare_out(out, "sweep")
    prepare_out(out, "sweep", overwrite=True)
    assert not any(out.iterdir())
