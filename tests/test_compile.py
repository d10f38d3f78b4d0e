"""Compilation on first use: the env says once on stderr which kernel it compiles, says
nothing when numba's disk cache has it, and compiles one entry per model for every
front-end (the argument types a batch gives are the ones compiled ahead)."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numba as nb
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env)
from envs import control_period
from envs.batch import BrakingBatch
from envs.config import resolve_config
from envs.control_period import compile_notice, kernel_name
from envs.friction import FRICTION_MODELS
from envs.simulator import Simulator

ROOT = Path(__file__).resolve().parents[1]
MESSAGE = "envs: compiling the lugre_pseudo_static kernel (first use, about"


def test_the_notice_is_said_once_when_numba_compiles_and_not_when_it_does_not(capsys):
    def fresh():
        @nb.njit
        def one(x):
            return x + 1.0

        @nb.njit
        def two(x):
            return one(x) * 2.0

        return two

    two = fresh()
    with compile_notice("the test kernel"):
        assert two(1.0) == 4.0  # two compiles, one (nested) too
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1
    assert err[0].startswith("envs: compiling the test kernel (first use, about ")
    assert err[0].endswith(" s; cached afterwards)")
    with compile_notice("the test kernel"):
        assert two(2.0) == 6.0  # compiled already
    assert capsys.readouterr().err == ""
    with compile_notice("a user kernel", cached=False):
        fresh()(1.0)
    assert capsys.readouterr().err.strip().endswith("s; again in every process)")


def test_kernel_names():
    assert kernel_name(FRICTION_MODELS["burckhardt"]) == "the burckhardt kernel"
    assert kernel_name(FRICTION_MODELS["burckhardt"], True) == "the threaded burckhardt kernel"
    from envs.friction.example_user_model import BurckhardtExample

    assert kernel_name(BurckhardtExample) == "the kernel of user model 'burckhardt_example'"


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"theta": [(0.0, 1.0), (10.0, 3.0)], "omega_noise": 0.03},
        {"friction_model": "burckhardt", "surface": [(0.0, "snow"), (5.0, "ice")]},
        {"actuator": "hydraulic", "action_mode": "valve"},
        {"observation": "truth", "action_mode": "pressure_rate"},
    ],
)
def test_a_batch_calls_the_entry_compiled_ahead(overrides):
    """The types of a batch's arguments are ``control_period.ENTRY_TYPES``: its first period
    compiles nothing more (one signature), whatever the config."""
    config = resolve_config(overrides)
    batch = BrakingBatch(config, 3)
    for i in range(3):
        batch.reset_car(i, np.random.default_rng(i))
    actions = np.ones((3, 1)) if config["action_mode"] == "valve" else np.zeros((3, 1))
    batch.step(batch.load_actions(actions))
    batch.step(batch.load_actions(actions))
    assert batch._step.signatures == [control_period.ENTRY_TYPES]


def test_the_front_ends_share_the_one_entry():
    env = gym.make("QuarterCarBraking-v0")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    vec = gym.make_vec("QuarterCarBraking-v0", num_envs=2, cars=[{}, {"omega_noise": 0.03}])
    vec.reset(seed=0)
    vec.step(np.zeros((2, 1), dtype=np.float32))
    entry = control_period.episode_entry(FRICTION_MODELS["lugre_pseudo_static"])
    assert env.unwrapped._batch._step is entry and vec.unwrapped._batch._step is entry
    assert entry.signatures == [control_period.ENTRY_TYPES]
    control_period.compile_ahead(["lugre_pseudo_static"])  # compiled already: nothing to do
    assert entry.signatures == [control_period.ENTRY_TYPES]


def test_the_simulator_says_nothing_once_its_entry_has_run(capsys):
    sim = Simulator("lugre_pseudo_static", n=2)
    sim.step(500.0)
    capsys.readouterr()
    Simulator("lugre_pseudo_static", n=1).step(500.0)
    assert capsys.readouterr().err == ""


CHILD = """
import gymnasium as gym
import envs
env = gym.make("QuarterCarBraking-v0")
env.reset(seed=0)
env.step(env.action_space.sample())
"""


@pytest.mark.slow
def test_a_cold_cache_says_it_compiles_once_and_a_warm_one_says_nothing(tmp_path):
    """A fresh interpreter on an empty numba cache (tens of seconds) names the kernel
    once on stderr; a second one on the same cache prints nothing."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))

    def run() -> list[str]:
        proc = subprocess.run([sys.executable, "-c", CHILD], cwd=ROOT, env=env,
                              capture_output=True, text=True, check=True)
        return [line for line in proc.stderr.splitlines() if "compiling" in line]

    cold = run()
    assert len(cold) == 1 and cold[0].startswith(MESSAGE)
    assert run() == []
