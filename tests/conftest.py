"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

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
