"""The environment's configuration: one validated default, overridable at ``make`` time
and per episode through ``reset(options=...)`` (highway-env style, but strict: an unknown
or misspelt key is an error), and per car of a batch in the ``CAR_KEYS``.

Everything a batch takes comes from here: :func:`resolve_config` (one config),
:func:`episode_config` (a reset's options on top) and :func:`configs_of_cars` (one per
car).
"""

from __future__ import annotations

import math
from typing import Any

from observer.params import OBSERVER_FIELDS, ObserverParams

from .actions import check_action_mode
from .actuator import ACTUATOR_KEYS, resolve_actuator
from .friction.base import FrictionModel
from .friction.registry import FRICTION_MODELS, SURFACE_MODELS, resolve_friction_model, surfaces
from .observation import OBSERVATION_MODES
from .peak_estimator import resolve_peak_estimator
from .road import RandomSurface, SurfaceProfile, parse_theta

DEFAULT_PHYSICS_DT = 5e-4  # [s] physics sub-step (also the Simulator's default)
DEFAULT_CONTROL_DT = 5e-3  # [s] control period (also the Simulator's default)
DEFAULT_V_STOP = 0.5  # [m/s] stopping speed: the car is frozen there
MAX_EPISODE_TIME = 30.0  # [s] registered time limit: covers a 40 m/s stop at theta = 5
# The config keys that may differ from car to car of one batch; every other key is shared.
CAR_KEYS = ("theta", "surface", "v0", "omega_noise", "observer", "v_hat0_offset",
            "omega_hat0_offset")


def default_config() -> dict[str, Any]:
    """The default configuration of ``QuarterCarBraking-v0`` (a fresh dict)."""
    return {
        "friction_model": "lugre_pseudo_static",  # name or FrictionModel instance
        "theta": (1.0, 4.0),  # number, (low, high) sampled per episode, or road profile
        "surface": None,  # surface models: preset, [(distance_m, preset), ...], presets, "random"
        "v0": (25.0, 40.0),  # [m/s] number or (low, high); the wheel starts free rolling
        "control_dt": DEFAULT_CONTROL_DT,  # [s] agent period
        "physics_dt": DEFAULT_PHYSICS_DT,  # [s] physics sub-step
        "v_stop": DEFAULT_V_STOP,  # [m/s] the episode terminates there
        "p_max": 8000.0,  # [psi] pressure at action +1; locks every model for theta >= 0.5
        "action_mode": "pressure",  # "pressure", "pressure_rate" or "valve" (envs.actions)
        "max_pressure_step": 0.05,  # pressure_rate: largest move per period, share of p_max
        "actuator": "ideal",  # brake modulator: "ideal" or "hydraulic" (envs.actuator)
        "actuator_tau": None,  # [s] first-order brake lag (None: the actuator's default)
        "actuator_delay": None,  # [s] dead time (hydraulic only; None: its default)
        "build_rate": None,  # [psi/s] fastest pressure rise (hydraulic only)
        "dump_rate": None,  # [psi/s] fastest pressure fall (hydraulic only)
        "omega_noise": 0.0,  # wheel-speed noise std as a fraction of |omega|
        "observer": {},  # ObserverParams overrides: alpha, K, delta, tau_eq, tau_mu
        "v_hat0_offset": 0.0,  # [m/s] observer's initial speed error (paper: +10)
        "omega_hat0_offset": 0.0,  # [rad/s] observer's initial wheel-speed error (paper: +31)
        "lock_slip": 0.5,  # slip above which the wheel counts as locked
        "reward_distance_weight": 1.0,  # weight of -(distance this step)/(v0^2/(2g))
        "reward_lock_weight": 1.0,  # weight of -(seconds this step with slip > lock_slip)
        "reward_pressure_rate_weight": 0.0,  # weight of -|change of pressure|/p_max
        "reward_energy_weight": 0.0,  # weight of (v_prev^2 - v^2)/v0^2 (shaping, sums to ~1)
        "v_scale": 40.0,  # [m/s] speed scale of the observation
        "observation": "estimates",  # or "truth": the true mu, v, slip in the same slots
        "peak_estimator": None,  # None, "rls", "learned" or a PeakEstimator (envs.peak_estimator)
    }


_POSITIVE = ("control_dt", "physics_dt", "v_stop", "p_max", "v_scale")
_NONNEGATIVE = (
    "omega_noise", "reward_distance_weight", "reward_lock_weight",
    "reward_pressure_rate_weight", "reward_energy_weight",
)
_FINITE = ("v_hat0_offset", "omega_hat0_offset")


