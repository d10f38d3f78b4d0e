"""N braking episodes on one compiled simulator: what the single env, the native vector
env and the SB3 adapter share (episode sampling, observation, reward, info).

Each car draws everything random (its road, its initial speed, its wheel-speed noise)
from its own generator, so car ``i`` of a batch seeded ``S + i`` reproduces a single car
seeded ``S + i`` exactly.
"""

from __future__ import annotations

import numpy as np

from .config import resolve_config
from .road import RoadProfile
from .simulator import Simulator

OBSERVATION_NAMES = ("wheel_speed", "mu_hat", "v_hat", "slip_hat", "pressure")
OBS_LOW = np.array([0.0, -3.0, -1.0, -1.0, 0.0], dtype=np.float32)
OBS_HIGH = np.array([2.0, 3.0, 2.0, 1.0, 1.0], dtype=np.float32)
REWARD_TERMS = ("distance", "lock", "pressure_rate", "energy")
_PHYSICS_KEYS = (
    "friction_model", "observer", "control_dt", "physics_dt", "v_stop", "actuator_tau",
    "omega_noise",
)


def weighted_reward(config: dict, terms: dict):
    """``sum_k config["reward_<k>_weight"] * terms[k]`` over ``REWARD_TERMS`` (floats or
    arrays: the single env and the batch share this arithmetic, hence bit-equal)."""
    return sum(config[f"reward_{k}_weight"] * terms[k] for k in REWARD_TERMS)


def _simulator(config: dict, n: int) -> Simulator:
    return Simulator(
        config["friction_model"], n, observer=config["observer"],
        control_dt=config["control_dt"], physics_dt=config["physics_dt"],
        v_stop=config["v_stop"], actuator_tau=config["actuator_tau"],
        omega_noise=config["omega_noise"],
    )


