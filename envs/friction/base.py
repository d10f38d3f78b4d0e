"""The friction-model interface shared by built-in and user models.

A model is seen by the compiled core through two first-class compiled functions of fixed
signature, so that one cached core serves every model (built-in or user):

``steady(slip, v, theta, p) -> mu``
    steady-state friction coefficient (braking-positive, odd in slip);
``force(vr, v, z, theta, p, out) -> mu``
    instantaneous friction coefficient at relative velocity ``vr = v - r*omega`` [m/s],
    vehicle speed ``v`` [m/s] and internal state ``z``; writes ``dz/dt`` to ``out[0]``.

``p`` is the model's parameter vector (:meth:`FrictionModel.param_vector`).

A user model with no internal state subclasses :class:`StaticFrictionModel` and gives one
numba-compilable function ``curve(slip, v, theta, p)`` for ``0 <= slip <= 1``; the odd
extension, the slip regularisation and both compiled functions are derived from it.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from dataclasses import astuple, dataclass, fields
from typing import ClassVar

import numba as nb
import numpy as np
from numba import types

from observer.checks import check_real

STEADY_SIG = types.float64(types.float64, types.float64, types.float64, types.float64[::1])
FORCE_SIG = types.float64(
    types.float64,
    types.float64,
    types.float64,
    types.float64,
    types.float64[::1],
    types.float64[::1],
)
# How the core evaluates a model: built-ins are inlined by id, user models are called
# through their compiled ``force`` function (a first-class function; slower, as general).
(
    KERNEL_USER,
    KERNEL_LUGRE_DYNAMIC,
    KERNEL_PSEUDO_STATIC,
    KERNEL_PARAMETER_BASED,
    KERNEL_BURCKHARDT,
    KERNEL_MAGIC_FORMULA,
) = range(6)
# The surface models (presets.SurfaceFrictionModel) read their parameters per car, from a
# record of N_SURFACE numbers (a road may change them with distance), not from ``p``.
SURFACE_KERNELS = (KERNEL_BURCKHARDT, KERNEL_MAGIC_FORMULA)
N_SURFACE = 4
V_EPS = 1e-3  # [m/s] speed floor in slip = vr/max(v, V_EPS); the core stops far above it

_PEAK_GRID = 2001  # slip grid for the coarse search of the steady-state maximum


@dataclass(frozen=True)
class FrictionParams:
    """Base for frozen friction-parameter records; subclasses validate in ``_check``.

    Every field must be a finite real number, except those named in ``infinite_ok``,
    which may also be ``+inf`` (a limit of the model, such as constant damping)."""

    infinite_ok: ClassVar[frozenset[str]] = frozenset()

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in self.infinite_ok and isinstance(value, float) and value == math.inf:
                continue
            check_real(type(self).__name__, f.name, value)
        self._check()

    def _check(self) -> None:
        """Raise ``ValueError`` for values outside the model's domain."""

    def _require(self, name: str, ok: bool, allowed: str) -> None:
        if not ok:
            raise ValueError(
                f"{type(self).__name__}.{name} must be {allowed}, got {getattr(self, name)!r}"
            )

    def as_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=np.float64)


@nb.njit(cache=True)
def _eval_steady(steady, slip, v, theta, p, out):  # pragma: no cover - compiled
    for i in range(slip.size):
        out[i] = steady(slip[i], v[i], theta[i], p)


