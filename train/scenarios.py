"""Named evaluation scenario sets and the ideal stopping distances (docs/model.md 8): the ABS
ideal (the best stop with the slip held at most ``lock_slip``) and the locked ideal (the
best stop over the whole curve, which may need a locked wheel)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from envs.config import MAX_EPISODE_TIME, default_config, resolve_config
from envs.friction import SEED_MODELS, SURFACE_MODELS, make_friction_model, surfaces
from envs.params import VehicleParams
from envs.road import RoadProfile, SurfaceProfile

from .roads import DRY_TO_ICY, ICY_TO_DRY, NOISE_OBSERVER, OMEGA_NOISE

SURFACES_MAX_TIME = 60.0  # [s] surfaces suite time limit (ideal stop on ice from 35 m/s: 32.4 s)


@dataclass(frozen=True)
class Scenario:
    """One evaluation episode: a model, a road (theta or theta profile; for the surface
    models also a surface preset or surface profile), a speed, noise, the actuator.

    ``theta``: a number or ``((distance_m, theta), ...)``; ``surface``: None, a preset of
    the model (``"snow"``) or ``((distance_m, preset), ...)``; ``actuator``: one of
    ``envs.actuator.ACTUATORS`` (``"ideal"``, the env's default, or ``"hydraulic"``);
    ``max_time``: the episode's time limit [s] (the env registers
    ``MAX_EPISODE_TIME``); ``action_mode``: the env's (``envs.actions.ACTION_MODES``;
    what a mode needs of the actuator: ``envs.actions.MODE_NEEDS``). A scenario is
    checked as the env config it gives (:meth:`config`, ``envs.config.resolve_config``)."""

    name: str
    friction_model: str
    theta: float | tuple[tuple[float, float], ...]
    v0: float
    omega_noise: float = 0.0
    observer: dict = field(default_factory=dict)
    surface: str | tuple[tuple[float, str], ...] | None = None
    actuator: str = "ideal"
    max_time: float = MAX_EPISODE_TIME
    action_mode: str = "pressure"

    def __post_init__(self) -> None:
        if not 0 < self.max_time < math.inf:
            raise ValueError(f"Scenario {self.name!r}: max_time must be finite and > 0 s, "
                             f"got {self.max_time!r}")
        try:
            resolve_config(self.config())
        except (TypeError, ValueError) as err:
            raise ValueError(f"Scenario {self.name!r}: {err}") from None

    def config(self) -> dict:
        """The env config of this scenario (``surface`` only when set, ``actuator`` and
        ``action_mode`` only when not the env's defaults, ``"ideal"`` and ``"pressure"``)."""
        theta = [tuple(p) for p in self.theta] if isinstance(self.theta, tuple) else self.theta
        cfg = {
            "friction_model": self.friction_model, "theta": theta, "v0": self.v0,
            "omega_noise": self.omega_noise, "observer": dict(self.observer),
        }
        if self.surface is not None:
            cfg["surface"] = (self.surface if isinstance(self.surface, str)
                              else [tuple(p) for p in self.surface])
        if self.actuator != "ideal":
            cfg["actuator"] = self.actuator
        if self.action_mode != "pressure":
            cfg["action_mode"] = self.action_mode
        return cfg

    @property
    def theta_label(self) -> str:
        """``2.5``, or a profile as ``1@0m -> 4@30m`` (theta at the start of each piece)."""
        if isinstance(self.theta, tuple):
            return " -> ".join(f"{t:g}@{d:g}m" for d, t in self.theta)
        return f"{self.theta:g}"

    @property
    def surface_label(self) -> str:
        """``""`` (no surface), ``snow``, or a profile as ``dry_asphalt@0m -> snow@25m``."""
        if self.surface is None:
            return ""
        if isinstance(self.surface, str):
            return self.surface
        return " -> ".join(f"{name}@{d:g}m" for d, name in self.surface)


def standard_suite() -> list[Scenario]:
    """3 models x theta {1, 2.5, 4} x v0 {25, 40} m/s; per model a dry-to-icy road (icy
    after 30 m) and an icy-to-dry one (dry after 20 m) from 40 m/s; per model a 3 %
    wheel-speed noise run (theta 1, 40 m/s, mu_hat filtered with tau_mu = 50 ms)."""
    out = []
    for model in SEED_MODELS:
        for theta in (1.0, 2.5, 4.0):
            for v0 in (25.0, 40.0):
                out.append(Scenario(f"{model}_theta{theta:g}_v{v0:g}", model, theta, v0))
        out.append(Scenario(f"{model}_dry_to_icy", model, DRY_TO_ICY, 40.0))
        out.append(Scenario(f"{model}_icy_to_dry", model, ICY_TO_DRY, 40.0))
        out.append(Scenario(f"{model}_noise3", model, 1.0, 40.0, OMEGA_NOISE, NOISE_OBSERVER))
    return out


def quick_suite() -> list[Scenario]:
    """Three short stops for tests and demos (one with 3 % noise)."""
    return [
        Scenario("parameter_based_theta1_v20", "parameter_based", 1.0, 20.0),
        Scenario("lugre_pseudo_static_dry_to_icy_v20", "lugre_pseudo_static",
                 ((0.0, 1.0), (10.0, 4.0)), 20.0),
        Scenario("parameter_based_noise3_v15", "parameter_based", 2.5, 15.0, OMEGA_NOISE,
                 NOISE_OBSERVER),
    ]


def surfaces_suite() -> list[Scenario]:
    """The surface models (docs/model.md 9), theta 1: every Burckhardt and Magic Formula preset
    from v0 {20, 35} m/s (22 stops); four Burckhardt surface changes from 30 m/s (dry
    asphalt to snow after 25 m, snow to dry asphalt after 15 m, wet asphalt to ice after
    20 m, dry cobblestone to wet asphalt after 20 m); 3 % wheel-speed noise on Burckhardt
    wet asphalt and snow from 35 m/s (``tau_mu`` = 50 ms); the hydraulic brake modulator
    (``actuator="hydraulic"``, :mod:`envs.actuator`) on Burckhardt dry asphalt and snow
    from 35 m/s. Every episode may last ``SURFACES_MAX_TIME``."""
    limit = {"max_time": SURFACES_MAX_TIME}
    out = [Scenario(f"{model}_{preset}_v{v0:g}", model, 1.0, v0, surface=preset, **limit)
           for model in SURFACE_MODELS for preset in surfaces(model) for v0 in (20.0, 35.0)]
    for first, change_m, second in (("dry_asphalt", 25.0, "snow"),
                                    ("snow", 15.0, "dry_asphalt"),
                                    ("wet_asphalt", 20.0, "ice"),
                                    ("dry_cobblestone", 20.0, "wet_asphalt")):
        out.append(Scenario(f"burckhardt_{first}_to_{second}", "burckhardt", 1.0, 30.0,
                            surface=((0.0, first), (change_m, second)), **limit))
    for preset in ("wet_asphalt", "snow"):
        out.append(Scenario(f"burckhardt_{preset}_noise3", "burckhardt", 1.0, 35.0,
                            OMEGA_NOISE, NOISE_OBSERVER, surface=preset, **limit))
    for preset in ("dry_asphalt", "snow"):
        out.append(Scenario(f"burckhardt_{preset}_hydraulic", "burckhardt", 1.0, 35.0,
                            surface=preset, actuator="hydraulic", **limit))
    return out


DEMO_SCENARIOS = (  # names in standard_suite and surfaces_suite
    *(f"{model}_{road}" for model in SEED_MODELS
      for road in ("theta1_v40", "theta4_v40", "dry_to_icy")),
    "parameter_based_noise3",
    "burckhardt_dry_cobblestone_v20", "burckhardt_snow_v35", "magic_formula_dry_v35",
    "magic_formula_ice_v20", "burckhardt_dry_asphalt_to_snow",
    "burckhardt_dry_asphalt_hydraulic",
)


def demo_suite() -> list[Scenario]:
    """Both suites in brief, for the demo (16 stops, ``DEMO_SCENARIOS``): from
    ``standard`` theta 1 and 4 from 40 m/s and the dry-to-icy road of each seed model and
    the parameter-based 3 % noise stop; from ``surfaces`` Burckhardt dry cobblestone
    (20 m/s) and snow (35 m/s), Magic Formula dry (35 m/s) and ice (20 m/s), dry asphalt
    to snow, and the hydraulic modulator on dry asphalt."""
    named = {s.name: s for s in (*standard_suite(), *surfaces_suite())}
    return [named[name] for name in DEMO_SCENARIOS]


SUITES = {"standard": standard_suite, "quick": quick_suite, "surfaces": surfaces_suite,
          "demo": demo_suite}


def get_suite(name: str) -> list[Scenario]:
    try:
        return SUITES[name]()
    except KeyError:
        raise ValueError(f"unknown suite {name!r}; valid: {sorted(SUITES)}") from None


_V_GRID = 240  # speed points at which mu_star is computed (peak search)
_V_FINE = 20_000  # speed points of the road-profile integration (interpolated mu_star)
LOCK_SLIP = default_config()["lock_slip"]  # the env's default ABS limit on the slip


@lru_cache(maxsize=256)
def _mu_star_grid(model_name: str, surface: str | None, theta: float, v0: float,
                  v_stop: float, max_slip: float) -> tuple:
    """``(v, slip_star(v), mu_star(v))`` on ``_V_GRID`` speeds from ``v_stop`` to ``v0``:
    the peak of the steady-state curve over slip in ``[0, max_slip]`` of ``model_name``
    (with the coefficients of preset ``surface``, if given) on road ``theta``. Below
    ``max_slip`` 1 it reuses the whole curve's peak wherever that lies at most at
    ``max_slip`` (the maximum over ``[0, 1]`` is then the one over ``[0, max_slip]``)."""
    model = make_friction_model(model_name, **({} if surface is None else {"surface": surface}))
    if max_slip == 1.0:
        v = np.linspace(v_stop, v0, _V_GRID)
        slip, mu = model.peaks(v, theta)
        return v, slip, mu
    v, slip, mu = _mu_star_grid(model_name, surface, theta, v0, v_stop, 1.0)
    beyond = np.flatnonzero(slip > max_slip)
    slip, mu = slip.copy(), mu.copy()
    slip[beyond], mu[beyond] = model.peaks(v[beyond], theta, max_slip)
    return v, slip, mu


def _pieces(scenario: Scenario) -> tuple[tuple[float, ...], tuple[tuple, ...]]:
    """The road as pieces over distance: their starts [m] (every start of the theta
    profile and of the surface profile) and per piece ``(surface preset or None, theta)``."""
    theta = (RoadProfile(scenario.theta).pieces if isinstance(scenario.theta, tuple)
             else ((0.0, float(scenario.theta)),))
    surface = (SurfaceProfile(scenario.surface).pieces if isinstance(scenario.surface, tuple)
               else ((0.0, scenario.surface),))
    starts = sorted({d for d, _ in theta} | {d for d, _ in surface})

    def at(pieces, distance):
        return [value for start, value in pieces if start <= distance][-1]

    return tuple(starts), tuple((at(surface, d), at(theta, d)) for d in starts)


@lru_cache(maxsize=1024)
def _ideal(model_name: str, starts: tuple[float, ...], keys: tuple[tuple, ...], v0: float,
           v_stop: float, max_slip: float) -> float:
    """:func:`ideal_distance` [m] of the road of :func:`_pieces` (``starts``, ``keys``)."""
    veh = VehicleParams()
    g, drag = veh.g, veh.sigma_v * veh.g
    if len(set(keys)) == 1:  # one road: the trapezoid rule on the mu_star grid
        v, _, mu = _mu_star_grid(model_name, *keys[0], v0, v_stop, max_slip)
        f = v / (g * mu + drag * v)
        return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(v)))
    v_fine = np.linspace(v_stop, v0, _V_FINE)  # mu_star is smooth in v
    dxdv = {}
    for key in set(keys):
        v, _, mu = _mu_star_grid(model_name, *key, v0, v_stop, max_slip)
        dxdv[key] = v_fine / (g * np.interp(v_fine, v, mu) + drag * v_fine)
    bounds = np.asarray(starts[1:] + (np.inf,))
    x, k = 0.0, _V_FINE - 1  # from v0 down: distance so far, index of the current speed
    while k > 0:
        piece = int(np.searchsorted(bounds, x, side="right"))  # the piece at distance x
        f = dxdv[keys[piece]]
        steps = 0.5 * (f[k:0:-1] + f[k - 1::-1]) * (v_fine[k:0:-1] - v_fine[k - 1::-1])
        before = x + np.concatenate(([0.0], np.cumsum(steps)[:-1]))  # x at each step's start
        n = int(np.searchsorted(before, bounds[piece], side="left"))  # steps on this piece
        x = float(before[n - 1] + steps[n - 1])
        k -= n
    return x