def _number(key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"config key {key!r} must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"config key {key!r} must be finite, got {value!r}")
    return value


def _speed(key: str, value, v_stop: float):
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"config key {key!r} range must be (low, high), got {value!r}")
        low, high = (_number(key, x) for x in value)
        if not v_stop < low <= high:
            raise ValueError(
                f"config key {key!r} range must satisfy v_stop ({v_stop}) < low <= high, "
                f"got {value!r}"
            )
        return (low, high)
    v = _number(key, value)
    if v <= v_stop:
        raise ValueError(f"config key {key!r} must exceed v_stop ({v_stop} m/s), got {value!r}")
    return v


def _surface(value, model: FrictionModel):
    """None, a preset name of ``model``, a :class:`SurfaceProfile` of them, a tuple of
    them (one drawn per episode) or a :class:`RandomSurface` (``"random"``: its
    defaults)."""
    if value is None:
        return None
    presets = surfaces(model)
    if not presets:
        raise ValueError(
            f"config key 'surface' needs a friction model with surface presets "
            f"{list(SURFACE_MODELS)}; {model.name!r} has none, got {value!r}"
        )
    allowed = (
        f"None, a surface preset of {model.name!r} ({list(presets)}), a sequence of "
        f"(distance_m, preset) pieces, a sequence of presets to sample from, \"random\" "
        f"or a RandomSurface"
    )
    if isinstance(value, str) and value == "random" and value not in presets:
        value = RandomSurface()
    if isinstance(value, RandomSurface):
        unknown = [name for name in value.presets or () if name not in presets]
        if unknown:
            raise ValueError(
                f"config key 'surface': unknown preset(s) {unknown} in {value!r}; valid "
                f"surfaces of {model.name!r}: {list(presets)}"
            )
        return value
    if isinstance(value, str):
        if value not in presets:
            raise ValueError(f"config key 'surface' must be {allowed}, got {value!r}")
        return value
    if isinstance(value, (tuple, list)) and value and all(isinstance(p, str) for p in value):
        unknown = [name for name in value if name not in presets]
        if unknown:
            raise ValueError(
                f"config key 'surface': unknown preset(s) {unknown} in {value!r}; valid "
                f"surfaces of {model.name!r}: {list(presets)}"
            )
        return tuple(value)  # sampled uniformly at each reset
    if isinstance(value, SurfaceProfile):
        profile = value
    elif (
        isinstance(value, (tuple, list))
        and value
        and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in value)
    ):
        try:
            profile = SurfaceProfile(tuple(tuple(p) for p in value))
        except (TypeError, ValueError) as err:
            raise ValueError(f"config key 'surface': {err}") from None
    else:
        raise ValueError(f"config key 'surface' must be {allowed}, got {value!r}")
    unknown = [name for name in profile.names if name not in presets]
    if unknown:
        raise ValueError(
            f"config key 'surface': unknown preset(s) {unknown} in {value!r}; valid "
            f"surfaces of {model.name!r}: {list(presets)}"
        )
    return profile