def _as_float_array(name: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def check_theta(theta) -> np.ndarray:
    """Validate the road parameter: finite and > 0 (1 dry, 2.5 wet, 4 icy)."""
    arr = _as_float_array("theta", theta)
    if np.any(arr <= 0):
        raise ValueError(f"theta must be > 0 (1 dry, 2.5 wet, 4 icy), got {theta!r}")
    return arr


def check_speed(v) -> np.ndarray:
    """Validate a vehicle speed [m/s]: finite and >= 0."""
    arr = _as_float_array("v", v)
    if np.any(arr < 0):
        raise ValueError(f"v must be >= 0 m/s, got {v!r}")
    return arr


def check_peak_arguments(v, theta, max_slip) -> tuple:
    """``(v, theta, max_slip)`` of :meth:`FrictionModel.peak` (``v`` a float) or
    :meth:`FrictionModel.peaks` (``v`` a 1-d float array), validated."""
    speed = check_speed(v)
    v = float(speed) if speed.ndim == 0 else speed.astype(np.float64)
    theta = float(check_theta(theta))
    max_slip = float(_as_float_array("max_slip", max_slip))
    if not 0.0 < max_slip <= 1.0:
        raise ValueError(f"max_slip must be in (0, 1], got {max_slip!r}")
    return v, theta, max_slip


class FrictionModel(ABC):
    """A tyre/road friction model (docs/model.md section 3), braking-positive.

    Subclasses set ``name``, ``params_type`` (a :class:`FrictionParams` dataclass) and
    ``has_state`` and provide :meth:`_compile`, returning the ``(steady, force)`` pair of
    compiled functions described in the module docstring.
    """

    name: str = "friction"
    params_type: type[FrictionParams] = FrictionParams
    has_state: bool = False  # True when the core must integrate the state z
    kernel_id: int = KERNEL_USER  # built-ins only: which inlined formula the core uses
    _compiled_cache: dict = {}

    def __init__(self, **params) -> None:
        valid = [f.name for f in fields(self.params_type)]
        unknown = sorted(set(params) - set(valid))
        if unknown:
            raise TypeError(
                f"{type(self).__name__} got unknown parameter(s) {unknown}; valid: {valid}"
            )
        self.params = self.params_type(**params)
        self._p = self.params.as_array()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params})"

    def __eq__(self, other) -> bool:
        return type(other) is type(self) and other.params == self.params

    def __hash__(self) -> int:
        return hash((type(self), self.params))

    def __reduce__(self):
        return (_rebuild, (type(self), self.params))

    # -- compiled view -------------------------------------------------------------
    @classmethod
    @abstractmethod
    def _compile(cls):
        """Return ``(steady, force)`` compiled with ``STEADY_SIG`` and ``FORCE_SIG``."""

    @classmethod
    def compiled(cls):
        """``(steady, force)``, compiled once per model class and process."""
        if cls not in FrictionModel._compiled_cache:
            FrictionModel._compiled_cache[cls] = cls._compile()
        return FrictionModel._compiled_cache[cls]

    def param_vector(self) -> np.ndarray:
        """The parameter vector ``p`` handed to the compiled functions (a copy)."""
        return self._p.copy()

    # -- numpy API -----------------------------------------------------------------
    def mu_steady(self, slip, v, theta):
        """Steady-state friction coefficient at braking slip ``slip`` [-], vehicle speed
        ``v`` [m/s] and road parameter ``theta`` [-]; numpy-broadcast, odd in slip.

        Slip beyond +-1 (a wheel spinning backwards or at over twice the road speed)
        saturates at the +-1 values.
        """
        s = _as_float_array("slip", slip)
        vv = check_speed(v)
        th = check_theta(theta)
        s_b, v_b, th_b = np.broadcast_arrays(s, vv, th)
        out = np.empty(s_b.shape, dtype=np.float64)
        steady = self.compiled()[0]
        _eval_steady(
            steady,
            np.ascontiguousarray(s_b).ravel(),
            np.ascontiguousarray(v_b).ravel(),
            np.ascontiguousarray(th_b).ravel(),
            self._p,
            out.reshape(-1),
        )
        return out if out.ndim else float(out)

    def peak(self, v: float, theta: float, max_slip: float = 1.0) -> tuple[float, float]:
        """``(slip, mu)`` of the maximum of the steady-state curve over slip in
        ``[0, max_slip]`` at speed ``v`` [m/s] and road ``theta``: :meth:`peaks` at the
        one speed. ``max_slip`` in (0, 1] (1: the whole curve; an ABS's ``lock_slip``:
        the best it may use without locking)."""
        v, theta, max_slip = check_peak_arguments(v, theta, max_slip)
        slip, mu = self.peaks(np.array([v]), theta, max_slip)
        return float(slip[0]), float(mu[0])

    def peaks(self, v, theta: float, max_slip: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`peak` at every speed of ``v`` [m/s] (flattened), as arrays ``(slip,
        mu)``: a 2001-point grid refined by golden section to 1e-10 in slip, run for all
        speeds at once (element by element the same arithmetic, so a speed's peak does
        not depend on the others)."""
        v, theta, max_slip = check_peak_arguments(np.reshape(v, -1), theta, max_slip)
        grid = np.linspace(0.0, max_slip, _PEAK_GRID)
        mu = self.mu_steady(grid[None, :], v[:, None], theta)
        i = np.argmax(mu, axis=1)
        mu_i, grid_i = mu[np.arange(v.size), i], grid[i]
        lo, hi = grid[np.maximum(i - 1, 0)], grid[np.minimum(i + 1, _PEAK_GRID - 1)]
        ratio = (math.sqrt(5.0) - 1.0) / 2.0
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        fa, fb = self.mu_steady(a, v, theta), self.mu_steady(b, v, theta)
        active = np.flatnonzero((hi - lo > 1e-10) & (i < _PEAK_GRID - 1))
        while active.size:
            left = fa[active] > fb[active]
            k, m = active[left], active[~left]
            hi[k], b[k], fb[k] = b[k], a[k], fa[k]
            a[k] = hi[k] - ratio * (hi[k] - lo[k])
            lo[m], a[m], fa[m] = a[m], b[m], fb[m]
            b[m] = lo[m] + ratio * (hi[m] - lo[m])
            point = np.where(left, a[active], b[active])
            value = self.mu_steady(point, v[active], theta)
            fa[k], fb[m] = value[left], value[~left]
            active = active[hi[active] - lo[active] > 1e-10]
        s = 0.5 * (lo + hi)
        mu_s = self.mu_steady(s, v, theta)
        refined = (mu_s > mu_i) | ((mu_s == mu_i) & (s > grid_i))
        slip = np.where(refined, s, grid_i)
        best = np.where(refined, mu_s, mu_i)
        end = i == _PEAK_GRID - 1
        return np.where(end, max_slip, slip), np.where(end, mu_i, best)


def _rebuild(cls, params):
    model = cls.__new__(cls)
    model.params = params
    model._p = params.as_array()
    return model


class StaticFrictionModel(FrictionModel):
    """A memoryless model ``mu = curve(slip, v, theta, p)``.

    Subclasses define ``curve`` as a ``staticmethod`` that numba can compile, valid for
    ``0 <= slip <= 1`` and finite there (slip 1 is the locked wheel). Everything else
    (odd extension, ``force``, ``mu_steady``, ``peak``, use in the core) is inherited.
    """

    @staticmethod
    def curve(slip, v, theta, p):  # pragma: no cover - replaced by subclasses
        raise NotImplementedError

    @classmethod
    def _compile(cls):
        return static_cfuncs(cls.curve)


@nb.njit(cache=True, inline="always")
def odd_slip(slip):
    """``(sign, |slip| saturated at 1)``: the odd extension of a curve on [0, 1]."""
    if slip >= 0.0:
        return 1.0, min(slip, 1.0)
    return -1.0, min(-slip, 1.0)


@functools.cache
def cached_cfuncs(steady_py, force_py):
    """``(steady, force)``: the module-level Python functions ``steady_py`` and
    ``force_py`` compiled as cfuncs of ``STEADY_SIG`` and ``FORCE_SIG`` and cached on disk
    (the built-in models' pair). Made on first use, not at import: the core does not call
    them (it has the built-ins' formulas), so an env compiles or loads them only when
    ``mu_steady`` or ``peak`` is asked for."""
    return nb.cfunc(STEADY_SIG, cache=True)(steady_py), nb.cfunc(FORCE_SIG, cache=True)(force_py)


def static_cfuncs(curve_py):
    """``(steady, force)`` compiled from a curve ``curve(slip, v, theta, p)`` valid on
    ``0 <= slip <= 1``: odd extension, ``|slip|`` saturated at 1, ``dz/dt = 0``. Used for
    user models (compiled at first use, not cached on disk)."""
    curve = nb.njit(inline="always")(curve_py)

    @nb.cfunc(STEADY_SIG)
    def steady(slip, v, theta, p):
        sign, s = odd_slip(slip)
        return sign * curve(s, v, theta, p)

    @nb.cfunc(FORCE_SIG)
    def force(vr, v, z, theta, p, out):
        out[0] = 0.0
        sign, s = odd_slip(vr / max(v, V_EPS))
        return sign * curve(s, v, theta, p)

    return steady, force
