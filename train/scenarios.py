"""Named evaluation scenario sets and the ideal stopping distances (MODEL.md 8): the ABS
ideal (the best stop with the slip held at most ``lock_slip``) and the locked ideal (the
best stop over the whole curve, which may need a locked wheel)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from envs.config import default_config
from envs.friction import SEED_MODELS, make_friction_model
from envs.params import VehicleParams
from envs.road import RoadProfile

NOISE_OBSERVER = {"tau_mu": 0.05}  # the paper's filtering of mu_hat under 3 % noise


@dataclass(frozen=True)
class Scenario:
    """One evaluation episode: a model, a road (theta or profile), a speed, noise."""

    name: str
    friction_model: str
    theta: float | tuple[tuple[float, float], ...]
    v0: float
    omega_noise: float = 0.0
    observer: dict = field(default_factory=dict)

    def config(self) -> dict:
        """The env config of this scenario."""
        theta = [tuple(p) for p in self.theta] if isinstance(self.theta, tuple) else self.theta
        return {
            "friction_model": self.friction_model, "theta": theta, "v0": self.v0,
            "omega_noise": self.omega_noise, "observer": dict(self.observer),
        }

    @property
    def theta_label(self) -> str:
        if isinstance(self.theta, tuple):
            return " -> ".join(f"{t:g}@{d:g}m" for d, t in self.theta)
        return f"{self.theta:g}"


def standard_suite() -> list[Scenario]:
    """3 models x theta {1, 2.5, 4} x v0 {25, 40} m/s; per model a dry-to-icy road (icy
    after 30 m) and an icy-to-dry one (dry after 20 m) from 40 m/s; per model a 3 %
    wheel-speed noise run (theta 1, 40 m/s, mu_hat filtered with tau_mu = 50 ms)."""
    out = []
    for model in SEED_MODELS:
        for theta in (1.0, 2.5, 4.0):
            for v0 in (25.0, 40.0):
                out.append(Scenario(f"{model}_theta{theta:g}_v{v0:g}", model, theta, v0))
        out.append(Scenario(f"{model}_dry_to_icy", model, ((0.0, 1.0), (30.0, 4.0)), 40.0))
        out.append(Scenario(f"{model}_icy_to_dry", model, ((0.0, 4.0), (20.0, 1.0)), 40.0))
        out.append(Scenario(f"{model}_noise3", model, 1.0, 40.0, 0.03, NOISE_OBSERVER))
    return out


def quick_suite() -> list[Scenario]:
    """Three short stops for tests and demos (one with 3 % noise)."""
    return [
        Scenario("parameter_based_theta1_v20", "parameter_based", 1.0, 20.0),
        Scenario("lugre_pseudo_static_dry_to_icy_v20", "lugre_pseudo_static",
                 ((0.0, 1.0), (10.0, 4.0)), 20.0),
        Scenario("parameter_based_noise3_v15", "parameter_based", 2.5, 15.0, 0.03,
                 NOISE_OBSERVER),
    ]


SUITES = {"standard": standard_suite, "quick": quick_suite}


def get_suite(name: str) -> list[Scenario]:
    try:
        return SUITES[name]()
    except KeyError:
        raise ValueError(f"unknown suite {name!r}; valid: {sorted(SUITES)}") from None


_V_GRID = 240  # speed points at which mu_star is computed (peak search)
_V_FINE = 20_000  # speed points of the road-profile integration (interpolated mu_star)
LOCK_SLIP = default_config()["lock_slip"]  # the env's default ABS limit on the slip


@lru_cache(maxsize=256)
def _mu_star_grid(model_name: str, theta: float, v0: float, v_stop: float,
                  max_slip: float) -> tuple:
    model = make_friction_model(model_name)
    v = np.linspace(v_stop, v0, _V_GRID)
    return v, np.array([model.peak(x, theta, max_slip)[1] for x in v])


def ideal_distance(scenario: Scenario, v_stop: float = 0.5,
                   max_slip: float = LOCK_SLIP) -> float:
    """The ABS ideal: distance [m] from ``v0`` to ``v_stop`` with the steady-state peak
    friction ``mu_star(v, theta)`` over slip in ``[0, max_slip]`` at every speed
    (MODEL.md 8): the integral of ``v/(g*mu_star + sigma_v*g*v) dv``; on a road profile
    ``dx/dv`` is integrated from ``v0`` down with theta taken at the current distance.
    ``max_slip`` is the env's ``lock_slip`` (0.5 by default); 1 gives
    :func:`locked_ideal_distance`."""
    veh = VehicleParams()
    g, drag = veh.g, veh.sigma_v * veh.g
    if not isinstance(scenario.theta, tuple):
        v, mu = _mu_star_grid(scenario.friction_model, scenario.theta, scenario.v0, v_stop,
                              max_slip)
        f = v / (g * mu + drag * v)
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(v)))
    profile = RoadProfile(scenario.theta)
    v_fine = np.linspace(v_stop, scenario.v0, _V_FINE)  # mu_star is smooth in v
    grids = {}
    for t in set(profile.thetas.tolist()):
        v, mu = _mu_star_grid(scenario.friction_model, t, scenario.v0, v_stop, max_slip)
        grids[t] = v_fine / (g * np.interp(v_fine, v, mu) + drag * v_fine)  # dx/dv
    x = 0.0
    for k in range(_V_FINE - 1, 0, -1):  # from v0 down, trapezoid in v
        f = grids[profile.theta_at(x)]
        x += 0.5 * (f[k] + f[k - 1]) * (v_fine[k] - v_fine[k - 1])
    return float(x)


def locked_ideal_distance(scenario: Scenario, v_stop: float = 0.5) -> float:
    """The unconstrained ideal: :func:`ideal_distance` over the whole curve (slip up to 1,
    the locked wheel). For dynamic LuGre, whose steady state peaks at lock, it is the
    locked-wheel stop, which no ABS may use."""
    return ideal_distance(scenario, v_stop, max_slip=1.0)
