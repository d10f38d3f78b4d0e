"""How the network's action becomes the env's action: one adapter per kind, chosen by name
from :data:`ADAPTERS` (a new kind is one :class:`Adapter` subclass and
:func:`register_adapter`).

* ``direct`` (:class:`DirectAdapter`): the env's own action passes through (the pressure,
  or the valves ``Discrete(3)``: 0 dump, 1 hold, 2 build, for a categorical head).
* ``rate`` (:class:`RateAdapter`): ``u`` in [-1, 1] moves the commanded pressure from the
  applied one (observation entry 4, ``P_applied / p_max``) by at most ``max_step`` of
  ``p_max`` per control period, like the build and dump valves of a modulator (the env's
  own ``pressure_rate`` map, :mod:`envs.actions`)::

      P_cmd / p_max = clip(P_applied / p_max + max_step * u, 0, 1)

  Exploration noise then jitters the pressure around its value instead of jumping
  across the whole range (which locks the wheel at once).
* ``residual`` (:class:`ResidualAdapter`): ``u`` nudges the slip target of the extremum
  seeker ``peak_seeking`` (:class:`agents.controllers.PeakSeeking`, default parameters,
  ``tau_mu`` 0: the policy does not know the env's observer). Every period the seeker
  first updates its slope estimate with the observation; the network also sees two of
  its values (``FEATURES``)::

      seeker_target  (target - 0.2) / 0.1    the slip target before the dither,
      seeker_climb   clip(b / scale, -1, 1)  the normalised slope it climbs,

  then ``target += gain*dt*climb + rate*dt*u`` within ``[s_min, s_max = lock_slip -
  slip_margin]`` (``rate`` [1/s]), and the seeker's PI brakes to ``clip(target +
  offset*u, s_min, s_max)`` plus the dither (``offset`` [-], not kept). ``u = 0`` is
  ``peak_seeking`` itself, so a fresh policy (SB3 starts its action mean near 0) stops
  as the seeker does; the nudge, a state, lasts (the seeker climbs on from where the
  agent puts it), the offset shapes the transients only (the seeker's climb cancels a
  lasting one). In the env's valve mode the residual is discrete: ``a`` in
  ``Discrete(3)`` is ``u = a - 1``, and the seeker's pressure reaches the valves through
  :func:`envs.actions.valve_action` with a period's build and dump ``valve_steps`` [psi];
  ``a = 1`` is ``peak_seeking`` in the valve mode to the bit.

* ``estimate_residual`` (:class:`EstimateResidualAdapter`): ``u`` offsets the slip target
  of ``peak_estimate_tracking`` (:class:`agents.controllers.PeakEstimateTracking`, default
  parameters), which follows the peak estimator's ``lambda_star_hat`` (the env needs a
  ``peak_estimator``): its PI tracks ``clip(target + offset*u, S_MIN, s_max)`` plus the
  dither; ``u = 0`` is ``peak_estimate_tracking`` itself. The network sees the
  observation with the estimator's slots (no extra features). In the valve mode, as for
  ``residual``, ``a = u + 1`` in ``Discrete(3)``.

An adapter holds its settings (``to_dict``) and, for the kinds with memory
(``has_memory``), per-row state that :meth:`Adapter.reset` clears where a row's episode
begins; each consumer (a policy, a training VecEnv) works on its own :meth:`Adapter.fresh`
copy. Kinds that offer warm start (:mod:`train.warm_start`) name the controllers they
take as an expert (``experts``) and give its action in the network's action space
(:meth:`Adapter.expert`).
"""

from __future__ import annotations

import math

import numpy as np
from gymnasium import spaces

from envs.actions import (
    ACTION_MODES,
    MODE_PRESSURE_RATE,
    VALVE_HOLD,
    action_space,
    box_action,
    check_valves,
    commands,
    rate_action,
    valve_action,
    valve_steps,
)
from envs.config import resolve_config
from envs.control_period import OBS_PRESSURE

from .controllers import (
    CONTROLLERS,
    PeakEstimateTracking,
    PeakSeeking,
    PeakTrackingOracle,
    make_controller,
)

TARGET_CENTER, TARGET_SPREAD = 0.2, 0.1  # [-] the seeker_target feature's affine map
FEATURES = ("seeker_target", "seeker_climb")  # what a residual agent sees besides the obs


