"""The brake modulator (``envs.actuator``): dead time, lag and rate limits against their
closed forms, the closed loop against the fine-step reference with its own continuous
modulator, and the config keys."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import VEHICLE, lock_pressure
from reference import MODEL_IDS, SURFACE_MODEL_IDS, SURFACES, ref_run

import envs  # noqa: F401  (registers the env)
from envs.actuator import HYDRAULIC
from envs.config import DEFAULT_CONTROL_DT, DEFAULT_PHYSICS_DT
from envs.simulator import Simulator

H, T = DEFAULT_PHYSICS_DT, DEFAULT_CONTROL_DT


def _pressures(sim, commands):
    out = []
    for u in commands:
        sim.step(u)
        out.append(sim.pressure[0])
    return np.array(out)


@pytest.mark.parametrize("delay", [0.0, 0.0025, 0.005, 0.0075, 0.010, 0.0135])
def test_dead_time_delays_the_command_by_exactly_delay(delay):
    """With no lag and no rate limit the brake holds 0 until ``delay``, then the command:
    the first period with pressure is the one containing ``delay``, where the brake acted
    for ``T - (delay mod T)`` of it (the distance over that period shows it)."""
    sim = Simulator("parameter_based", actuator_delay=delay)
    sim.reset(v0=30.0)
    p = _pressures(sim, [1000.0] * 6)
    first = math.floor(delay / T + 1e-9)  # the period in which the command takes effect
    np.testing.assert_array_equal(p[:first], 0.0)
    np.testing.assert_array_equal(p[first:], 1000.0)


def test_rate_limits_give_exact_ramps():
    """Build 15,000 psi/s: +75 psi per 5 ms period up to the command; dump 30,000 psi/s:
    -150 psi per period down to 0."""
    sim = Simulator("parameter_based", build_rate=15_000.0, dump_rate=30_000.0)
    sim.reset(v0=30.0)
    up = _pressures(sim, [300.0] * 6)
    np.testing.assert_allclose(up, [75.0, 150.0, 225.0, 300.0, 300.0, 300.0], rtol=0, atol=1e-9)
    down = _pressures(sim, [0.0] * 3)
    np.testing.assert_allclose(down, [150.0, 0.0, 0.0], rtol=0, atol=1e-9)


def test_lag_behind_dead_time_is_the_exact_first_order_response():
    """``pb(t) = u (1 - exp(-(t - D)/tau))`` at the period ends after the dead time ``D``
    (sub-step-exact lag; rates unlimited)."""
    tau, delay = HYDRAULIC["actuator_tau"], HYDRAULIC["actuator_delay"]
    sim = Simulator("parameter_based", actuator_tau=tau, actuator_delay=delay)
    sim.reset(v0=30.0)
    p = _pressures(sim, [2000.0] * 10)
    t = T * np.arange(1, 11)
    expected = np.where(t > delay, 2000.0 * -np.expm1(-(t - delay) / tau), 0.0)
    np.testing.assert_allclose(p, expected, rtol=1e-12, atol=1e-9)


def _core_run(model, pressure, surface=None):
    sim = Simulator(model, **HYDRAULIC)
    sim.reset(v0=35.0, surface=surface)
    speeds = []
    for u in pressure:
        sim.step(u)
        speeds.append(sim.v[0])
        if sim.stopped[0]:
            break
    return np.array(speeds), sim.distance[0]


@pytest.mark.parametrize("model, surface", [
    ("parameter_based", None), ("lugre_pseudo_static", None), ("burckhardt", "dry_asphalt"),
])
def test_hydraulic_closed_loop_matches_fine_step_reference(model, surface):
    """The default hydraulic modulator under a locking pump every 20 ms: the reference
    integrates its own continuous modulator (Euler at 1 us) with the plant. Limits as for
    the ideal modulator: 0.1 % distance, 0.05 m/s speed."""
    n = 3000
    t = np.arange(n) * T
    pressure = np.where((t // 0.02) % 2 == 0, lock_pressure(1.0), 0.0)
    ids = {**MODEL_IDS, **SURFACE_MODEL_IDS}
    q = None if surface is None else np.tile(SURFACES[model][surface], (n, 1))
    mod = tuple(HYDRAULIC[k] for k in ("actuator_tau", "actuator_delay", "build_rate",
                                       "dump_rate"))
    ref, x_ref, _ = ref_run(ids[model], np.ones(n), pressure, T, 35.0, 0.5, 1e-6, 0.0,
                            surface_of_period=q, modulator=mod)
    speeds, x = _core_run(model, pressure, surface)
    assert abs(x - x_ref) / x_ref < 1e-3, f"distance {x} vs reference {x_ref}"
    assert np.max(np.abs(speeds - ref[: len(speeds), 0])) < 0.05


def test_env_hydraulic_defaults_and_validation():
    env = gym.make("QuarterCarBraking-v0", actuator="hydraulic")
    cfg = env.unwrapped.config
    assert {k: cfg[k] for k in HYDRAULIC} == HYDRAULIC
    ideal = gym.make("QuarterCarBraking-v0").unwrapped.config
    assert (ideal["actuator_tau"], ideal["actuator_delay"]) == (0.0, 0.0)
    assert ideal["build_rate"] == ideal["dump_rate"] == math.inf
    custom = gym.make("QuarterCarBraking-v0", actuator="hydraulic", build_rate=9000.0)
    assert custom.unwrapped.config["build_rate"] == 9000.0
    assert custom.unwrapped.config["dump_rate"] == HYDRAULIC["dump_rate"]


def test_reset_options_switch_actuator_with_its_own_defaults():
    """Options naming another actuator bring that actuator's defaults for the keys they
    do not give; the next plain reset returns to the construction config."""
    env = gym.make("QuarterCarBraking-v0", theta=1.0, v0=30.0, actuator="hydraulic",
                   build_rate=9000.0)
    env.reset(seed=0, options={"actuator": "ideal"})
    assert env.unwrapped.config["build_rate"] == math.inf
    env.step(np.array([0.0], dtype=np.float32))  # command 4000 psi: applied at once
    assert env.unwrapped.simulator.pressure[0] == 4000.0
    env.reset(seed=0)
    assert env.unwrapped.config["build_rate"] == 9000.0
    env.step(np.array([0.0], dtype=np.float32))
    assert env.unwrapped.simulator.pressure[0] == 0.0  # inside the 10 ms dead time


def test_simulator_rejects_bad_modulator_values():
    with pytest.raises(ValueError, match="Simulator.build_rate must be > 0"):
        Simulator("parameter_based", build_rate=0.0)
    with pytest.raises(ValueError, match="Simulator.dump_rate must be > 0"):
        Simulator("parameter_based", dump_rate=float("nan"))
    with pytest.raises(ValueError, match="actuator_delay .* whole multiple of physics_dt"):
        Simulator("parameter_based", actuator_delay=0.3 * H)
    with pytest.raises(ValueError, match="Simulator.actuator_delay must be finite and >= 0"):
        Simulator("parameter_based", actuator_delay=-0.01)


def test_hydraulic_stop_loses_the_distance_of_its_missing_brake_force():
    """Under a constant moderate command the modulator only delays and slows the brake:
    in steady slip the brake force is ``kb*Pb/r``, so the stop is longer by about
    ``v0 * f * integral(1 - Pb(t)/u) dt`` with ``f`` the brake's share of the deceleration
    (the rest is rolling drag ``sigma_v*g*v``). Within 10 % of that estimate."""
    u = 0.5 * VEHICLE.lock_pressure(0.8)
    v0 = 30.0
    ideal = Simulator("parameter_based")
    hydraulic = Simulator("parameter_based", **HYDRAULIC)
    trace = []
    for sim in (ideal, hydraulic):
        sim.reset(v0=v0)
        while not sim.stopped[0]:
            sim.step(u)
            if sim is hydraulic:
                trace.append(sim.pressure[0])
    missing = np.sum(1.0 - np.array(trace[:40]) / u) * T  # [s] the ramp is over by 0.2 s
    brake = VEHICLE.kb * u / VEHICLE.r / (VEHICLE.m / 4.0)  # [m/s^2]
    share = brake / (brake + VEHICLE.sigma_v * VEHICLE.g * v0)
    extra = hydraulic.distance[0] - ideal.distance[0]
    assert extra == pytest.approx(v0 * share * missing, rel=0.10)
