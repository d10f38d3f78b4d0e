"""Sweeps (python -m train sweep): the sweep file's checks, then real tiny sweeps on Ray,
each command in a fresh interpreter: embedded, with a crashed trial retried and a killed
driver resumed; and two trials at once on a Ray head started here."""

from __future__ import annotations

import csv
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml

from train.__main__ import main
from train.sweep import latest_checkpoint
from train.sweep_config import grid_trials, load_sweep, parse_sweep, trial_hyperparams
from train.sweep_report import sweep_markdown

ROOT = Path(__file__).resolve().parents[1]
# the shipped smoke sweep: two seeds of a tiny PPO on one friction model with pressure
# actions (an untrained policy brakes at about half pressure: the quick suite's stops are
# short), no observation scale, no warm start, no periodic evaluation
SMOKE = ROOT / "train" / "sweeps" / "smoke.yml"
TINY = yaml.safe_load(SMOKE.read_text())


def _write(tmp_path: Path, spec: dict, name: str = "tiny.yml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(spec))
    return path


# ---------------------------------------------------------------- the sweep file

def test_shipped_sweep_files_are_valid():
    for path in sorted((ROOT / "train" / "sweeps").glob("*.yml")):
        spec = load_sweep(path)
        assert spec.n_trials >= 2, path


def test_grid_expands_configs_times_seeds_with_names_and_settings():
    # 80 cars: a whole number in each of the 20 training groups and of the 16 held out
    spec = parse_sweep({"algo": "ppo", "timesteps": 10, "hyperparams": {"n_envs": 80}, "grid": {
        "seed": [0, 1], "held_out": [None, "parameter_based"],
        "hyperparams": {"learning_rate": [1.0e-4, 3.0e-4]}}})
    trials = grid_trials(spec)
    assert spec.n_trials == len(trials) == 8
    assert [t["name"] for t in trials[:3]] == ["c0_s0", "c0_s1", "c1_s0"]
    assert trials[0]["settings"] == "held_out=none, learning_rate=0.0001"
    held = [t for t in trials if t["held_out"] == ["parameter_based"]]
    assert held and all("parameter_based" not in t["models"] for t in held)
    assert {t["hyperparams"]["learning_rate"] for t in trials} == {1.0e-4, 3.0e-4}


@pytest.mark.parametrize("change, match", [
    ({"seeds": [0]}, "tiny.yml: seeds: unknown key"),
    ({"grid": {"seed": [0], "held_out": ["magic"]}},
     "tiny.yml: grid.held_out: unknown friction model 'magic'"),
    ({"grid": {}}, "tiny.yml: grid: empty"),
    ({"grid": {"seed": []}}, "tiny.yml: grid.seed: empty list"),
    ({"grid": {"seed": [0], "hyperparams": {"learning_rate": []}}},
     "grid.hyperparams.learning_rate: empty list"),
    ({"grid": {"seed": [0], "hyperparams": {"learning_rat": [1.0e-4]}}},
     "tiny.yml: grid.hyperparams.learning_rat: unknown key of a PPO entry; valid: ["),
    ({"grid": {"seed": [0], "hyperparams": {"interface": [None, {"kind": "rate"}]}}},
     "tiny.yml: grid.hyperparams.interface.max_step: missing with kind rate"),
    ({"hyperparams": {**TINY["hyperparams"], "interface": {"kind": "residual", "rate": 0.1}},
      "grid": {"seed": [0], "hyperparams": {"interface.rate": [0.1, -1.0]}}},
     "tiny.yml: grid.hyperparams.interface.rate: must be > 0, got -1.0"),
    ({"grid": {"seed": [0], "hyperparams": {"interface.rate": [0.1]}}},
     "tiny.yml: grid.hyperparams.interface.kind: missing; give one of ['direct'"),
    ({"hyperparams": {"residual_rate": 0.1}}, "tiny.yml: hyperparams.residual_rate: unknown "
     "key; residual actions are interface: {kind: residual, rate: ...}"),
    ({"grid": {"seed": [0], "hyperparams": {"warm_start": [{}]}}},
     "tiny.yml: c0: warm_start: needs an interface: the expert acts through it"),
    ({"grid": {"seed": [0], "env_kwargs": {"thetta": [1.0]}}},
     "grid.env_kwargs: unknown config key(s) ['thetta']"),
    ({"hyperparams": {"learning_rate": "1e-4"}}, "tiny.yml: hyperparams.learning_rate: must "
     "be float | lin_X, got '1e-4' (YAML reads 1e-4 as text; write 1.0e-4)"),
    ({"suite": "tiny"}, "tiny.yml: suite: unknown suite 'tiny'"),
    ({"search": "optuna", "num_samples": 2, "space": {"hyperparams": {
        "gamma": {"lognormal": [0.9, 0.99]}}}},
     "space.hyperparams.gamma: unknown distribution 'lognormal'"),
    ({"search": "optuna", "num_samples": 2, "space": {"hyperparams": {
        "n_epochs": {"uniform": [5, 20]}}}},
     "tiny.yml: space.hyperparams.n_epochs: must be int, got 5.0"),
    ({"search": "optuna", "num_samples": 2, "space": {"hyperparams": {
        "interface.history": {"choice": [1, 0]}}}},
     "tiny.yml: space.hyperparams.interface.kind: missing"),
])
def test_bad_sweep_file_is_one_line_naming_the_key_before_anything_starts(
        tmp_path, capsys, change, match):
    config = _write(tmp_path, {**TINY, **change})
    out = tmp_path / "out"
    assert main(["sweep", "--config", str(config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_grid_interfaces_whole_or_by_sub_key_reach_the_trial_s_entry():
    rate = {"kind": "rate", "max_step": 0.05}
    sweep = {"algo": "ppo", "timesteps": 10, "hyperparams": {"interface": None}, "grid": {
        "seed": [0], "hyperparams": {"interface": [rate], "warm_start": [{"steps": 10}]}}}
    # the warm start needs the interface that another grid key gives
    entry = trial_hyperparams(grid_trials(parse_sweep(sweep))[0])
    assert (entry["interface"], entry["warm_start"]) == (rate, {"steps": 10})
    sweep["grid"]["hyperparams"]["interface"] = [rate, None]
    with pytest.raises(ValueError, match=r"^sweep file: c1 \(interface=None\): warm_start: "
                                         r"needs an interface"):
        parse_sweep(sweep)
    spec = parse_sweep({"algo": "ppo", "timesteps": 10, "grid": {"seed": [0], "hyperparams": {
        "interface.rate": [0.05, 0.2]}}})
    trials = grid_trials(spec)
    assert [t["settings"] for t in trials] == ["interface.rate=0.05", "interface.rate=0.2"]
    interface = trial_hyperparams(trials[1])["interface"]
    assert interface == {"kind": "residual", "rate": 0.2, "offset": 0.05,
                         "scale_observations": True, "history": 3}


def test_sweep_markdown_gives_mean_std_and_each_seed():
    base = {"config": "c0", "settings": "(base)", "algo": "ppo", "status": "finished"}
    records = [{**base, "seed": 0, "distance_ratio": 1.1, "wall_s": 10.0},
               {**base, "seed": 1, "distance_ratio": 1.3, "wall_s": 12.0},
               {**base, "config": "c1", "seed": 0, "status": "failed"}]
    text = sweep_markdown(records, "header")
    assert "| c0 | (base) | PPO | 0, 1 | 1.200 ± 0.141 | 1.100, 1.300 | 10, 12 | - |" in text
    assert "| c1 | (base) | PPO | - | - | - | - | 0 |" in text


def test_importing_the_packages_and_the_sweep_modules_never_imports_ray():
    code = ("import sys, envs, train, train.sweep, train.study, train.__main__; "
            "assert 'ray' not in sys.modules, 'ray imported'")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=tempfile.gettempdir())


# ---------------------------------------------------------------- real sweeps on Ray

def _env(home: Path, token: str | None = None) -> dict:
    env = {**os.environ, "HOME": str(home)}
    env.pop("RAY_ADDRESS", None)
    if token is not None:
        env["RAY_AUTH_TOKEN"] = token
    return env


def _sweep(args: list[str], env: dict, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "train", "sweep", *args], env=env,
                          capture_output=True, text=True, timeout=timeout,
                          cwd=tempfile.gettempdir())


def _progress_lines(stderr: str) -> list[str]:
    return [ln.strip() for ln in stderr.replace("\r", "\n").splitlines()
            if re.match(r"\s*\[\s*[\d.]+ s\]", ln)]


def _check_sweep_folder(out: Path, seeds=(0, 1)) -> list[dict]:
    with open(out / "sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["trial"] for r in rows] == [f"c0_s{s}" for s in seeds]
    assert all(r["status"] == "finished" and float(r["distance_ratio"]) > 0.9 for r in rows)
    assert all(float(r["wall_s"]) > 0 for r in rows)
    md = (out / "sweep.md").read_text()
    ratios = ", ".join(f"{float(r['distance_ratio']):.3f}" for r in rows)
    assert "| c0 | (base) | PPO | 0, 1 | " in md and ratios in md
    for s in seeds:
        run = out / "runs" / f"c0_s{s}"
        for name in ("run.json", "timing.json", "final_model.zip", "validation/results.csv",
                     "validation/summary.md"):
            assert (run / name).is_file(), run / name
        assert (run / "tb").is_dir() and latest_checkpoint(run) is not None
        assert json.loads((run / "run.json").read_text())["seed"] == s
    return rows


def _kill_worker_once_checkpointed(out: Path, name: str, timeout: float = 400) -> bool:
    """SIGKILL the Ray worker running trial ``name`` once its run has a checkpoint and has
    not finished; False if the trial finished first."""
    log, record = out / "trials" / f"{name}.log", out / "trials" / f"{name}.json"
    end = time.monotonic() + timeout
    while time.monotonic() < end and not record.exists():
        if log.exists() and latest_checkpoint(out / "runs" / name) is not None:
            pid = int(re.search(r"pid (\d+)", log.read_text()).group(1))
            cmdline = Path(f"/proc/{pid}/cmdline")
            if record.exists() or not cmdline.exists() or b"ray::" not in cmdline.read_bytes():
                return False
            os.kill(pid, signal.SIGKILL)
            return True
        time.sleep(0.05)
    return False


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGKILL what is left of a process group this test started (Ray's processes)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _wait_for(path: Path, proc: subprocess.Popen, timeout: float = 400) -> None:
    end = time.monotonic() + timeout
    while not path.exists() and proc.poll() is None and time.monotonic() < end:
        time.sleep(0.05)
    assert path.exists(), f"{path.name} did not appear"


@pytest.mark.slow
def test_embedded_sweep_retries_a_crash_and_resumes_after_its_driver_is_killed(tmp_path):
    """One trial at a time: the first trial's worker is killed mid-run (retried from its
    checkpoint), the driver is killed once that trial has finished, and --resume runs
    the second trial only."""
    config, out, home = SMOKE, tmp_path / "sweep", tmp_path / "home"
    home.mkdir()
    driver = subprocess.Popen([sys.executable, "-m", "train", "sweep", "--config",
                               str(config), "--out", str(out), "--max-concurrent", "1"],
                              env=_env(home), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True, cwd=tempfile.gettempdir(), start_new_session=True)
    try:
        killed = _kill_worker_once_checkpointed(out, "c0_s0")
        _wait_for(out / "trials" / "c0_s0.json", driver)
        driver.kill()
        stderr = driver.communicate(timeout=30)[1]
    finally:
        time.sleep(1)
        _stop_group(driver)
    print(stderr.replace("\r", "\n"))
    assert killed, "the first trial finished before its worker could be killed"
    lines = _progress_lines(stderr)
    assert any("Ray started on this machine in" in ln for ln in lines)
    assert any("c0_s0 crashed" in ln and "retry 1 of 1" in ln for ln in lines), lines
    assert (out / "trials" / "c0_s0.log").read_text().count("=== ") == 2
    how = json.loads((out / "trials" / "c0_s0.json").read_text())["how"]
    assert how.startswith("resumed from runs/c0_s0/checkpoints/") or \
        how == "training had finished", how
    assert not (out / "trials" / "c0_s1.json").exists()
    final = out / "runs" / "c0_s0" / "final_model.zip"
    stamp = final.stat().st_mtime_ns

    result = _sweep(["--out", str(out), "--resume"], _env(home))
    print(result.stderr.replace("\r", "\n"))
    assert result.returncode == 0, result.stderr
    lines = _progress_lines(result.stderr)
    assert any("c0_s1 finished" in ln for ln in lines)
    assert not any("c0_s0 finished (" in ln for ln in lines)
    assert (out / "trials" / "c0_s0.log").read_text().count("=== ") == 2
    assert final.stat().st_mtime_ns == stamp
    _check_sweep_folder(out)
    assert "| c0 | (base) | PPO | 0, 1 |" in result.stdout
    # nothing outside --out: the home folder stays empty, the socket link is gone
    assert not any(home.iterdir())
    target = str((out / "ray" / "tmp").resolve())
    assert not [p for p in Path(tempfile.gettempdir()).glob("abs-ray-*")
                if os.readlink(p) == target]
    assert (out / "ray" / "tune").is_dir() and (out / "ray" / "tmp").is_dir()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# docs/cluster.md's recipe as this machine runs it (tests/test_cluster.py checks the two
# agree): the cluster's token (here in RAY_AUTH_TOKEN), `ray start` with the recipe's head
# options and this machine's own (a port that is free, the loopback address, two CPUs,
# Ray's files in a short folder, no dashboard), the sweep with --address auto, and the
# head stopped at the end
HEAD_OPTIONS = ["--head", "--port={port}"]
HERE_OPTIONS = ["--block", "--node-ip-address=127.0.0.1", "--num-cpus=2", "--temp-dir={temp}",
                "--include-dashboard=false", "--disable-usage-stats"]
SWEEP_ADDRESS = "auto"


@pytest.mark.slow
def test_sweep_joins_a_ray_head_started_here(tmp_path):
    token, port = secrets.token_hex(32), _free_port()
    short = tempfile.mkdtemp(prefix="rayh-")  # short: Ray's socket paths
    temp = os.path.join(short, "ray")  # RAY_TMPDIR/ray: where --address auto looks
    home = tmp_path / "home"
    home.mkdir()
    env = {**_env(home, token), "RAY_TMPDIR": short}
    options = [o.format(port=port, temp=temp) for o in HEAD_OPTIONS + HERE_OPTIONS]
    head = subprocess.Popen(
        # Ray's command line on this interpreter: the head's workers run the tested code
        [sys.executable, "-m", "ray.scripts.scripts", "start", *options],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        start_new_session=True, cwd=tempfile.gettempdir())
    try:
        config, out = SMOKE, tmp_path / "sweep"
        for _ in range(60):  # the head answers once its address file is written
            if Path(temp, "ray_current_cluster").exists():
                break
            time.sleep(0.5)
        result = _sweep(["--config", str(config), "--out", str(out), "--address",
                         SWEEP_ADDRESS], env)
        print(result.stderr.replace("\r", "\n"))
        assert result.returncode == 0, result.stderr
        assert any(f"joined the cluster at {SWEEP_ADDRESS}" in ln and "1 node, 2 CPUs" in ln
                   for ln in _progress_lines(result.stderr))
        _check_sweep_folder(out)
        assert not (out / "ray" / "tmp").exists()  # the cluster keeps its own session files
        first, second = (json.loads((out / "trials" / f"c0_s{s}.json").read_text())
                         for s in (0, 1))
        assert first["started"] < second["ended"] and second["started"] < first["ended"]
    finally:
        head.send_signal(signal.SIGTERM)
        try:
            head.wait(timeout=30)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(head.pid, signal.SIGKILL)  # anything of the head's left over
        except ProcessLookupError:
            pass
        shutil.rmtree(short, ignore_errors=True)
