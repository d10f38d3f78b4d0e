"""Every documented entry point, run as a user would: in a fresh interpreter each (an
import cycle hides when the test session has already imported everything), from a
folder outside the repository (so only the installed package is importable)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest
from conftest import bar_counts, stamped_messages

ROOT = Path(__file__).resolve().parents[1]
# The user's documentation: the README and the docs pages, every command and code block.
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
DOCS = "\n".join(path.read_text() for path in DOC_FILES)
PACKAGES = ("observer", "envs", "agents", "train")

# Every ``python -m`` command of the documentation (whitespace normalised) and the short form
# the suite runs. ``python -m envs --compile`` runs first, alone: it fills the numba cache
# that the test session and every later command use (each built-in model's kernel compiled
# once). The other short forms then run in two lanes at once (the machine's two cores; the
# lanes take about the same CPU time), each lane in its order, all in one scratch folder:
# later commands of a lane read what earlier ones of it wrote (runs/ppo_s0, logs/), and no
# command reads what the other lane writes. Paths into the repository (the zoo's
# hyperparameter file) are made absolute.
COMPILE = {"python -m envs --compile": "python -m envs --compile"}
DEMO_PRETRAINED = "python -m train demo --pretrained --suite quick --out runs/demo_pretrained"
LANES = (
    {
        "python -m envs": "python -m envs --v0 20",
        "python -m train paper --out DIR": "python -m train paper --out paper --quick",
        "python -m train evaluate --policy slip_tracking slip_tracking_oracle peak_seeking "
        "peak_tracking_oracle rule_based full_pressure --suite standard --out runs/eval":
            "python -m train evaluate --policy slip_tracking slip_tracking_oracle peak_seeking "
            "peak_tracking_oracle rule_based full_pressure --suite quick --out runs/eval",
        "python -m train evaluate --policy slip_tracking slip_tracking_oracle peak_seeking "
        "peak_tracking_oracle rule_based full_pressure --suite surfaces --out runs/eval_surfaces":
            "python -m train evaluate --policy slip_tracking --suite surfaces "
            "--out runs/eval_surfaces --no-plots",
        "python -m train train --algo ppo --seed 0 --timesteps 3000000 --out runs/ppo_s0":
            "python -m train train --algo ppo --seed 0 --timesteps 2000 --out runs/ppo_s0",
        "python -m train train --algo ppo --seed 0 --timesteps 3000000 --models lugre_dynamic "
        "lugre_pseudo_static --out runs/ppo_heldout_pb":
            "python -m train train --algo ppo --seed 0 --timesteps 2000 --models lugre_dynamic "
            "lugre_pseudo_static --out runs/ppo_heldout_pb",
        "python -m train evaluate --policy runs/ppo_s0/final_model.zip slip_tracking --suite "
        "standard --out runs/eval_ppo":
            "python -m train evaluate --policy runs/ppo_s0/final_model.zip slip_tracking "
            "--suite quick --out runs/eval_ppo",
        "python -m train study --runs runs/ppo_s0 runs/ppo_s1 runs/ppo_s2 --out runs/study":
            "python -m train study --runs runs/ppo_s0 runs/ppo_heldout_pb --suite quick "
            "--out runs/study",
        "python -m train evaluate --policy peak_estimate_tracking peak_seeking --suite surfaces "
        "--peak-estimator rls --out runs/eval_peak":
            "python -m train evaluate --policy peak_estimate_tracking --suite quick "
            "--peak-estimator rls --out runs/eval_peak --no-plots",
        "python -m train train --algo ppo --config train/hyperparams/ppo_rate.yml --seed 0 "
        "--timesteps 1500000 --out runs/ppo_rate_s0":
            "python -m train train --algo ppo --config "
            f"{ROOT / 'train/hyperparams/ppo_rate.yml'} --models parameter_based --seed 0 "
            "--timesteps 2000 --out runs/ppo_rate_s0",
    },
    {
        "python -m rl_zoo3.train --algo ppo --env QuarterCarBraking-v0 --gym-packages envs "
        "-conf train/hyperparams/zoo/ppo.yml -f logs":
            "python -m rl_zoo3.train --algo ppo --env QuarterCarBraking-v0 --gym-packages envs "
            f"-conf {ROOT / 'train/hyperparams/zoo/ppo.yml'} -f logs -n 256 --seed 0 --device cpu "
            "--num-threads 1 --eval-freq -1 -params n_envs:2 n_steps:64",
        "python -m train evaluate --policy "
        "logs/ppo/QuarterCarBraking-v0_1/QuarterCarBraking-v0.zip --suite standard "
        "--out runs/eval_zoo":
            "python -m train evaluate --policy "
            "logs/ppo/QuarterCarBraking-v0_1/QuarterCarBraking-v0.zip --suite quick "
            "--out runs/eval_zoo --no-plots",
        "python -m rl_zoo3.enjoy --algo ppo --env QuarterCarBraking-v0 --gym-packages envs -f logs "
        "--no-render":
            "python -m rl_zoo3.enjoy --algo ppo --env QuarterCarBraking-v0 --gym-packages envs "
            "-f logs --no-render -n 300",
        "python -m train train --algo ppo --config train/hyperparams/ppo.yml --seed 0 "
        "--timesteps 1500000 --out runs/ppo_s0":
            f"python -m train train --algo ppo --config {ROOT / 'train/hyperparams/ppo.yml'} "
            "--models parameter_based --seed 0 --timesteps 2000 --out runs/ppo_yml_s0",
        "python -m train train --algo ppo --config train/hyperparams/ppo_valve.yml --seed 0 "
        "--timesteps 1500000 --out runs/ppo_valve_s0":
            "python -m train train --algo ppo --config "
            f"{ROOT / 'train/hyperparams/ppo_valve.yml'} --models parameter_based --seed 0 "
            "--timesteps 2000 --out runs/ppo_valve_s0",
        "python -m train evaluate --policy runs/ppo_valve_s0/final_model.zip rule_based "
        "slip_tracking peak_seeking --suite standard --action-mode valve --out runs/eval_valve":
            "python -m train evaluate --policy runs/ppo_valve_s0/final_model.zip rule_based "
            "--suite quick --action-mode valve --out runs/eval_valve --no-plots",
        "python -m train train --algo recurrent_ppo --seed 0 --timesteps 1500000 "
        "--out runs/recurrent_ppo":
            "python -m train train --algo recurrent_ppo --models parameter_based --seed 0 "
            "--timesteps 1000 --out runs/recurrent_ppo",
        "python -m train peak-estimator --out runs/peak_estimator --seed 0":
            "python -m train peak-estimator --out runs/peak_estimator --seed 0 --stops 4 "
            "--steps 10",
        "python -m train demo --pretrained": DEMO_PRETRAINED,
        "python -m train demo":
            "python -m train demo --timesteps 2000 --suite quick --out runs/demo",
    },
)
# Documented commands not run here: the suite itself, or a command another test runs in a
# fresh interpreter (named beside it).
NOT_RUN = {
    "python -m pytest -q": None,
    "python -m pytest -q -m slow": None,  # the slow runs themselves
    "python -m pytest -q tests/test_observer.py": None,  # a part of the suite itself
    # run as it stands, in a fresh interpreter, by tests/test_sweep.py (the embedded
    # sweep, its retried crash and its resume; a slow test): a minute or two, not twice
    "python -m train sweep --config train/sweeps/smoke.yml --out runs/sweep_smoke": None,
}
SHORT_FORMS = {**NOT_RUN, **COMPILE, **LANES[0], **LANES[1]}


def documented_commands(text: str) -> list[str]:
    """The ``python -m`` commands of a Markdown text: the lines (and ``&&`` parts) of its
    bash blocks and its inline code spans, whitespace normalised, first occurrence only."""
    found = []
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.replace("\\\n", " ").splitlines():
            found += [part for part in line.split("&&") if part.strip().startswith("python -m")]
    found += re.findall(r"`(python -m [^`]+)`", text)
    return list(dict.fromkeys(" ".join(c.split()) for c in found))


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, re.S)


def run_fresh(args: list[str], cwd: Path, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def command_line(command: str) -> list[str]:
    words = shlex.split(command)
    assert words[:2] == ["python", "-m"], command
    return [sys.executable] + words[1:]


def test_every_documented_command_has_a_short_form():
    """A command added to (or dropped from) the README or a docs page must be added to
    (or dropped from) SHORT_FORMS, so that no documented command goes unrun."""
    assert set(documented_commands(DOCS)) == set(SHORT_FORMS)


def run_lane(lane: dict, cwd: Path) -> dict[str, subprocess.CompletedProcess]:
    """Run a lane's short forms in order, each in its own interpreter; each one's process."""
    return {short: run_fresh(command_line(short), cwd, 600) for short in lane.values()}


@pytest.fixture(scope="module")
def documented_runs(tmp_path_factory) -> tuple[Path, dict[str, subprocess.CompletedProcess]]:
    """The short form of every documented command, each in its own interpreter, in one
    scratch folder: the compile first, then the two lanes at once, each in the order of
    its dependencies. The folder and each short form's finished process."""
    folder = tmp_path_factory.mktemp("documented")
    runs = run_lane(COMPILE, folder)
    with ThreadPoolExecutor(len(LANES)) as pool:
        for lane_runs in pool.map(run_lane, LANES, [folder] * len(LANES)):
            runs.update(lane_runs)
    return folder, runs


