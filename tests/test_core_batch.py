"""The core's two paths: the vectorised pass over the cars of a batch and the general
per-car sub-step (events: lock-up, low speed, the stop; user models; other Stribeck
exponents). A car's trajectory must not depend on the batch it is stepped in."""

import numpy as np
import pytest

from envs.friction import make_friction_model
from envs.friction.example_user_model import BurckhardtExample
from envs.params import VehicleParams
from envs.simulator import Simulator

N_CARS = 13  # not a multiple of the vector width: the loop's scalar remainder runs too
V0 = np.linspace(4.0, 50.0, N_CARS)
THETA = np.linspace(1.0, 4.0, N_CARS)


def _pressures(k):
    """Per car: moderate, locking, and pumping between 0 and lock every period."""
    lock = np.where(np.arange(N_CARS) % 3 == 1, 8000.0, 900.0)
    pump = np.where(k % 2 == 0, 8000.0, 0.0)
    return np.where(np.arange(N_CARS) % 3 == 2, pump, lock)


def _run(model, index=None, periods=400, omega_noise=0.03):
    cars = np.arange(N_CARS) if index is None else np.array([index])
    sim = Simulator(model, n=cars.size, omega_noise=omega_noise)
    sim.reset(v0=V0[cars], theta=THETA[cars], v_hat0_offset=1.0)
    rng = np.random.default_rng(7)
    for k in range(periods):
        noise = rng.standard_normal((N_CARS, sim.n_sub))[cars]
        sim.advance(_pressures(k)[cars], noise)
    return sim.plant.copy(), sim.obs.copy()


@pytest.mark.parametrize(
    "model",
    [
        "lugre_dynamic",
        "lugre_pseudo_static",
        "parameter_based",
        "burckhardt",
        "magic_formula",
        BurckhardtExample(),
    ],
)
def test_a_car_in_a_batch_equals_the_same_car_alone(model):
    plant, obs = _run(model)
    assert np.sum(plant[:, 0] == 0.5) >= 2  # stops met, with locking and pumping
    for i in (0, 1, 2, 6, 12):
        plant_i, obs_i = _run(model, index=i)
        np.testing.assert_array_equal(plant_i[0], plant[i])
        np.testing.assert_array_equal(obs_i[0], obs[i])


@pytest.mark.parametrize("model", ["lugre_dynamic", "lugre_pseudo_static"])
def test_general_path_for_other_stribeck_exponents_agrees(model):
    """alpha != 0.5 takes the general path (the vectorised pass holds sqrt only): a
    hair's change of alpha must change the stop by a hair."""
    fast, _ = _run(model, omega_noise=0.0)
    general, _ = _run(make_friction_model(model, alpha=0.5 * (1 + 1e-12)), omega_noise=0.0)
    np.testing.assert_allclose(general[:, 3], fast[:, 3], rtol=1e-5)  # distance: a lock-up may move
    np.testing.assert_allclose(general[:, 4], fast[:, 4], rtol=1e-5)  # time


@pytest.mark.parametrize("model", ["lugre_dynamic", "lugre_pseudo_static"])
def test_low_speed_pass_agrees_with_the_per_car_sub_step(model):
    """Below v_fine = 2 m/s a sub-step is ceil(2/v) parts. The vectorised low-speed pass
    (alpha = 0.5) and the per-car sub-step (alpha a hair off, which forces it) must give
    the same period to rounding: 1 to 4 parts, free wheels, no lock-up, no stop."""
    v0 = np.linspace(0.6, 1.95, 9)

    def run(m):
        sim = Simulator(m, n=v0.size)
        sim.reset(v0=v0, theta=2.0)
        sim.step(np.full(v0.size, 500.0))
        return sim.plant.copy()

    fast = run(model)
    general = run(make_friction_model(model, alpha=0.5 * (1 + 1e-12)))
    slip = 1.0 - VehicleParams().r * fast[:, 1] / fast[:, 0]
    assert np.all(fast[:, 0] > 0.5) and np.all((slip > 0.05) & (slip < 0.5))  # braked, free
    np.testing.assert_allclose(fast[:, :5], general[:, :5], rtol=1e-9, atol=1e-12)
