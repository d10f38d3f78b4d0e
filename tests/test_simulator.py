"""The validating Python API over the core."""

import numpy as np
import pytest

from envs.simulator import Simulator


def test_reset_is_free_rolling_and_observer_offsets():
    sim = Simulator("lugre_dynamic", n=2)
    sim.reset(v0=[40.0, 30.0], v_hat0_offset=[10.0, 0.0], omega_hat0_offset=[31.0, 0.0])
    np.testing.assert_allclose(sim.omega, [40 / 0.323, 30 / 0.323])
    np.testing.assert_allclose(sim.omega_hat, sim.omega + [31.0, 0.0])
    np.testing.assert_allclose(sim.v_hat, [50.0, 30.0])
    assert np.all(sim.slip == 0.0) and np.all(sim.z == 0.0) and np.all(sim.distance == 0.0)


def test_partial_reset_leaves_other_cars():
    sim = Simulator("parameter_based", n=3)
    sim.reset(v0=30.0)
    for _ in range(10):
        sim.step(1000.0)
    before = sim.plant.copy()
    sim.reset(v0=20.0, index=1)
    np.testing.assert_array_equal(sim.plant[[0, 2]], before[[0, 2]])
    assert sim.v[1] == 20.0 and sim.time[1] == 0.0


def test_stopped_cars_are_frozen_at_the_stopping_speed():
    sim = Simulator("parameter_based")
    sim.reset(v0=5.0)
    while not sim.stopped[0]:
        sim.step(3000.0)
    frozen = sim.plant.copy()
    sim.step(3000.0)
    np.testing.assert_array_equal(sim.plant, frozen)
    assert sim.v[0] == 0.5


def test_actuator_lag_is_first_order():
    sim = Simulator("parameter_based", actuator_tau=0.02)
    sim.reset(v0=30.0)
    sim.step(1000.0)
    # exact discrete first-order lag over 10 sub-steps of 0.5 ms: 1 - exp(-5 ms/20 ms)
    assert sim.pressure[0] == pytest.approx(1000.0 * (1 - np.exp(-0.25)), rel=1e-12)
    instant = Simulator("parameter_based")
    instant.reset(v0=30.0)
    instant.step(1000.0)
    assert instant.pressure[0] == 1000.0


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        (dict(n=0), ValueError, "n must be an integer >= 1"),
        (dict(control_dt=0.005, physics_dt=0.0003), ValueError, "whole multiple of physics_dt"),
        (dict(physics_dt=-1.0), ValueError, "Simulator.physics_dt must be finite and > 0"),
        (dict(actuator_tau=-0.1), ValueError, "Simulator.actuator_tau must be finite and >= 0"),
        (dict(omega_noise=float("nan")), ValueError, "Simulator.omega_noise must be finite"),
        (dict(friction_model="ice"), ValueError, "unknown friction model 'ice'"),
        (dict(vehicle="car"), TypeError, "vehicle must be a VehicleParams"),
    ],
)
def test_constructor_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        Simulator(**kwargs)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda s: s.step(-1.0), "pressure must be >= 0"),
        (lambda s: s.step(float("nan")), "pressure must be finite"),
        (lambda s: s.step([1.0, 2.0]), r"pressure must be a scalar or have shape \(1,\)"),
        (lambda s: s.step(1.0, theta=0.0), "theta must be > 0"),
        (lambda s: s.reset(v0=0.2), "v0 must exceed v_stop"),
        (lambda s: s.reset(v0=float("inf")), "v0 must be finite"),
    ],
)
def test_input_errors(call, match):
    with pytest.raises(ValueError, match=match):
        call(Simulator("parameter_based"))


def test_noise_is_reproducible_from_the_generator():
    runs = []
    for _ in range(2):
        sim = Simulator("parameter_based", omega_noise=0.03, rng=np.random.default_rng(7))
        sim.reset(v0=30.0)
        for _ in range(20):
            sim.step(1500.0)
        runs.append(sim.obs.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    assert runs[0][0, 6] != Simulator("parameter_based").obs[0, 6]