def test_every_documented_command_runs_in_a_fresh_interpreter(documented_runs):
    """Every short form exits 0 and writes the files the documentation points at."""
    folder, runs = documented_runs
    failures = [f"{short!r} (for {documented!r}): {runs[short].stderr[-2000:]}"
                for documented, short in {**COMPILE, **LANES[0], **LANES[1]}.items()
                if runs[short].returncode != 0]
    assert not failures, "\n".join(failures)
    assert (folder / "runs" / "ppo_s0" / "final_model.zip").is_file()
    assert (folder / "runs" / "study" / "seeds.md").is_file()
    assert (folder / "runs" / "demo" / "evaluation" / "summary.md").is_file()
    assert (folder / "runs" / "eval_surfaces" / "observer.csv").is_file()
    assert (folder / "runs" / "eval_valve" / "summary.md").is_file()
    assert (folder / "paper" / "convergence.md").is_file()


def test_the_demo_s_phases_share_one_clock_with_its_evaluation(documented_runs):
    """The pretrained demo's run above: the table of the shipped policies and the
    baselines on stdout, its figure written, time-stamped phases on stderr from its first
    line to its last, the evaluation's bar counting its stops."""
    folder, runs = documented_runs
    done = runs[DEMO_PRETRAINED]
    assert done.returncode == 0, done.stderr[-2000:]
    assert ("| friction_model | full_pressure | peak_seeking | rule_based | shipped_ppo | "
            "shipped_ppo_peak | shipped_ppo_peak_valve | shipped_ppo_valve | slip_tracking |"
            ) in done.stdout
    assert not stamped_messages(done.stdout)
    assert (folder / "runs" / "demo_pretrained" / "evaluation" / "distance_ratio.png").exists()
    text = [m for _, m in stamped_messages(done.stderr)]
    assert text[0].startswith("demo: evaluating pretrained:ppo, pretrained:ppo_peak, "
                              "pretrained:ppo_peak_valve, pretrained:ppo_valve, "
                              "slip_tracking, peak_seeking")
    assert any(m.startswith("evaluating 8 policies on the 3 scenarios") for m in text)
    assert any(m.startswith("plotting 4 figures") for m in text)
    assert text[-1].startswith("demo: done")
    assert bar_counts(done.stderr, "evaluate quick")[-1] == (24, 24)


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_imports_alone_in_a_fresh_interpreter(package, tmp_path):
    done = run_fresh([sys.executable, "-c", f"import {package}"], tmp_path, 120)
    assert done.returncode == 0, done.stderr