def check_number(name: str, value, ok, allowed: str) -> float:
    """``value`` as a float when it is a finite number (not a bool) with ``ok(value)``,
    else ``ValueError``: ``"<name> must be <allowed>, got <value>"``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
        math.isfinite(value) and ok(value)
    ):
        raise ValueError(f"{name} must be {allowed}, got {value!r}")
    return float(value)


def pressure_action(observation: np.ndarray, rate: np.ndarray, max_step: float) -> np.ndarray:
    """The env's pressure action ``2*P_cmd/p_max - 1`` (float32, shape (N, 1) or (1,))
    for rate actions ``rate`` in [-1, 1] (clipped) at ``observation``."""
    obs = np.asarray(observation, dtype=np.float64)
    u = np.asarray(rate, dtype=np.float64).reshape(-1)
    level = commands(MODE_PRESSURE_RATE, u, obs[..., OBS_PRESSURE].reshape(-1), 1.0, max_step)
    return box_action(level, 1.0).reshape(obs.shape[:-1] + (1,))  # P_cmd/p_max as an action


class Adapter:
    """Base of the adapters (module doc). A subclass sets ``kind`` (its registry name)
    and implements ``action_space``, :meth:`to_env`, :meth:`to_dict`, :meth:`from_dict`
    and :meth:`from_config`; one with memory or features overrides :meth:`reset` and
    :meth:`features`, one with an expert ``experts`` and :meth:`expert`."""

    kind = ""
    action_mode = "pressure"  # the env action mode its actions are for (envs.actions)
    has_memory = False  # True: per-row state, cleared by reset()
    feature_bounds = np.zeros(0, dtype=np.float32)  # |feature| at most, per feature
    experts: tuple[str, ...] = ()  # the controllers warm start may take as the expert

    @property
    def action_space(self) -> spaces.Space:
        """What the network outputs."""
        raise NotImplementedError

    def reset(self, starts: np.ndarray) -> None:
        """Forget the memory of the rows where ``starts`` (bool (N,)) is True: their
        episode begins at the next observation."""

    def features(self, obs: np.ndarray) -> np.ndarray:
        """The extra network inputs at the env's observations ``obs`` (N, 5): float32
        (N, len(feature_bounds))."""
        return np.zeros((obs.shape[0], 0), dtype=np.float32)

    def to_env(self, obs: np.ndarray, action) -> np.ndarray:
        """The env's actions for the network's ``action`` at the env's observations
        ``obs`` (N, 5), after :meth:`features` has seen them."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        raise NotImplementedError

    @classmethod
    def from_dict(cls, data: dict) -> Adapter:
        raise NotImplementedError

    @classmethod
    def from_config(cls, keys: dict, config: dict) -> Adapter:
        """The adapter of the hyperparameter file's interface ``keys`` (less ``kind``,
        ``scale_observations`` and ``history``) for the env's resolved ``config``."""
        raise NotImplementedError

    def fresh(self) -> Adapter:
        """A copy with the same settings and no memory."""
        return type(self).from_dict(self.to_dict())

    def check_expert(self, controller: str) -> None:
        """A ``ValueError`` when ``controller`` is not one of ``experts``."""
        if controller not in self.experts:
            offered = (f"one of {list(self.experts)}" if self.experts
                       else f"none: kind {self.kind!r} offers no expert")
            raise ValueError(f"warm_start controller of interface kind {self.kind!r} must be "
                             f"{offered}, got {controller!r}")

    def expert(self, controller: str, groups_env):
        """``controller``'s action in the network's action space, ``(raw observations,
        episode starts) -> actions (N, 1)``, on the cars of the braking VecEnv
        ``groups_env`` (:class:`agents.mixed_vec_env.MixedBrakingVecEnv`) that this
        adapter drives (:meth:`check_expert` first)."""
        self.check_expert(controller)
        return self._expert(controller, groups_env)

    def _expert(self, controller: str, groups_env):
        raise NotImplementedError

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.to_dict() == self.to_dict()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.to_dict()})"


ADAPTERS: dict[str, type[Adapter]] = {}


def register_adapter(cls: type[Adapter]) -> type[Adapter]:
    """Add ``cls`` to :data:`ADAPTERS` under its ``kind`` (usable as a decorator); a
    ``ValueError`` when it is no :class:`Adapter`, or its kind is empty or taken."""
    if not (isinstance(cls, type) and issubclass(cls, Adapter)):
        raise ValueError(f"register_adapter takes an Adapter subclass, got {cls!r}")
    if not isinstance(cls.kind, str) or not cls.kind:
        raise ValueError(f"register_adapter: {cls.__name__}.kind must be a non-empty string, "
                         f"got {cls.kind!r}")
    if ADAPTERS.get(cls.kind, cls) is not cls:
        raise ValueError(f"register_adapter: kind {cls.kind!r} is taken by "
                         f"{ADAPTERS[cls.kind].__name__}")
    ADAPTERS[cls.kind] = cls
    return cls