class BrakingBatch:
    """The episodes of ``n`` cars under one resolved config (see :mod:`envs.config`)."""

    def __init__(self, config: dict, n: int) -> None:
        self.n = n
        self.config = config
        self.sim = _simulator(config, n)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.v0 = np.zeros(n)
        self.d_ref = np.ones(n)  # [m] v0^2/(2g): scale of the distance reward
        self.reward_terms = {k: np.zeros(n) for k in REWARD_TERMS}
        self.reward = np.zeros(n)
        self._cmd = np.zeros(n)

    # -- configuration -----------------------------------------------------------
    def reconfigure(self, config: dict) -> None:
        """Adopt a new resolved config; rebuilds the simulator if its physics changed."""
        if any(config[k] != self.config[k] for k in _PHYSICS_KEYS):
            self.sim = _simulator(config, self.n)
        self.config = config

    @staticmethod
    def resolve(overrides: dict | None, base: dict) -> dict:
        return resolve_config(overrides, base=base) if overrides else base

    # -- episodes ----------------------------------------------------------------
    def reset_car(self, i: int, rng: np.random.Generator) -> None:
        """Start car ``i``'s episode: sample its road and speed from ``rng``."""
        self.rngs[i] = rng
        cfg = self.config
        theta = cfg["theta"]
        if isinstance(theta, tuple):
            theta0 = float(rng.uniform(*theta))
        elif isinstance(theta, RoadProfile):
            theta0 = theta.pieces[0][1]
        else:
            theta0 = theta
        v0 = cfg["v0"]
        v0 = float(rng.uniform(*v0)) if isinstance(v0, tuple) else v0
        self.sim.reset(
            v0=v0, theta=theta0, v_hat0_offset=cfg["v_hat0_offset"],
            omega_hat0_offset=cfg["omega_hat0_offset"], index=i,
        )
        self.v0[i] = v0
        self.d_ref[i] = v0 * v0 / (2.0 * self.sim.vehicle.g)
        for k in REWARD_TERMS:
            self.reward_terms[k][i] = 0.0
        self.reward[i] = 0.0

    def step(self, actions: np.ndarray, frozen: np.ndarray | None = None) -> np.ndarray:
        """Apply ``actions`` (shape (n, 1), validated by the caller: finite) for one
        control period; returns ``terminated`` (the car reached the stopping speed).

        Cars listed in ``frozen`` (indices, set at rest by the caller) draw no noise."""
        cfg = self.config
        sim = self.sim
        pressure = (np.clip(actions[:, 0], -1.0, 1.0) + 1.0) * (0.5 * cfg["p_max"])
        theta = cfg["theta"]
        if isinstance(theta, RoadProfile):
            i = np.searchsorted(theta.starts, sim.plant[:, 3], side="right") - 1
            sim.theta[:] = theta.thetas[np.maximum(i, 0)]
        noise = None
        if cfg["omega_noise"] > 0:
            noise = np.zeros((self.n, sim.n_sub))
            skip = set() if frozen is None else set(frozen.tolist())
            for i, rng in enumerate(self.rngs):
                if i not in skip:
                    noise[i] = rng.standard_normal(sim.n_sub)
        v_prev = sim.plant[:, 0].copy()
        x0 = sim.plant[:, 3].copy()
        p0 = sim.plant[:, 6].copy()
        sim.advance(pressure, noise)
        terms = self.reward_terms
        v = sim.plant[:, 0]
        terms["distance"][:] = -(sim.plant[:, 3] - x0) / self.d_ref
        terms["lock"][:] = -cfg["control_dt"] * (sim.slip > cfg["lock_slip"])
        terms["pressure_rate"][:] = -np.abs(sim.plant[:, 6] - p0) / cfg["p_max"]
        terms["energy"][:] = (v_prev * v_prev - v * v) / (self.v0 * self.v0)
        self.reward[:] = weighted_reward(cfg, terms)
        return sim.stopped.copy()

    # -- read-outs ---------------------------------------------------------------
    def observations(self) -> np.ndarray:
        """float32 array (n, 5) in ``OBSERVATION_NAMES`` order, clipped to the bounds."""
        sim = self.sim
        scale = self.config["v_scale"]
        obs = np.empty((self.n, 5), dtype=np.float32)
        obs[:, 0] = sim.vehicle.r * sim.omega_measured / scale
        obs[:, 1] = sim.mu_hat
        obs[:, 2] = sim.v_hat / scale
        obs[:, 3] = sim.slip_hat
        obs[:, 4] = sim.pressure / self.config["p_max"]
        np.clip(obs, OBS_LOW, OBS_HIGH, out=obs)
        return obs

    def step_one(self, action: float):
        """:meth:`step` for a batch of one car with Python floats (the single env's hot
        path: numpy calls on one-element arrays cost more than the physics). Returns
        ``(observation, reward, terminated, info)``; same arithmetic as the batch path."""
        cfg = self.config
        sim = self.sim
        plant = sim.plant
        v_prev, x0, p0 = plant[0, 0], plant[0, 3], plant[0, 6]
        theta = cfg["theta"]
        if isinstance(theta, RoadProfile):
            sim.theta[0] = theta.theta_at(x0)
        noise = None
        if cfg["omega_noise"] > 0:
            noise = self.rngs[0].standard_normal((1, sim.n_sub))
        self._cmd[0] = (min(max(action, -1.0), 1.0) + 1.0) * (0.5 * cfg["p_max"])
        sim.advance(self._cmd, noise)
        info = self.info(0)
        terms = info["reward_terms"]
        terms["distance"] = -(info["distance"] - x0) / self.d_ref[0]
        terms["lock"] = -cfg["control_dt"] if info["slip"] > cfg["lock_slip"] else -0.0
        terms["pressure_rate"] = -abs(info["pressure"] - p0) / cfg["p_max"]
        terms["energy"] = (v_prev * v_prev - info["v"] * info["v"]) / (self.v0[0] * self.v0[0])
        reward = weighted_reward(cfg, terms)
        for k in REWARD_TERMS:
            self.reward_terms[k][0] = terms[k]
        self.reward[0] = reward
        return self._observation_one(info), reward, info["v"] <= sim.v_stop, info

    def _observation_one(self, info: dict) -> np.ndarray:
        scale = self.config["v_scale"]
        values = (
            self.sim.vehicle.r * info["omega_measured"] / scale,
            info["mu_hat"],
            info["v_hat"] / scale,
            info["slip_hat"],
            info["pressure"] / self.config["p_max"],
        )
        return np.clip(np.array(values, dtype=np.float32), OBS_LOW, OBS_HIGH)

    def observation(self, i: int) -> np.ndarray:
        """Car ``i``'s observation (float32, shape (5,))."""
        return self._observation_one(self.info(i))

    def info(self, i: int) -> dict:
        """The ``info`` dict of car ``i`` (true state, estimates and reward terms)."""
        sim = self.sim
        v, omega, _, x, t, mu, pb = sim.plant[i].tolist()
        omega_hat, v_hat, _, _, mu_hat, e_y, omega_m = sim.obs[i].tolist()
        r = sim.vehicle.r
        slip = (v - r * omega) / v
        v_hat_pos = max(v_hat, 1e-3)
        return {
            "v": v,
            "omega": omega,
            "slip": slip,
            "mu": mu,
            "mu_hat": mu_hat,
            "v_hat": v_hat,
            "omega_hat": omega_hat,
            "omega_measured": omega_m,
            "slip_hat": (v_hat_pos - r * omega_m) / v_hat_pos,
            "e_y": e_y,
            "distance": x,
            "time": t,
            "theta": float(sim.theta[i]),
            "pressure": pb,
            "locked": slip > self.config["lock_slip"],
            "reward_terms": {k: float(self.reward_terms[k][i]) for k in REWARD_TERMS},
        }

    def infos(self) -> dict:
        """Vector-env ``info``: each key of :meth:`info` as an array of shape (n,), and
        ``reward_terms`` as a dict of such arrays."""
        sim = self.sim
        v = sim.v.copy()
        slip = sim.slip
        return {
            "v": v,
            "omega": sim.omega.copy(),
            "slip": slip,
            "mu": sim.mu.copy(),
            "mu_hat": sim.mu_hat.copy(),
            "v_hat": sim.v_hat.copy(),
            "omega_hat": sim.omega_hat.copy(),
            "omega_measured": sim.omega_measured.copy(),
            "slip_hat": sim.slip_hat,
            "e_y": sim.e_y.copy(),
            "distance": sim.distance.copy(),
            "time": sim.time.copy(),
            "theta": sim.theta.copy(),
            "pressure": sim.pressure.copy(),
            "locked": slip > self.config["lock_slip"],
            "reward_terms": {k: self.reward_terms[k].copy() for k in REWARD_TERMS},
        }