def test_importing_observer_imports_nothing_else_of_the_project(tmp_path):
    """The observer is the lowest layer: it never imports the env, agents or train."""
    code = ("import sys, observer, observer.kernel, observer.checks; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'envs', 'agents', 'train'}))")
    done = run_fresh([sys.executable, "-c", code], tmp_path, 120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


BLOCKS = [(path.relative_to(ROOT).as_posix(), k, block) for path in DOC_FILES
          for k, block in enumerate(python_blocks(path.read_text()))]


@pytest.mark.parametrize("where, index, block", BLOCKS, ids=[f"{w}[{k}]" for w, k, _ in BLOCKS])
def test_documented_python_block_runs_in_a_fresh_interpreter(where, index, block, tmp_path):
    done = run_fresh([sys.executable, "-c", block], tmp_path, 300)
    assert done.returncode == 0, f"{where} block {index}: {done.stderr[-3000:]}"


def test_importing_envs_and_stepping_the_env_never_imports_torch(tmp_path):
    """The environment alone (``pip install .``) needs no learning stack."""
    code = ("import sys, gymnasium as gym, envs; env = gym.make(envs.ENV_ID); env.reset(seed=0); "
            "env.step(env.action_space.sample()); "
            "print(sorted({'torch', 'stable_baselines3', 'ray'} & set(sys.modules)))")
    done = run_fresh([sys.executable, "-c", code], tmp_path, 120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_one_version_everywhere(tmp_path):
    """``envs.__version__`` (what the package's metadata is built from), the installed
    metadata, the changelog's newest entry and CITATION.cff agree."""
    code = "import envs, importlib.metadata as m; print(envs.__version__, m.version('abs-smo-gym'))"
    done = run_fresh([sys.executable, "-c", code], tmp_path, 120)
    assert done.returncode == 0, done.stderr
    version, installed = done.stdout.split()
    assert installed == version
    changelog = re.search(r"^## (\S+)", (ROOT / "CHANGELOG.md").read_text(), re.M).group(1)
    citation = re.search(r"^version: (\S+)", (ROOT / "CITATION.cff").read_text(), re.M).group(1)
    assert changelog == citation == version
