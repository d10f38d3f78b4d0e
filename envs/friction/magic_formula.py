"""Pacejka's Magic Formula, longitudinal, with road-surface presets (docs/model.md 9), a
built-in.

``mu = D*sin(C*atan(B*s - E*(B*s - atan(B*s)))) / theta``, independent of speed; the
presets are those of MathWorks' Tire-Road Interaction (Magic Formula) block (Simscape
Driveline). ``atan``, ``sin`` and ``cos`` come from :mod:`envs.vecmath` (straight-line
code, so that the core's loops over cars vectorise).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType

import numba as nb

from ..vecmath import vatan, vcos, vsin
from .base import (
    KERNEL_MAGIC_FORMULA,
    V_EPS,
    FrictionParams,
    cached_cfuncs,
    odd_slip,
)
from .presets import SurfaceFrictionModel, check_presets

MAGIC_FORMULA_PRESETS = MappingProxyType(
    {
        name: MappingProxyType({"B": b, "C": c, "D": d, "E": e})
        for name, (b, c, d, e) in {
            "dry": (10.0, 1.9, 1.0, 0.97),
            "wet": (12.0, 2.3, 0.82, 1.0),
            "snow": (5.0, 2.0, 0.3, 1.0),
            "ice": (4.0, 2.0, 0.1, 1.0),
        }.items()
    }
)


@dataclass(frozen=True)
class MagicFormulaParams(FrictionParams):
    """Defaults: the ``dry`` preset."""

    B: float = 10.0  # [-] stiffness factor
    C: float = 1.9  # [-] shape factor
    D: float = 1.0  # [-] peak factor (the curve's maximum at theta = 1)
    E: float = 0.97  # [-] curvature factor

    def _check(self) -> None:
        for name in ("B", "C", "D"):
            self._require(name, getattr(self, name) > 0, "> 0")
        self._require("E", self.E <= 1, "<= 1")


@nb.njit(cache=True, inline="always")
def magic_formula_terms(slip, v, theta, p, want_slope):
    """``(mu, dmu/dslip)`` for ``0 <= slip <= 1`` (``p``: B, C, D, E; ``v`` unused).

    With ``x = B*s``, ``y = x - E*(x - atan(x))`` and ``phi = atan(y)``: ``dmu/ds =
    (D/theta)*cos(C*phi)*C*B*((1 - E)*(1 + x^2) + E)/((1 + x^2)*(1 + y^2))``, one
    division."""
    b, c, d, e = p[0], p[1], p[2], p[3]
    x = b * slip
    y = x - e * (x - vatan(x))
    arg = c * vatan(y)
    d_theta = d * (1.0 / theta)
    mu = d_theta * vsin(arg)
    if not want_slope:
        return mu, 0.0
    xx = 1.0 + x * x
    ratio = ((1.0 - e) * xx + e) / (xx * (1.0 + y * y))
    return mu, (d_theta * c * b) * vcos(arg) * ratio


@nb.njit(cache=True, inline="always")
def magic_formula_vr_terms(vr_abs, v, theta, p, want_slope):
    """:func:`magic_formula_terms` at ``slip = |vr|/max(v, V_EPS)`` (saturated at 1),
    from ``|vr|`` [m/s]: ``(mu, dmu/d|vr|)``, for the core. Branch-free; the slope is 0
    beyond the locked wheel (``|vr| > v``)."""
    v_eff = max(v, V_EPS)
    inv_v = 1.0 / v_eff
    s = 1.0 if vr_abs >= v_eff else vr_abs * inv_v
    mu, slope = magic_formula_terms(s, v, theta, p, want_slope)
    return mu, (0.0 if vr_abs > v_eff else slope) * inv_v


def _magic_formula_curve(slip, v, theta, p):
    return magic_formula_terms(slip, v, theta, p, False)[0]


# Module-level (not made by base.static_cfuncs) so that numba caches them on disk
# (base.cached_cfuncs, on first use); the core inlines magic_formula_vr_terms and uses
# these only for mu_steady.
def _magic_formula_steady(slip, v, theta, p):
    sign, s = odd_slip(slip)
    return sign * magic_formula_terms(s, v, theta, p, False)[0]


def _magic_formula_force(vr, v, z, theta, p, out):
    out[0] = 0.0
    sign, s = odd_slip(vr / max(v, V_EPS))
    return sign * magic_formula_terms(s, v, theta, p, False)[0]


@check_presets
class MagicFormula(SurfaceFrictionModel):
    """``mu = D*sin(C*atan(B*s - E*(B*s - atan(B*s)))) / theta`` (docs/model.md 9).

    Presets (``surface=``, :data:`MAGIC_FORMULA_PRESETS`): ``dry`` (the default), ``wet``,
    ``snow``, ``ice``. :meth:`peak` is the numerical search of the base class (peak slips
    0.180, 0.088, 0.311 and 0.389 at theta = 1).
    """

    name = "magic_formula"
    params_type = MagicFormulaParams
    kernel_id = KERNEL_MAGIC_FORMULA
    presets = MAGIC_FORMULA_PRESETS
    default_surface = "dry"
    curve = _magic_formula_curve

    @classmethod
    def _compile(cls):
        return cached_cfuncs(_magic_formula_steady, _magic_formula_force)
