"""Burckhardt's tyre curve with its road-surface presets (docs/model.md 9), a built-in.

``mu = (c1*(1 - exp(-c2*s)) - c3*s) * exp(-c4*v) / theta`` (Burckhardt 1993, Fahrwerktechnik:
Radschlupf-Regelsysteme; the coefficients as tabulated by Kiencke and Nielsen, Automotive
Control Systems). Peak at ``s* = ln(c1*c2/c3)/c2``; with ``c3 = 0``
(ice) the curve rises monotonically to the locked wheel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

import numba as nb
import numpy as np

from ..vecmath import vexp, vexpm1
from .base import (
    KERNEL_BURCKHARDT,
    V_EPS,
    FrictionParams,
    cached_cfuncs,
    check_peak_arguments,
    odd_slip,
)
from .presets import SurfaceFrictionModel, check_presets

BURCKHARDT_PRESETS = MappingProxyType(
    {
        name: MappingProxyType({"c1": c1, "c2": c2, "c3": c3})
        for name, (c1, c2, c3) in {
            "dry_asphalt": (1.2801, 23.99, 0.52),
            "wet_asphalt": (0.857, 33.822, 0.347),
            "dry_concrete": (1.1973, 25.168, 0.5373),
            "dry_cobblestone": (1.3713, 6.4565, 0.6691),
            "wet_cobblestone": (0.4004, 33.708, 0.1204),
            "snow": (0.1946, 94.129, 0.0646),
            "ice": (0.05, 306.39, 0.0),
        }.items()
    }
)


@dataclass(frozen=True)
class BurckhardtParams(FrictionParams):
    """Defaults: the ``dry_asphalt`` preset."""

    c1: float = 1.2801  # [-] level of the curve's rise
    c2: float = 23.99  # [-] rate of the rise in slip
    c3: float = 0.52  # [-] linear fall in slip
    c4: float = 0.02  # [s/m] speed decay

    def _check(self) -> None:
        for name in ("c1", "c2"):
            self._require(name, getattr(self, name) > 0, "> 0")
        for name in ("c3", "c4"):
            self._require(name, getattr(self, name) >= 0, ">= 0")
        self._require("c3", self.c3 < self.c1 * self.c2, "< c1*c2 (the curve rises from 0)")


@nb.njit(cache=True, inline="always")
def _burckhardt(s, v, theta, p, want_slope):
    """``(mu, dmu/ds)`` at slip ``s >= 0``: ``1 - exp(-c2*s)`` as ``|expm1(-c2*s)|`` (no
    cancellation at small slip; +0 at slip 0); the speed factor ``exp(-c4*v)/theta`` is
    independent of ``s``, so a vectorised loop computes it beside the slip's exponential."""
    scale = vexp(-p[3] * v) * (1.0 / theta)
    em = vexpm1(-p[1] * s)  # exp(-c2*s) - 1, <= 0
    mu = (p[0] * abs(em) - p[2] * s) * scale
    if not want_slope:
        return mu, 0.0
    return mu, (p[0] * p[1] * (1.0 + em) - p[2]) * scale


@nb.njit(cache=True, inline="always")
def burckhardt_terms(slip, v, theta, p, want_slope):
    """``(mu, dmu/dslip)`` for ``0 <= slip <= 1`` (``p``: c1, c2, c3, c4)."""
    return _burckhardt(slip, v, theta, p, want_slope)


@nb.njit(cache=True, inline="always")
def burckhardt_vr_terms(vr_abs, v, theta, p, want_slope):
    """:func:`burckhardt_terms` at ``slip = |vr|/max(v, V_EPS)`` (saturated at 1), from
    ``|vr|`` [m/s]: ``(mu, dmu/d|vr|)``, for the core. Branch-free; the slope is 0
    beyond the locked wheel (``|vr| > v``)."""
    v_eff = max(v, V_EPS)
    inv_v = 1.0 / v_eff
    s = 1.0 if vr_abs >= v_eff else vr_abs * inv_v
    mu, slope = _burckhardt(s, v, theta, p, want_slope)
    return mu, (0.0 if vr_abs > v_eff else slope) * inv_v


def _burckhardt_curve(slip, v, theta, p):
    return burckhardt_terms(slip, v, theta, p, False)[0]


# Module-level (not made by base.static_cfuncs) so that numba caches them on disk
# (base.cached_cfuncs, on first use); the core inlines burckhardt_vr_terms and uses
# these only for mu_steady.
def _burckhardt_steady(slip, v, theta, p):
    sign, s = odd_slip(slip)
    return sign * burckhardt_terms(s, v, theta, p, False)[0]


def _burckhardt_force(vr, v, z, theta, p, out):
    out[0] = 0.0
    sign, s = odd_slip(vr / max(v, V_EPS))
    return sign * burckhardt_terms(s, v, theta, p, False)[0]


@check_presets
class Burckhardt(SurfaceFrictionModel):
    """``mu = (c1*(1 - exp(-c2*s)) - c3*s) * exp(-c4*v) / theta`` (docs/model.md 9).

    Presets (``surface=``, :data:`BURCKHARDT_PRESETS`; ``c4 = 0.02`` s/m for all):
    ``dry_asphalt`` (the default), ``wet_asphalt``, ``dry_concrete``, ``dry_cobblestone``,
    ``wet_cobblestone``, ``snow``, ``ice``. :meth:`peak` is the closed form.
    """

    name = "burckhardt"
    params_type = BurckhardtParams
    kernel_id = KERNEL_BURCKHARDT
    presets = BURCKHARDT_PRESETS
    default_surface = "dry_asphalt"
    curve = _burckhardt_curve

    @classmethod
    def _compile(cls):
        return cached_cfuncs(_burckhardt_steady, _burckhardt_force)

    def peaks(self, v, theta: float, max_slip: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``(slip, mu)`` of the maximum over slip in ``[0, max_slip]`` at every speed of
        ``v``: at ``s* = ln(c1*c2/c3)/c2`` (where ``dmu/ds = 0``), or at ``max_slip``
        when ``s*`` lies beyond it, as for ice (``c3 = 0``: the curve rises
        monotonically, no interior peak)."""
        v, theta, max_slip = check_peak_arguments(np.reshape(v, -1), theta, max_slip)
        p = self.params
        s_star = math.log(p.c1 * p.c2 / p.c3) / p.c2 if p.c3 > 0 else math.inf
        slip = np.full(v.size, min(s_star, max_slip))
        return slip, self.mu_steady(slip, v, theta)