def adapter_class(kind) -> type[Adapter]:
    """The adapter class of ``kind``; a ``ValueError`` listing the registered kinds."""
    try:
        return ADAPTERS[kind]
    except (KeyError, TypeError):
        raise ValueError(f"unknown interface kind {kind!r}; valid: {sorted(ADAPTERS)}") from None


def check_keys(kind: str, keys: dict, allowed: tuple[str, ...]) -> None:
    """A ``ValueError`` naming the keys of ``keys`` that interface ``kind`` does not take."""
    unknown = sorted(set(keys) - set(allowed))
    if unknown:
        raise ValueError(f"interface kind {kind!r} does not take {unknown}; its keys: "
                         f"{['kind', 'scale_observations', 'history', *allowed]}")


def check_mode(kind: str, config: dict, modes: tuple[str, ...]) -> str:
    """The env's ``action_mode`` when interface ``kind`` can drive it (one of ``modes``),
    else a ``ValueError`` naming both."""
    mode = config["action_mode"]
    if mode not in modes:
        raise ValueError(f"interface kind {kind!r} drives the env's action_mode "
                         f"{' or '.join(modes)}, got {mode!r}")
    return mode


@register_adapter
class DirectAdapter(Adapter):
    """The env's own action in ``action_mode``, passed through (the network still sees
    the scaled observations and their history)."""

    kind = "direct"

    def __init__(self, action_mode: str = "pressure") -> None:
        if action_mode not in ACTION_MODES:
            raise ValueError(f"direct interface action_mode must be one of "
                             f"{list(ACTION_MODES)}, got {action_mode!r}")
        self.action_mode = action_mode

    @property
    def action_space(self) -> spaces.Space:
        return action_space(self.action_mode)

    def to_env(self, obs, action):
        if self.action_mode == "valve":  # int64 (N,); the env checks the values
            return np.asarray(action).reshape(-1).astype(np.int64)
        return np.asarray(action, dtype=np.float32).reshape(-1, 1)

    def to_dict(self) -> dict:
        return {"action_mode": self.action_mode}

    @classmethod
    def from_dict(cls, data: dict) -> DirectAdapter:
        return cls(data["action_mode"])

    @classmethod
    def from_config(cls, keys: dict, config: dict) -> DirectAdapter:
        check_keys(cls.kind, keys, ())
        return cls(config["action_mode"])


@register_adapter
class RateAdapter(Adapter):
    """Rate actions (module doc): ``max_step`` of ``p_max`` per period at ``|u| = 1``."""

    kind = "rate"
    experts = tuple(CONTROLLERS)

    def __init__(self, max_step: float) -> None:
        self.max_step = check_number("rate interface max_step", max_step,
                                     lambda x: 0 < x <= 1, "a number in (0, 1]")

    @property
    def action_space(self) -> spaces.Space:
        return action_space("pressure")

    def to_env(self, obs, action):
        return pressure_action(obs, action, self.max_step)

    def to_dict(self) -> dict:
        return {"max_step": self.max_step}

    @classmethod
    def from_dict(cls, data: dict) -> RateAdapter:
        return cls(data["max_step"])

    @classmethod
    def from_config(cls, keys: dict, config: dict) -> RateAdapter:
        check_keys(cls.kind, keys, ("max_step",))
        check_mode(cls.kind, config, ("pressure",))
        if "max_step" not in keys:
            raise ValueError("interface kind 'rate' needs max_step (a share of p_max per "
                             "control period, in (0, 1])")
        return cls(keys["max_step"])

    def _expert(self, controller, groups_env):
        """The controller's pressure as a rate action:
        ``u = clip((P_controller - P_applied) / (max_step * p_max), -1, 1)``."""
        pi = make_controller(controller, groups_env.groups[0])  # p_max, control_dt: shared

        def rate(raw, starts):
            level = pi.pressures(raw, episode_start=starts) / pi.p_max
            return rate_action(level, raw[:, OBS_PRESSURE], 1.0, self.max_step)

        return rate


def check_valve_steps(steps) -> tuple[float, float] | None:
    """``steps`` (a period's build and dump [psi], both > 0) as a float pair, or None;
    else ``ValueError`` naming the value."""
    if steps is None:
        return None
    if isinstance(steps, (list, tuple)) and len(steps) == 2:
        return tuple(check_number("valve_steps", x, lambda v: v > 0, "two numbers > 0 [psi]")
                     for x in steps)
    raise ValueError(f"valve_steps must be two numbers > 0 [psi], got {steps!r}")


