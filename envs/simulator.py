"""Validating Python API over the compiled core: a batch of N braking quarter-cars with
their sliding-mode observers.

>>> sim = Simulator("parameter_based", n=2)
>>> sim.reset(v0=[30.0, 40.0])
>>> sim.step(pressure=[800.0, 900.0], theta=[1.0, 2.5])   # one control period
>>> sim.v, sim.mu_hat                                     # arrays of shape (2,)

The surface models take a preset per car: ``Simulator("burckhardt", n=2)`` and
``sim.step(900.0, surface=["dry_asphalt", "snow"])``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from observer.checks import check_nonnegative, check_positive
from observer.kernel import (
    E_Y,
    MU_HAT,
    N_OBS,
    NU,
    NU_EQ,
    OMEGA_HAT,
    OMEGA_MEAS,
    V_HAT,
    observer_constants,
)
from observer.params import ObserverParams

from . import core
from .config import DEFAULT_CONTROL_DT, DEFAULT_PHYSICS_DT, DEFAULT_V_STOP
from .control_period import SOURCES_STAMP, compile_notice, kernel_name, model_binding
from .friction.base import KERNEL_USER, N_SURFACE, FrictionModel
from .friction.presets import SurfaceFrictionModel
from .friction.registry import SURFACE_MODELS, resolve_friction_model
from .params import VehicleParams, check_count

DEFAULT_V_FINE = 2.0  # [m/s] below it each sub-step is split in ceil(v_fine/v) parts

_ENTRIES: dict[type, object] = {}
_CALLED: set[type] = set()  # the model classes whose entry has run (compiled or loaded)


def _entry(model_cls: type[FrictionModel]):
    """A compiled entry point with the model bound as constants (:func:`model_binding`).

    Calling the cached core with a compiled function as an argument costs ~30 us of
    argument typing per call; this small closure hides it. It is cached on disk for the
    built-in kernels (its constants are numbers), compiled once per process for a user
    model (its ``force`` cannot be pickled)."""
    if model_cls not in _ENTRIES:
        kid, force, has_state = model_binding(model_cls)
        stamp = SOURCES_STAMP

        @nb.njit(cache=force is None, **core.KERNEL_OPTIONS)
        def run(fp, veh, oc, plant, obs, pressure_cmd, theta, surface, noise, settings, st, ob):
            _ = stamp  # a value of the closure: part of numba's cache key
            core.advance_inline(
                kid,
                force,
                fp,
                has_state,
                veh,
                oc,
                plant,
                obs,
                pressure_cmd,
                theta,
                surface,
                noise,
                settings,
                st,
                ob,
            )

        _ENTRIES[model_cls] = run
    return _ENTRIES[model_cls]


def observer_constants_row(vehicle: VehicleParams, observer: ObserverParams, h: float):
    """:func:`observer.kernel.observer_constants` for step ``h`` [s], as an array."""
    g1, g2 = observer.gains(vehicle)
    op = np.array([g1, g2, observer.K, observer.delta, observer.tau_eq, observer.tau_mu])
    r_fn = vehicle.r * 0.25 * vehicle.m * vehicle.g
    return np.array(
        observer_constants(
            op, vehicle.r, 1.0 / vehicle.J, vehicle.sigma_v * vehicle.g, vehicle.sigma_w,
            vehicle.kb, vehicle.m, r_fn * (1.0 / vehicle.r), h,
        )
    )


def _batch(name: str, value, n: int, positive: bool = False, nonnegative: bool = False):
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} must be a scalar or have shape ({n},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and np.any(arr <= 0):
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonnegative and np.any(arr < 0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return arr


class Simulator:
    """N quarter-cars braking on roads ``theta`` with one friction model, each with its
    sliding-mode observer fed by the (optionally noisy) wheel speed.

    Parameters
    ----------
    friction_model : str or FrictionModel
        A registered name (``"lugre_dynamic"``, ``"lugre_pseudo_static"``,
        ``"parameter_based"``, ``"burckhardt"``, ``"magic_formula"``) or a model instance,
        user models included. The surface models (the last two) read their parameters
        per car from ``surface_params[n, N_SURFACE]``, which starts as the model's own
        and changes with ``surface=`` (a preset name per car) in :meth:`reset` and
        :meth:`step`.
    n : int
        Number of cars.
    vehicle : VehicleParams
    observer : ObserverParams
    control_dt : float
        [s] control period: pressure is held over one :meth:`step`.
    physics_dt : float
        [s] physics sub-step; ``control_dt`` must be a whole multiple of it.
    v_stop : float
        [m/s] stopping speed at which a car is frozen (slip is undefined at v = 0).
    actuator_tau : float
        [s] first-order lag of the applied pressure (0: applied at once).
    actuator_delay : float
        [s] dead time of the brake modulator (a whole multiple of ``physics_dt``; 0: none).
    build_rate, dump_rate : float
        [psi/s] fastest rise and fall of the applied pressure (inf: no limit); see
        :mod:`envs.actuator`.
    omega_noise : float
        Standard deviation of the wheel-speed measurement noise, as a fraction of
        ``|omega|`` (0: noise-free), drawn from ``rng`` at every sub-step.
    v_fine : float
        [m/s] speed below which each sub-step is split into ``ceil(v_fine/v)`` parts.
    """

    def __init__(
        self,
        friction_model="parameter_based",
        n: int = 1,
        *,
        vehicle: VehicleParams | None = None,
        observer: ObserverParams | None = None,
        control_dt: float = DEFAULT_CONTROL_DT,
        physics_dt: float = DEFAULT_PHYSICS_DT,
        v_stop: float = DEFAULT_V_STOP,
        actuator_tau: float = 0.0,
        actuator_delay: float = 0.0,
        build_rate: float = math.inf,
        dump_rate: float = math.inf,
        omega_noise: float = 0.0,
        v_fine: float = DEFAULT_V_FINE,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.model = resolve_friction_model(friction_model)
        self.n = check_count("n", n)
        self.vehicle = vehicle if vehicle is not None else VehicleParams()
        self.observer = observer if observer is not None else ObserverParams()
        if not isinstance(self.vehicle, VehicleParams):
            raise TypeError(f"vehicle must be a VehicleParams, got {vehicle!r}")
        if not isinstance(self.observer, ObserverParams):
            raise TypeError(f"observer must be an ObserverParams, got {observer!r}")
        check_positive("Simulator", "control_dt", control_dt)
        check_positive("Simulator", "physics_dt", physics_dt)
        check_positive("Simulator", "v_stop", v_stop)
        check_nonnegative("Simulator", "actuator_tau", actuator_tau)
        check_nonnegative("Simulator", "actuator_delay", actuator_delay)
        for name, rate in (("build_rate", build_rate), ("dump_rate", dump_rate)):
            if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
                raise ValueError(f"Simulator.{name} must be > 0 (inf: no limit), got {rate!r}")
        check_nonnegative("Simulator", "omega_noise", omega_noise)
        check_nonnegative("Simulator", "v_fine", v_fine)
        n_sub = round(control_dt / physics_dt)
        if n_sub < 1 or abs(n_sub * physics_dt - control_dt) > 1e-9 * control_dt:
            raise ValueError(
                f"control_dt ({control_dt!r} s) must be a whole multiple of physics_dt "
                f"({physics_dt!r} s)"
            )
        self.control_dt = float(control_dt)
        self.physics_dt = float(physics_dt)
        self.n_sub = int(n_sub)
        self.v_stop = float(v_stop)
        delay_steps = round(actuator_delay / physics_dt)
        if abs(delay_steps * physics_dt - actuator_delay) > 1e-9 * max(physics_dt, actuator_delay):
            raise ValueError(
                f"Simulator.actuator_delay ({actuator_delay!r} s) must be a whole multiple of "
                f"physics_dt ({physics_dt!r} s)"
            )
        self.actuator_tau = float(actuator_tau)
        self.actuator_delay = float(actuator_delay)
        self.build_rate = float(build_rate)
        self.dump_rate = float(dump_rate)
        self.omega_noise = float(omega_noise)
        self.v_fine = float(v_fine)
        self.rng = rng if rng is not None else np.random.default_rng()
        lag = 1.0 if actuator_tau == 0 else -math.expm1(-physics_dt / actuator_tau)
        queued, switch = divmod(delay_steps, self.n_sub)  # the dead time: q periods + b steps
        self._settings = np.zeros(core.N_SETTINGS)
        self._settings[: core.S_BUILD] = (lag, n_sub, physics_dt, v_stop, v_fine, omega_noise, 1)
        self._settings[core.S_BUILD] = self.build_rate * physics_dt
        self._settings[core.S_DUMP] = self.dump_rate * physics_dt
        self._settings[core.S_SWITCH] = switch
        self.model_vector = self.model.param_vector()  # the core's fp
        self.vehicle_vector = self.vehicle.as_array()  # the core's veh
        self._oc = observer_constants_row(self.vehicle, self.observer, self.physics_dt)
        self.plant = np.zeros((self.n, core.N_PLANT + queued))
        self.obs = np.zeros((self.n, N_OBS))
        self.theta = np.ones(self.n)
        self.surface_params = np.zeros((self.n, N_SURFACE))  # the surface models' per car
        if isinstance(self.model, SurfaceFrictionModel):
            self.surface_params[:] = self.model.surface_vector()
        self._no_noise = np.zeros((self.n, self.n_sub))
        self._st = np.zeros((core.N_SCRATCH, self.n))  # the core's scratch
        self._ob = np.zeros((N_OBS, self.n))
        self.reset(v0=20.0)

    # -- state ---------------------------------------------------------------------
    def reset(
        self,
        v0=20.0,
        *,
        theta=None,
        v_hat0_offset=0.0,
        omega_hat0_offset=0.0,
        index=None,
        surface=None,
    ) -> None:
        """Free rolling at ``v0`` [m/s] (``omega = v0/r``, ``z = 0``, no pressure).

        The observer starts at ``omega_hat = omega + omega_hat0_offset`` and ``v_hat =
        r*omega + v_hat0_offset`` (offsets 0: the practical free-rolling initialisation;
        the paper's run: +31 rad/s and +10 m/s). ``index`` (int, slice, mask or index
        array) restricts the reset to some cars. ``theta`` and ``surface`` (a preset
        name, or one per car; surface models only), if given, set the road."""
        idx = np.arange(self.n)[index if index is not None else slice(None)]
        idx = np.atleast_1d(idx)
        k = idx.size
        v0 = _batch("v0", v0, k, positive=True)
        if np.any(v0 <= self.v_stop):
            raise ValueError(f"v0 must exceed v_stop = {self.v_stop} m/s, got {v0!r}")
        dv = _batch("v_hat0_offset", v_hat0_offset, k)
        dw = _batch("omega_hat0_offset", omega_hat0_offset, k)
        omega = v0 / self.vehicle.r
        self.plant[idx] = 0.0
        self.plant[idx, core.V] = v0
        self.plant[idx, core.OMEGA] = omega
        self.obs[idx] = 0.0
        self.obs[idx, OMEGA_HAT] = omega + dw
        self.obs[idx, V_HAT] = self.vehicle.r * omega + dv
        self.obs[idx, OMEGA_MEAS] = omega
        self.obs[idx, E_Y] = -dw
        if theta is not None:
            self.theta[idx] = _batch("theta", theta, k, positive=True)
        if surface is not None:
            self.surface_params[idx] = self._surface_rows(surface, k)

    def step(self, pressure, theta=None, surface=None) -> None:
        """Advance all cars by one control period with ``pressure`` [psi] (commanded,
        held; >= 0) and, if given, new roads: ``theta`` (> 0) and ``surface`` (a preset
        name of the surface model, or one per car)."""
        cmd = _batch("pressure", pressure, self.n, nonnegative=True)
        if theta is not None:
            self.theta = _batch("theta", theta, self.n, positive=True)
        if surface is not None:
            self.surface_params[:] = self._surface_rows(surface, self.n)
        self.advance(cmd)

    def _surface_rows(self, surface, k: int) -> np.ndarray:
        """The parameter records of preset ``surface`` (a name or ``k`` names), shape
        ``(k, N_SURFACE)``."""
        model = self.model
        if not isinstance(model, SurfaceFrictionModel):
            raise ValueError(
                f"surface needs a surface model {list(SURFACE_MODELS)}; {model.name!r} has "
                f"no presets, got {surface!r}"
            )
        names = [surface] * k if isinstance(surface, str) else list(surface)
        if len(names) != k:
            raise ValueError(f"surface must be a preset name or {k} of them, got {surface!r}")
        rows = {name: model.surface_vector(name) for name in set(names)}
        return np.array([rows[name] for name in names]).reshape(k, N_SURFACE)

    def advance(self, pressure_cmd: np.ndarray, noise: np.ndarray | None = None) -> None:
        """:meth:`step` without validation, for callers that checked their inputs
        (``pressure_cmd``: float64 array of shape (n,)). ``noise``: standard normal draws
        of shape (n, n_sub) for the wheel-speed noise (default: drawn from ``rng``)."""
        if noise is None:
            if self.omega_noise > 0:
                noise = self.rng.standard_normal((self.n, self.n_sub))
            else:
                noise = self._no_noise
        args = (self.model_vector, self.vehicle_vector, self._oc, self.plant, self.obs,
                pressure_cmd, self.theta, self.surface_params, noise, self._settings, self._st,
                self._ob)
        cls = type(self.model)
        run = _entry(cls)
        if cls in _CALLED:
            run(*args)
            return
        with compile_notice(kernel_name(cls) + " (Simulator)", cls.kernel_id != KERNEL_USER):
            run(*args)
        _CALLED.add(cls)

    def group_constants(self, observers, omega_noise) -> tuple[np.ndarray, np.ndarray]:
        """The core's observer constants and settings for groups of this simulator's cars
        with observers and wheel-speed noise levels of their own (group ``c``:
        ``observers[c]``, an :class:`ObserverParams`, and ``omega_noise[c]``): arrays of
        shape ``(groups, N_OC)`` and ``(groups, N_SETTINGS)``, the settings otherwise this
        simulator's."""
        oc = np.array([observer_constants_row(self.vehicle, observer, self.physics_dt)
                       for observer in observers])
        settings = np.tile(self._settings, (len(observers), 1))
        settings[:, core.S_OMEGA_NOISE] = omega_noise
        return oc, settings

    # -- read-outs (views or fresh arrays of shape (n,)) ----------------------------
    v = property(lambda self: self.plant[:, core.V], doc="vehicle speed [m/s]")
    omega = property(lambda self: self.plant[:, core.OMEGA], doc="wheel speed [rad/s]")
    z = property(lambda self: self.plant[:, core.Z], doc="LuGre bristle state [m]")
    distance = property(lambda self: self.plant[:, core.X], doc="distance travelled [m]")
    time = property(lambda self: self.plant[:, core.T], doc="time since reset [s]")
    mu = property(lambda self: self.plant[:, core.MU], doc="friction coefficient [-]")
    pressure = property(lambda self: self.plant[:, core.PB], doc="applied pressure [psi]")
    omega_hat = property(lambda self: self.obs[:, OMEGA_HAT], doc="observer omega [rad/s]")
    v_hat = property(lambda self: self.obs[:, V_HAT], doc="observer speed [m/s]")
    nu = property(lambda self: self.obs[:, NU], doc="raw injection [N]")
    nu_eq = property(lambda self: self.obs[:, NU_EQ], doc="equivalent injection [N]")
    mu_hat = property(lambda self: self.obs[:, MU_HAT], doc="friction estimate [-]")
    e_y = property(lambda self: self.obs[:, E_Y], doc="output error [rad/s]")
    omega_measured = property(lambda self: self.obs[:, OMEGA_MEAS], doc="measured omega")

    @property
    def stopped(self) -> np.ndarray:
        """True where the car has reached the stopping speed."""
        return self.plant[:, core.V] <= self.v_stop

    @property
    def slip(self) -> np.ndarray:
        """True braking slip ``(v - r*omega)/v`` [-]."""
        v = self.plant[:, core.V]
        return (v - self.vehicle.r * self.plant[:, core.OMEGA]) / v

    @property
    def slip_hat(self) -> np.ndarray:
        """Estimated slip ``(v_hat - r*omega_measured)/v_hat`` from the observer [-]."""
        v_hat = np.maximum(self.obs[:, V_HAT], 1e-3)
        return (v_hat - self.vehicle.r * self.obs[:, OMEGA_MEAS]) / v_hat
