"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # the independent reference module

from envs.friction import SEED_MODELS  # noqa: E402
from envs.params import VehicleParams  # noqa: E402

VEHICLE = VehicleParams()


def lock_pressure(theta: float) -> float:
    """A pressure [psi] that locks the wheel on every built-in model at ``theta``:
    2.5 times the torque of mu = 1.9/theta (above the 1.84 dry peak at 40 m/s)."""
    return 2.5 * VEHICLE.lock_pressure(1.9 / theta)


def pytest_collection_modifyitems(items):
    """tests/test_readme.py first: its documented commands (the longest file, two lanes of
    subprocesses) start at once beside the other files instead of ending the run alone."""
    items.sort(key=lambda item: item.path.name != "test_readme.py")


@pytest.fixture(params=SEED_MODELS)
def model_name(request):
    return request.param


def run_profile(sim, pressures, theta=None):
    """Step ``sim`` through ``pressures`` (one per period) until every car stops;
    returns the per-period speeds, shape (periods, n)."""
    rows = []
    for p in pressures:
        sim.step(p, theta)
        rows.append(sim.v.copy())
        if np.all(sim.stopped):
            break
    return np.array(rows)


def stopping_distance(policy, env, seed: int = 0) -> float:
    """One episode of ``env`` (reset with ``seed``) driven by ``policy``'s deterministic
    ``predict``, told the episode's start by ``episode_start``; the distance at its end
    [m]."""
    obs, info = env.reset(seed=seed)
    done, start = False, np.ones(1, dtype=bool)
    while not done:
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return info["distance"]


STAMP = re.compile(r"^\[ *(\d+\.\d) s\] (.*)$")  # a phase message: "[  1.2 s] text"


def stamped_messages(err: str) -> list[tuple[float, str]]:
    """``(seconds, text)`` of the time-stamped lines of captured stderr (tqdm's refreshes
    split on ``\\r``)."""
    return [(float(m[1]), m[2]) for m in map(STAMP.match, re.split(r"[\r\n]+", err)) if m]


def bar_counts(err: str, desc: str) -> list[tuple[int, int]]:
    """``(n, total)`` of every refresh of the tqdm bar named ``desc`` in captured stderr."""
    pattern = re.compile(rf"^{re.escape(desc)}: .*?\| *(\d+)/(\d+) ")
    return [(int(m[1]), int(m[2])) for m in map(pattern.match, re.split(r"[\r\n]+", err))
            if m]