def resolve_config(overrides: dict | None = None, base: dict | None = None) -> dict[str, Any]:
    """``base`` (default: :func:`default_config`) updated with ``overrides``, validated.

    Returns a new dict whose ``friction_model`` is a :class:`FrictionModel` instance,
    ``theta`` a float, ``(low, high)`` or :class:`RoadProfile`, ``surface`` None, a
    preset name, a :class:`SurfaceProfile`, a tuple of preset names (one drawn per
    episode) or a :class:`RandomSurface`, ``v0`` a float or range, and ``observer``
    an :class:`ObserverParams`. Every invalid entry raises ``ValueError``
    (``TypeError`` for a wrong kind of object) naming the key, the value and what is
    allowed."""
    config = dict(default_config() if base is None else base)
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(default_config()))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; valid keys: {sorted(default_config())}")
    if overrides.get("actuator", config["actuator"]) != config["actuator"]:
        config.update(dict.fromkeys(ACTUATOR_KEYS))  # a new actuator brings its defaults
    config.update(overrides)
    for key in _POSITIVE:
        config[key] = _number(key, config[key])
        if config[key] <= 0:
            raise ValueError(f"config key {key!r} must be > 0, got {config[key]!r}")
    for key in _NONNEGATIVE:
        config[key] = _number(key, config[key])
        if config[key] < 0:
            raise ValueError(f"config key {key!r} must be >= 0, got {config[key]!r}")
    for key in _FINITE:
        config[key] = _number(key, config[key])
    config.update(resolve_actuator(config))
    check_action_mode(config)
    step = _number("max_pressure_step", config["max_pressure_step"])
    if not 0 < step <= 1:
        raise ValueError(f"config key 'max_pressure_step' must be in (0, 1], got {step!r}")
    config["max_pressure_step"] = step
    lock_slip = _number("lock_slip", config["lock_slip"])
    if not 0 < lock_slip <= 1:
        raise ValueError(f"config key 'lock_slip' must be in (0, 1], got {lock_slip!r}")
    config["lock_slip"] = lock_slip
    n_sub = round(config["control_dt"] / config["physics_dt"])
    if n_sub < 1 or abs(n_sub * config["physics_dt"] - config["control_dt"]) > 1e-9:
        raise ValueError(
            f"config key 'control_dt' ({config['control_dt']}) must be a whole multiple of "
            f"'physics_dt' ({config['physics_dt']})"
        )
    delay_steps = round(config["actuator_delay"] / config["physics_dt"])
    if abs(delay_steps * config["physics_dt"] - config["actuator_delay"]) > 1e-9:
        raise ValueError(
            f"config key 'actuator_delay' ({config['actuator_delay']}) must be a whole "
            f"multiple of 'physics_dt' ({config['physics_dt']})"
        )
    model = config["friction_model"]
    if isinstance(model, str) and model not in FRICTION_MODELS:
        raise ValueError(
            f"config key 'friction_model' must be one of {sorted(FRICTION_MODELS)} or a "
            f"FrictionModel instance, got {model!r}"
        )
    if not isinstance(model, (str, FrictionModel)):
        raise TypeError(
            f"config key 'friction_model' must be a registered name or a FrictionModel "
            f"instance, got {model!r}"
        )
    config["friction_model"] = resolve_friction_model(model)
    config["theta"] = parse_theta(config["theta"])
    config["surface"] = _surface(config["surface"], config["friction_model"])
    config["v0"] = _speed("v0", config["v0"], config["v_stop"])
    observer = config["observer"]
    if isinstance(observer, ObserverParams):
        pass
    elif isinstance(observer, dict):
        bad = sorted(set(observer) - set(OBSERVER_FIELDS))
        if bad:
            raise ValueError(
                f"config key 'observer' has unknown entries {bad}; valid: {list(OBSERVER_FIELDS)}"
            )
        try:
            observer = ObserverParams(**observer)
        except (TypeError, ValueError) as err:
            raise ValueError(f"config key 'observer': {err}") from None
    else:
        raise TypeError(f"config key 'observer' must be a dict or ObserverParams, got {observer!r}")
    config["observer"] = observer
    if config["observation"] not in OBSERVATION_MODES:
        raise ValueError(
            f"config key 'observation' must be one of {list(OBSERVATION_MODES)}, got "
            f"{config['observation']!r}"
        )
    config["peak_estimator"] = resolve_peak_estimator(config["peak_estimator"],
                                                      config["lock_slip"])
    return config


def episode_config(options: dict | None, base: dict) -> dict:
    """The config of the episodes a reset starts: the resolved ``base`` with the reset
    ``options`` resolved on top, or ``base`` itself (the same dict) without options."""
    return resolve_config(options, base=base) if options else base


def check_cars(cars, n: int) -> list[dict] | None:
    """``cars`` (None, or ``n`` dicts of per-car overrides with keys in ``CAR_KEYS``) as a
    list; a ``ValueError`` names what is wrong."""
    if cars is None:
        return None
    cars = list(cars)
    if len(cars) != n or not all(isinstance(c, dict) for c in cars):
        raise ValueError(f"cars must be {n} dicts of per-car overrides (one per car), got "
                         f"{len(cars)} entries")
    for i, car in enumerate(cars):
        bad = sorted(set(car) - set(CAR_KEYS))
        if bad:
            raise ValueError(f"cars[{i}] has key(s) {bad} that cannot differ from car to car; "
                             f"allowed: {list(CAR_KEYS)}")
    return cars


def configs_of_cars(cars: list[dict] | None, base: dict, options: dict | None = None):
    """What a batch takes (:class:`envs.batch.BrakingBatch`): :func:`episode_config` of
    ``base`` and ``options`` when ``cars`` (from :func:`check_cars`) is None, else one
    resolved config per car, ``base`` with the car's overrides, then ``options`` (equal
    overrides resolve once, to one shared dict)."""
    if cars is None:
        return episode_config(options, base)
    distinct: dict[str, dict] = {}
    configs = []
    for car in cars:
        key = repr(sorted(car.items()))
        if key not in distinct:
            distinct[key] = episode_config(options, resolve_config(car, base=base))
        configs.append(distinct[key])
    return configs
