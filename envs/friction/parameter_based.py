"""Parameter-based friction model (seed eq 10, after Yi, Alvarez and Horowitz 2002)."""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb

from ..vecmath import vexp, vlog
from .base import (
    KERNEL_PARAMETER_BASED,
    V_EPS,
    FrictionParams,
    StaticFrictionModel,
    cached_cfuncs,
    odd_slip,
)


@dataclass(frozen=True)
class ParameterBasedParams(FrictionParams):
    p1: float = 23.444  # [-] gain
    p2: float = 3.3  # [-] slip decay
    p3: float = 2.69  # [-] slip-dependent exponent
    p4: float = 1.015  # [-] exponent at zero slip (> 0 so that mu(0) = 0)
    p5: float = 0.01  # [s/m] speed decay

    def _check(self) -> None:
        self._require("p1", self.p1 > 0, "> 0")
        self._require("p4", self.p4 > 0, "> 0")
        for name in ("p2", "p3", "p5"):
            self._require(name, getattr(self, name) >= 0, ">= 0")


_S_ZERO = 1e-9  # slip at which the slope is taken for slip 0


@nb.njit(cache=True, inline="always")
def parameter_based_terms(slip, v, theta, p, want_slope):
    """``(mu, dmu/dslip)`` for ``0 <= slip <= 1``, with
    ``mu = p1*exp(-p2*s)*s^(p3*s + p4)*exp(-p5*v)/theta`` evaluated as one exp of
    ``u = -p2*s + (p3*s + p4)*ln(s) - p5*v`` and ``dmu/ds = mu*du/ds``."""
    if slip <= 0.0:
        if not want_slope:
            return 0.0, 0.0
        s = _S_ZERO
    else:
        s = slip
    log_s = vlog(s)
    mu = p[0] / theta * vexp(-p[1] * s + (p[2] * s + p[3]) * log_s - p[4] * v)
    if not want_slope:
        return mu, 0.0
    slope = mu * (-p[1] + p[2] * log_s + (p[2] * s + p[3]) / s)
    return (mu if slip > 0.0 else 0.0), slope


_LOG_S_ZERO = -20.72326583694641  # ln(_S_ZERO)


@nb.njit(cache=True, inline="always")
def parameter_based_vr_terms(vr_abs, v, theta, p, want_slope):
    """:func:`parameter_based_terms` at ``slip = |vr|/max(v, V_EPS)`` (saturated at 1),
    from ``|vr|`` [m/s]: ``(mu, dmu/d|vr|)``, for the core.

    ``ln(slip)`` is taken as ``ln|vr| - ln(v_eff)``: the two logarithms run side by side
    instead of after the slip's division, which a single car's step would wait for."""
    v_eff = max(v, V_EPS)
    zero = vr_abs <= 0.0
    saturated = vr_abs >= v_eff
    s = _S_ZERO if zero else (1.0 if saturated else vr_abs / v_eff)
    log_s = _LOG_S_ZERO if zero else (0.0 if saturated else vlog(vr_abs) - vlog(v_eff))
    mu = p[0] / theta * vexp(-p[1] * s + (p[2] * s + p[3]) * log_s - p[4] * v)
    if not want_slope:
        return (0.0 if zero else mu), 0.0
    slope = mu * (-p[1] + p[2] * log_s + (p[2] * s + p[3]) / s)
    return (0.0 if zero else mu), (0.0 if vr_abs > v_eff else slope) * (1.0 / v_eff)


def _parameter_based_curve(slip, v, theta, p):
    return parameter_based_terms(slip, v, theta, p, False)[0]


# Module-level (not made by base.static_cfuncs) so that numba caches them on disk
# (base.cached_cfuncs, on first use); the core inlines the model's ``*_terms`` and uses
# these only for mu_steady.
def _parameter_based_steady(slip, v, theta, p):
    sign, s = odd_slip(slip)
    return sign * parameter_based_terms(s, v, theta, p, False)[0]


def _parameter_based_force(vr, v, z, theta, p, out):
    out[0] = 0.0
    sign, s = odd_slip(vr / max(v, V_EPS))
    return sign * parameter_based_terms(s, v, theta, p, False)[0]


class ParameterBased(StaticFrictionModel):
    """``mu = (1/theta)*p1*exp(-p2*s)*s^(p3*s + p4)*exp(-p5*v)`` (seed eq 10).

    Peak slip 0.2125 for every road and speed; peak mu 0.8154/theta at 20 m/s.
    """

    name = "parameter_based"
    params_type = ParameterBasedParams
    kernel_id = KERNEL_PARAMETER_BASED
    curve = _parameter_based_curve

    @classmethod
    def _compile(cls):
        return cached_cfuncs(_parameter_based_steady, _parameter_based_force)
