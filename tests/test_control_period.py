"""The compiled read-outs of a period (envs.control_period) against the same formulas in numpy,
from the simulator's state before and after each period."""

import numpy as np

from envs.batch import BrakingBatch
from envs.config import resolve_config
from envs.control_period import OBS_HIGH, OBS_LOW, REWARD_TERMS


def test_reward_observation_and_info_match_numpy_formulas():
    config = resolve_config(
        {"reward_pressure_rate_weight": 0.3, "reward_energy_weight": 0.7, "v0": (20.0, 35.0)}
    )
    n = 6
    batch = BrakingBatch(config, n)
    for i in range(n):
        batch.reset_car(i, np.random.default_rng(i))
    sim, r, g = batch.sim, batch.sim.vehicle.r, batch.sim.vehicle.g
    rng = np.random.default_rng(42)
    locked_seen = False
    for _ in range(60):
        v_prev, x_prev, p_prev = sim.v.copy(), sim.distance.copy(), sim.pressure.copy()
        actions = rng.uniform(-1.3, 1.3, (n, 1))
        batch.step(actions)
        pressure_cmd = (np.clip(actions[:, 0], -1.0, 1.0) + 1.0) * (0.5 * config["p_max"])
        np.testing.assert_allclose(sim.pressure, pressure_cmd, rtol=1e-14)  # no actuator lag
        v, omega = sim.v, sim.omega
        slip = (v - r * omega) / v
        v0 = batch.v0
        terms = {
            "distance": -(sim.distance - x_prev) / (v0 * v0 / (2.0 * g)),
            "lock": -config["control_dt"] * (slip > config["lock_slip"]),
            "pressure_rate": -np.abs(sim.pressure - p_prev) / config["p_max"],
            "energy": (v_prev * v_prev - v * v) / (v0 * v0),
        }
        reward = sum(config[f"reward_{k}_weight"] * terms[k] for k in REWARD_TERMS)
        scale = config["v_scale"]
        v_hat_pos = np.maximum(sim.v_hat, 1e-3)
        slip_hat = (v_hat_pos - r * sim.omega_measured) / v_hat_pos
        obs = np.stack(
            [r * sim.omega_measured / scale, sim.mu_hat, sim.v_hat / scale, slip_hat,
             sim.pressure / config["p_max"]], axis=1,
        ).astype(np.float32)
        np.testing.assert_array_equal(batch.observations(), np.clip(obs, OBS_LOW, OBS_HIGH))
        np.testing.assert_array_equal(batch.reward, reward)
        info = batch.infos()
        for k in REWARD_TERMS:
            np.testing.assert_array_equal(info["reward_terms"][k], terms[k])
        np.testing.assert_array_equal(info["slip"], slip)
        np.testing.assert_array_equal(info["slip_hat"], slip_hat)
        np.testing.assert_array_equal(info["locked"], slip > config["lock_slip"])
        for key, value in (("v", v), ("omega", omega), ("mu", sim.mu), ("theta", sim.theta),
                           ("distance", sim.distance), ("time", sim.time),
                           ("pressure", sim.pressure), ("e_y", sim.e_y)):
            np.testing.assert_array_equal(info[key], value)
        locked_seen |= bool(np.any(info["locked"]))
        assert batch.info(3)["reward_terms"]["energy"] == terms["energy"][3]
    assert locked_seen


def _stepped(batch, periods, seed):
    """The batch's info values after ``periods`` periods of random actions."""
    rng = np.random.default_rng(seed)
    for i in range(batch.n):
        batch.reset_car(i, np.random.default_rng(i))
    for _ in range(periods):
        batch.step(rng.uniform(-1.0, 1.0, (batch.n, 1)))
    return batch.info_values.copy()


def test_direct_overload_call_equals_the_dispatcher_and_follows_a_rebuild():
    """After its first period a batch calls the compiled overload directly
    (envs.control_period.compiled_overload); a physics change rebuilds the simulator and the
    batch finds the overload of the new arguments again."""
    noisy = resolve_config({"omega_noise": 0.03, "theta": (1.0, 3.0)})
    batch = BrakingBatch(noisy, 4)
    direct = _stepped(batch, 300, 0)
    assert batch._call is not None

    reference = BrakingBatch(noisy, 4)
    reference._run = lambda actions, noise, b=reference: b._step(  # the dispatcher each time
        *b._args(actions, noise))
    np.testing.assert_array_equal(direct, _stepped(reference, 300, 0))

    other = resolve_config({"friction_model": "burckhardt", "surface": "snow"})
    batch.reconfigure(other)
    assert batch._call is None
    np.testing.assert_array_equal(_stepped(batch, 300, 1), _stepped(BrakingBatch(other, 4), 300, 1))