class TargetResidual(Adapter):
    """What the residual kinds share: the network's action as a residual ``u`` in
    [-1, 1] (on the valves ``a = u + 1`` in ``Discrete(3)``), and a controller's pressure
    as the env's action (a pressure action, or with ``valve_steps`` valve actions).
    A subclass sets ``action_mode``, ``valve_steps`` and ``p_max``."""

    @property
    def action_space(self) -> spaces.Space:
        return action_space(self.action_mode)

    def residual(self, action) -> np.ndarray:
        """The residual ``u`` in [-1, 1] of the network's ``action``: clipped, or on the
        valves the class minus one."""
        u = np.asarray(action, dtype=np.float64).reshape(-1)
        if self.valve_steps is None:
            return np.clip(u, -1.0, 1.0)
        check_valves(u[:, None])
        return u - VALVE_HOLD

    def env_action(self, rows: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        """The env's actions for the pressures [psi] in ``[0, p_max]`` at the
        observations ``rows``: pressure actions or, on the valves, valve actions."""
        if self.valve_steps is None:
            return box_action(pressure, self.p_max)
        return valve_action(pressure, rows[:, OBS_PRESSURE] * self.p_max, *self.valve_steps)


@register_adapter
class ResidualAdapter(TargetResidual):
    """Residual actions on ``peak_seeking`` (module doc): a nudge of ``rate`` [1/s] and an
    offset ``offset`` [-] at ``u = 1``, for a car of ``p_max`` [psi], ``control_dt`` [s]
    and ``lock_slip`` [-]; on the valves when ``valve_steps`` (build, dump [psi per
    period]) is given."""

    kind = "residual"
    has_memory = True  # the seeker's state
    feature_bounds = np.array([3.0, 1.0], dtype=np.float32)  # |seeker_target| <= 2.5
    experts = ("peak_tracking_oracle", "peak_seeking")

    def __init__(self, rate: float, offset: float, p_max: float, control_dt: float,
                 lock_slip: float, valve_steps=None) -> None:
        self.rate = check_number("residual interface rate", rate, lambda x: x > 0,
                                 "a number > 0 [1/s]")
        self.offset = check_number("residual interface offset", offset,
                                   lambda x: 0 <= x < 0.5, "a number in [0, 0.5)")
        self.valve_steps = check_valve_steps(valve_steps)
        self.action_mode = "pressure" if self.valve_steps is None else "valve"
        self.p_max, self.dt, self.lock_slip = float(p_max), float(control_dt), float(lock_slip)
        config = resolve_config({"p_max": self.p_max, "control_dt": self.dt,
                                 "lock_slip": self.lock_slip})
        self.seeker = PeakSeeking(config)

    def reset(self, starts):
        self.seeker.clear(starts)

    def features(self, obs):
        """``FEATURES`` after the seeker has seen ``obs``."""
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        climb = self.seeker.observe(rows)
        target = (self.seeker.target - TARGET_CENTER) / TARGET_SPREAD
        return np.column_stack([target, climb]).astype(np.float32)

    def to_env(self, obs, action):
        """The targets moved by ``rate*dt*u``, then the PI to the target plus
        ``offset*u``: pressure actions or, on the valves, valve actions."""
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        u = self.residual(action)
        return self.env_action(rows, self.seeker.track(rows, self.rate * self.dt * u,
                                                       self.offset * u))

    def to_dict(self) -> dict:
        return {"rate": self.rate, "offset": self.offset, "p_max": self.p_max,
                "control_dt": self.dt, "lock_slip": self.lock_slip,
                "valve_steps": None if self.valve_steps is None else list(self.valve_steps)}

    @classmethod
    def from_dict(cls, data: dict) -> ResidualAdapter:
        return cls(data["rate"], data["offset"], data["p_max"], data["control_dt"],
                   data["lock_slip"], data["valve_steps"])

    @classmethod
    def from_config(cls, keys: dict, config: dict) -> ResidualAdapter:
        check_keys(cls.kind, keys, ("rate", "offset"))
        mode = check_mode(cls.kind, config, ("pressure", "valve"))
        if "rate" not in keys:
            raise ValueError("interface kind 'residual' needs rate (the seeker's target "
                             "nudge at u = 1, [1/s], > 0)")
        return cls(keys["rate"], keys.get("offset", 0.0), config["p_max"],
                   config["control_dt"], config["lock_slip"],
                   valve_steps(config) if mode == "valve" else None)

    def _expert(self, controller, groups_env):
        """The nudge that moves the seeker's target to the truth of
        :class:`~agents.controllers.PeakTrackingOracle` (``peak_tracking_oracle``)::

            u = clip((s_best - target - gain*dt*climb) / (rate*dt), -1, 1)

        (the same ``u`` offsets the tracked target too), or ``u = 0`` (``peak_seeking``);
        on the valves the class ``rint(u) + 1``."""
        seeker = self.seeker
        step = self.rate * self.dt
        oracles = [PeakTrackingOracle(g) for g in groups_env.groups]

        def nudge(raw, starts):
            if controller == "peak_seeking":
                return np.zeros((raw.shape[0], 1))
            best = np.concatenate([oracle.cars_best_slip() for oracle in oracles])
            best = np.minimum(best, seeker.s_max)
            own = seeker.gain * seeker.dt * seeker.climb
            return np.clip((best - seeker.target - own) / step, -1.0, 1.0)[:, None]

        if self.valve_steps is None:
            return nudge
        return lambda raw, starts: (np.rint(nudge(raw, starts)) + VALVE_HOLD).astype(np.int64)


@register_adapter
class EstimateResidualAdapter(TargetResidual):
    """Residual actions on ``peak_estimate_tracking`` (module doc): the tracked target's
    offset ``offset`` [-] at ``u = 1``, for a car of ``p_max`` [psi], ``control_dt`` [s]
    and ``lock_slip`` [-]; on the valves when ``valve_steps`` (build, dump [psi per
    period]) is given."""

    kind = "estimate_residual"
    has_memory = True  # the tracker's target, integrator and dither phase
    experts = ("peak_estimate_tracking",)

    def __init__(self, offset: float, p_max: float, control_dt: float, lock_slip: float,
                 valve_steps=None) -> None:
        self.offset = check_number("estimate_residual interface offset", offset,
                                   lambda x: 0 < x < 0.5, "a number in (0, 0.5)")
        self.valve_steps = check_valve_steps(valve_steps)
        self.action_mode = "pressure" if self.valve_steps is None else "valve"
        self.p_max, self.dt, self.lock_slip = float(p_max), float(control_dt), float(lock_slip)
        config = resolve_config({"p_max": self.p_max, "control_dt": self.dt,
                                 "lock_slip": self.lock_slip, "peak_estimator": "rls"})
        self.tracker = PeakEstimateTracking(config)

    def reset(self, starts):
        self.tracker.clear(starts)

    def to_env(self, obs, action):
        """The tracker's PI to its target plus ``offset*u``: pressure actions or, on the
        valves, valve actions."""
        rows = np.asarray(obs, dtype=np.float64).reshape(-1, obs.shape[-1])
        u = self.residual(action)
        return self.env_action(rows, np.clip(self.tracker.track(rows, self.offset * u), 0.0,
                                             self.p_max))

    def to_dict(self) -> dict:
        return {"offset": self.offset, "p_max": self.p_max, "control_dt": self.dt,
                "lock_slip": self.lock_slip,
                "valve_steps": None if self.valve_steps is None else list(self.valve_steps)}

    @classmethod
    def from_dict(cls, data: dict) -> EstimateResidualAdapter:
        return cls(data["offset"], data["p_max"], data["control_dt"], data["lock_slip"],
                   data["valve_steps"])

    @classmethod
    def from_config(cls, keys: dict, config: dict) -> EstimateResidualAdapter:
        check_keys(cls.kind, keys, ("offset",))
        mode = check_mode(cls.kind, config, ("pressure", "valve"))
        if config["peak_estimator"] is None:
            raise ValueError("interface kind 'estimate_residual' needs a peak estimator: set "
                             "env_kwargs peak_estimator (e.g. rls)")
        if "offset" not in keys:
            raise ValueError("interface kind 'estimate_residual' needs offset (the tracked "
                             "target's offset at u = 1, in (0, 0.5))")
        return cls(keys["offset"], config["p_max"], config["control_dt"], config["lock_slip"],
                   valve_steps(config) if mode == "valve" else None)

    def _expert(self, controller, groups_env):
        """``u = 0``: ``peak_estimate_tracking`` itself (the class 1 on the valves)."""
        if self.valve_steps is None:
            return lambda raw, starts: np.zeros((raw.shape[0], 1))
        return lambda raw, starts: np.full((raw.shape[0], 1), VALVE_HOLD, dtype=np.int64)