def ideal_distance(scenario: Scenario, v_stop: float = 0.5,
                   max_slip: float = LOCK_SLIP) -> float:
    """The ABS ideal: distance [m] from ``v0`` to ``v_stop`` [m/s] with the steady-state
    peak friction ``mu_star(v)`` over slip in ``[0, max_slip]`` at every speed (docs/model.md
    8), ``d = integral of v/(g*mu_star(v) + sigma_v*g*v) dv``. ``mu_star`` is that of
    the road's theta and, on the surface models, of its preset's coefficients. On a
    profile (of theta, of surfaces or both) ``dx/dv`` is integrated from ``v0`` down by
    the trapezoid rule on ``_V_FINE`` speeds, each step on the piece at the distance
    travelled before it. ``max_slip`` is the env's ``lock_slip`` (0.5 by default); 1
    gives :func:`locked_ideal_distance`."""
    if not 0.0 < max_slip <= 1.0:
        raise ValueError(f"max_slip must be in (0, 1], got {max_slip!r}")
    starts, keys = _pieces(scenario)
    return _ideal(scenario.friction_model, starts, keys, float(scenario.v0), float(v_stop),
                  float(max_slip))


def locked_ideal_distance(scenario: Scenario, v_stop: float = 0.5) -> float:
    """The unconstrained ideal: :func:`ideal_distance` over the whole curve (slip up to 1,
    the locked wheel). For dynamic LuGre, whose steady state peaks at lock, it is the
    locked-wheel stop, which no ABS may use."""
    return ideal_distance(scenario, v_stop, max_slip=1.0)
