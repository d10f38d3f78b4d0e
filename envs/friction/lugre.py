"""LuGre friction models (docs/model.md 3.1-3.2; seed eqs 5-9), braking-positive.

Stribeck curve ``h(vr) = mu_c + (mu_s - mu_c)*exp(-|vr/vs|^alpha)``.

The ``*_terms`` functions are what the compiled core inlines for the built-in models: they
return the friction coefficient together with the partial derivatives that the core's
Rosenbrock step uses as its Jacobian (``want_slope=False`` skips them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba as nb

from ..vecmath import vexp, vexpm1, vlog
from .base import (
    KERNEL_LUGRE_DYNAMIC,
    KERNEL_PSEUDO_STATIC,
    V_EPS,
    FrictionModel,
    FrictionParams,
    StaticFrictionModel,
    cached_cfuncs,
    odd_slip,
)

# Parameter-vector layout shared by both LuGre models (the dataclass field order); the
# dynamic model has one entry more, its damping-decay speed ``vd``.
_VS, _SIGMA0, _SIGMA1, _SIGMA2, _MU_C, _MU_S, _ALPHA, _EXTRA, _VD = range(9)


VD_DEFAULT = 0.25  # [m/s] damping-decay speed of the dynamic model (docs/model.md 10)


@dataclass(frozen=True)
class LuGreParams(FrictionParams):
    """Parameters shared by the LuGre models (seed section 2)."""

    vs: float = 10.0  # [m/s] Stribeck velocity
    sigma0: float = 100.0  # [1/m] bristle stiffness
    sigma1: float = 0.7  # [s/m] bristle damping
    sigma2: float = 0.011  # [s/m] viscous relative damping
    mu_c: float = 0.35  # [-] Coulomb friction level
    mu_s: float = 0.5  # [-] static friction level
    alpha: float = 0.5  # [-] Stribeck exponent

    def _check(self) -> None:
        for name in ("vs", "sigma0", "mu_c", "mu_s", "alpha"):
            self._require(name, getattr(self, name) > 0, "> 0")
        for name in ("sigma1", "sigma2"):
            self._require(name, getattr(self, name) >= 0, ">= 0")


@dataclass(frozen=True)
class LuGreDynamicParams(LuGreParams):
    kappa: float = 0.0  # [1/m] lumped-tyre term -kappa*r*|omega|*z in dz/dt (0: the seed's)
    vd: float = VD_DEFAULT  # [m/s] damping decay: sigma1*exp(-(vr/vd)^2) (inf: the seed's)

    infinite_ok: ClassVar[frozenset[str]] = frozenset({"vd"})

    def _check(self) -> None:
        super()._check()
        self._require("kappa", self.kappa >= 0, ">= 0")
        self._require("vd", self.vd > 0, "> 0 (math.inf: constant damping)")


@dataclass(frozen=True)
class LuGrePseudoStaticParams(LuGreParams):
    L: float = 0.125  # [m] contact-patch length

    def _check(self) -> None:
        super()._check()
        self._require("L", self.L > 0, "> 0")


@nb.njit(cache=True, inline="always")
def stribeck(vr_abs, p, sqrt_exponent=False):
    """``(h, q)``: the Stribeck level ``h(|vr|)`` [-] and ``q = |vr|*dh/d|vr|`` [-], which
    stays finite at ``vr = 0`` (where ``dh/d|vr|`` is infinite for ``alpha < 1``).

    ``sqrt_exponent``: a compile-time promise that ``alpha = 0.5``, so that a vectorised
    loop holds only the square root (the same result as the run-time test)."""
    ratio = vr_abs * (1.0 / p[_VS])  # a loop-invariant reciprocal, not a division per car
    alpha = p[_ALPHA]
    if sqrt_exponent or alpha == 0.5:
        power = math.sqrt(ratio)
    elif alpha == 1.0:
        power = ratio
    else:  # ratio**alpha, 0 at ratio 0 (vlog(0) = -inf, vexp(-inf) = 0)
        power = vexp(alpha * vlog(ratio))
    decay = (p[_MU_S] - p[_MU_C]) * vexp(-power)
    return p[_MU_C] + decay, -alpha * power * decay


@nb.njit(cache=True, inline="always")
def lugre_dynamic_terms(vr, v, z, theta, p, want_slope, sqrt_exponent=False):
    """Dynamic LuGre (docs/model.md 3.1, 10) at relative velocity ``vr`` [m/s], speed ``v``
    [m/s], bristle state ``z`` [m]: ``(mu, dz/dt, dmu/dvr, dmu/dz, d(dz/dt)/dvr,
    d(dz/dt)/dz)``.

    ``dz/dt = vr - a*z`` with ``a = theta*sigma0*|vr|/h + kappa*|v - vr|`` [1/s]
    (``r*|omega| = |v - vr|``) and ``mu = sigma0*z + sigma1(vr)*dz/dt + sigma2*vr`` with
    ``sigma1(vr) = sigma1*exp(-(vr/vd)^2)``; ``vd = inf`` gives ``exp(-0) = 1`` exactly,
    the seed's constant damping, and a zero ``dsigma1/dvr``.
    """
    vr_abs = abs(vr)
    h, q = stribeck(vr_abs, p, sqrt_exponent)
    inv_h = 1.0 / h
    # a divided by h itself, not times inv_h: a multiply less on the chain after h
    a = theta * p[_SIGMA0] * vr_abs / h + p[_EXTRA] * abs(v - vr)
    zdot = vr - a * z
    inv_vd = 1.0 / p[_VD]  # loop-invariant; 0 for vd = inf
    ratio = vr * inv_vd
    sigma1 = p[_SIGMA1] * vexp(-(ratio * ratio))  # independent of h: off the chain
    mu = p[_SIGMA0] * z + sigma1 * zdot + p[_SIGMA2] * vr
    if not want_slope:
        return mu, zdot, 0.0, 0.0, 0.0, 0.0
    sgn = 1.0 if vr > 0.0 else (-1.0 if vr < 0.0 else 0.0)
    sgn_w = 1.0 if v > vr else (-1.0 if v < vr else 0.0)
    da_dvr = theta * p[_SIGMA0] * sgn * (h - q) * inv_h * inv_h - p[_EXTRA] * sgn_w
    dzdot_dvr = 1.0 - z * da_dvr
    dsigma1_dvr = -2.0 * ratio * inv_vd * sigma1
    return (
        mu,
        zdot,
        sigma1 * dzdot_dvr + p[_SIGMA2] + dsigma1_dvr * zdot,
        p[_SIGMA0] - sigma1 * a,
        dzdot_dvr,
        -a,
    )


def _dynamic_steady(slip, v, theta, p):
    # z_ss = vr/a, mu_ss = sigma0*z_ss + sigma2*vr; mu_ss(0) = 0 (odd extension).
    s = min(max(slip, -1.0), 1.0)
    vr = s * v
    if vr == 0.0:
        return 0.0
    a = theta * p[_SIGMA0] * abs(vr) / stribeck(abs(vr), p)[0] + p[_EXTRA] * abs(v - vr)
    return p[_SIGMA0] * vr / a + p[_SIGMA2] * vr


def _dynamic_force(vr, v, z, theta, p, out):
    mu, zdot, _, _, _, _ = lugre_dynamic_terms(vr, v, z, theta, p, False)
    out[0] = zdot
    return mu


class LuGreDynamic(FrictionModel):
    """Dynamic LuGre point-contact model (seed eqs 5-7, docs/model.md 3.1 and 10)::

        dz/dt      = vr - theta*sigma0*|vr|/h(vr)*z - kappa*r*|omega|*z
        mu         = sigma0*z + sigma1(vr)*dz/dt + sigma2*vr
        sigma1(vr) = sigma1*exp(-(vr/vd)^2)

    ``z`` [m] is the mean bristle deflection; the core integrates it. Steady state at
    constant ``vr`` (``dz/dt = 0``, so ``vd`` plays no part): ``mu_ss = sigma0*vr/a +
    sigma2*vr``.

    **Damping** ``vd`` [m/s] (default 0.25): the speed-dependent bristle damping of Olsson,
    Astrom, Canudas de Wit, Gafvert, Lischinsky (1998), "Friction models and friction
    compensation", Eur. J. Control 4(3). It keeps the micro-slip damping and removes it
    at sliding speeds. ``vd = math.inf`` is the seed's constant ``sigma1``. With ``kappa =
    0`` and ``a = theta*sigma0*|vr|/h`` the tyre dissipates the power ``Fn*(sigma0*a*z^2 +
    sigma1(vr)*vr*dz/dt + sigma2*vr^2)`` [W], >= 0 for every ``z`` only while
    ``sigma1(vr)*|vr|*theta/h <= 4``. The constant ``sigma1`` breaks that above ``|vr| =
    4*h/(theta*sigma1)`` (2.5 m/s dry, 0.5 m/s at theta = 5). Then a jump of theta up
    under a sliding wheel makes ``sigma1*dz/dt`` drive ``mu`` negative while ``z`` relaxes
    to its smaller steady state, and the car speeds up (by up to 0.07 m/s in one 0.5 ms
    step for theta 0.5 to 4 or 5). With ``vd = 0.25`` the largest ``sigma1(vr)*|vr|/h`` is
    0.156 (at ``vr`` = 0.18 m/s). So ``mu >= 0`` for every ``z >= 0``, ``vr >= 0`` and
    theta up to 6.4 (``sigma1(vr)*a <= sigma0``), and the tyre dissipates up to theta 25.

    With ``kappa = 0`` (the seed's model, the default) the steady state has **no peak in
    slip**: ``mu_ss = h(vr)/theta + sigma2*vr`` is a Stribeck curve in ``vr`` alone, so the
    locked wheel gives the most friction and :meth:`peak` returns the maximum over slip in
    [0, 1], at slip 1. The curve jumps at slip 0 (to ``mu_s/theta``, Coulomb-like).
    ``kappa > 0`` (the lumped LuGre tyre's term) lowers the curve at small slip; with the
    seed's ``sigma2`` the viscous term still keeps the maximum at lock (20 m/s), with
    ``sigma2 = 0`` and ``kappa = 2`` the peak is at slip 0.158 (mu 0.416, dry, 20 m/s).
    """

    name = "lugre_dynamic"
    params_type = LuGreDynamicParams
    has_state = True
    kernel_id = KERNEL_LUGRE_DYNAMIC

    @classmethod
    def _compile(cls):
        return cached_cfuncs(_dynamic_steady, _dynamic_force)


_S_ONE = 1.0 - 1e-6  # slip at which the slope is taken for the locked wheel
_LOCK_STEP = 1.0 / _S_ONE - 1.0  # h(v) = h(_S_ONE*v) + q*_LOCK_STEP (first order)


@nb.njit(cache=True, inline="always")
def pseudo_static_terms(slip, v, theta, p, want_slope, sqrt_exponent=False):
    """Pseudo-static LuGre (docs/model.md 3.2) for ``0 <= slip <= 1``: ``(mu, dmu/dslip)``.

    ``mu = h/theta*[1 + gamma*phi(x)] + sigma2*vr`` with ``phi(x) = (exp(-x) - 1)/x``
    (``expm1``; ``phi(0) = -1``). At slip 1 (``phi = 0``) everything is evaluated at
    ``s1 = 1 - 1e-6``: the slope there, and ``mu = h(v)/theta + sigma2*v`` with ``h(v) =
    h(s1*v) + q*(1/s1 - 1)`` (first order: error ~1e-13), the same with and without the
    slope so that the two stages of a step see one lock-up threshold. At slip 0 the
    slope is the exact limit ``(sigma1 + sigma2)*v + sigma0*L/4``.
    """
    locked = slip >= 1.0
    s = _S_ONE if locked else slip
    return _pseudo_static(s, s * v, locked, v, theta, p, want_slope, sqrt_exponent)


@nb.njit(cache=True, inline="always")
def pseudo_static_vr_terms(vr_abs, v, theta, p, want_slope, sqrt_exponent=False):
    """:func:`pseudo_static_terms` at ``slip = |vr|/max(v, V_EPS)`` (saturated at 1),
    from ``|vr|`` [m/s]: ``(mu, dmu/d|vr|)``, for the core.

    The Stribeck level ``h(|vr|)`` (a square root and an exponential, the longest chain of
    a step) starts from ``|vr|`` itself instead of waiting for the slip's division; the
    lock test ``|vr| >= max(v, V_EPS)`` is the slip's ``slip >= 1`` without it. Below
    ``V_EPS`` (never met by the core, which stops far above it) the Stribeck level is
    taken at ``|vr|``, not at ``slip*v``."""
    v_eff = max(v, V_EPS)
    locked = vr_abs >= v_eff
    saturated = vr_abs > v_eff
    s = _S_ONE if locked else vr_abs / v_eff
    vr = _S_ONE * v if locked else vr_abs
    mu, slope = _pseudo_static(s, vr, locked, v, theta, p, want_slope, sqrt_exponent)
    return mu, (0.0 if saturated else slope) * (1.0 / v_eff)


@nb.njit(cache=True, inline="always")
def _pseudo_static(s, vr, locked, v, theta, p, want_slope, sqrt_exponent):
    """The formula of :func:`pseudo_static_terms` at slip ``s < 1`` and ``vr = s*v``
    (``s = s1`` and ``vr = s1*v`` when ``locked``). Written without early returns and with
    few divisions, so that it vectorises well; every division is guarded (cfuncs raise on
    1/0).

    ``phi = em/x`` and ``dphi/dx = (-(1 + em) - phi)/x`` are affine in ``em = expm1(-x)``,
    and so are ``mu`` and its slope: both are taken as ``const + em*coef`` with the
    constants and coefficients formed while the exponential is computed, so that a
    single car's step waits one multiply-add after it instead of a dozen operations."""
    h, q = stribeck(vr, p, sqrt_exponent)
    inv_h = 1.0 / h
    inv_theta = 1.0 / theta
    inv_free = 1.0 / (1.0 - s)  # s <= 1 - 1e-6
    sig0_l = p[_SIGMA0] * theta * p[_EXTRA]
    gamma = 1.0 - p[_SIGMA1] * theta * vr * inv_h
    x = 0.5 * sig0_l * s * inv_free / h  # by h itself: a multiply less on the chain
    em = vexpm1(-x)  # exp(-x) - 1
    positive = x > 0.0
    inv_x = 1.0 / x if positive else 0.0
    phi0 = 0.0 if positive else -1.0  # phi = phi0 + em*inv_x; phi(0) = -1
    h_theta = h * inv_theta
    g_mu = h_theta * gamma
    mu = (h_theta + p[_SIGMA2] * vr + phi0 * g_mu) + em * (inv_x * g_mu)
    mu_lock = ((h + q * _LOCK_STEP) if locked else h) * inv_theta + p[_SIGMA2] * v
    if not want_slope:
        return (mu_lock if locked else mu), 0.0
    # d/ds with dh/ds = q/s, dgamma/ds, dx/ds, dphi/dx = dphi0 + em*dphi1.
    small = x < 1e-4  # series of dphi/dx there: 1/2 - x/3
    dphi0 = 0.5 - x * (1.0 / 3.0) if small else -inv_x
    dphi1 = 0.0 if small else -inv_x * (1.0 + inv_x)
    dgamma = -p[_SIGMA1] * theta * v * (h - q) * inv_h * inv_h
    dx = 0.5 * sig0_l * inv_h * inv_free * (inv_free - q * inv_h)
    dh_theta = (q / s if s > 0.0 else 0.0) * inv_theta
    # slope = dh_theta*(1 + gamma*phi) + h_theta*(dgamma*phi + gamma*dphi*dx) + sigma2*v
    by_phi = dh_theta * gamma + h_theta * dgamma
    by_dphi = g_mu * dx
    slope = (dh_theta + p[_SIGMA2] * v + phi0 * by_phi + dphi0 * by_dphi) + em * (
        inv_x * by_phi + dphi1 * by_dphi
    )
    slope_zero = (p[_SIGMA1] + p[_SIGMA2]) * v + p[_SIGMA0] * p[_EXTRA] / 4.0
    return (mu_lock if locked else mu), (slope_zero if s <= 0.0 else slope)


def _pseudo_static_curve(slip, v, theta, p):
    return pseudo_static_terms(slip, v, theta, p, False)[0]


# Module-level (not made by base.static_cfuncs) so that numba caches them on disk
# (base.cached_cfuncs, on first use); the core inlines the model's ``*_terms`` and uses
# these only for mu_steady.
def _pseudo_static_steady(slip, v, theta, p):
    sign, s = odd_slip(slip)
    return sign * pseudo_static_terms(s, v, theta, p, False)[0]


def _pseudo_static_force(vr, v, z, theta, p, out):
    out[0] = 0.0
    sign, s = odd_slip(vr / max(v, V_EPS))
    return sign * pseudo_static_terms(s, v, theta, p, False)[0]


class LuGrePseudoStatic(StaticFrictionModel):
    """Pseudo-static LuGre model (seed eqs 8-9 cleaned, docs/model.md 3.2)::

        eta   = -s/(1-s),  gamma = 1 - sigma1*theta*|vr|/h(vr)
        x     = sigma0*theta*L*|eta| / (2*h(vr))
        mu    = h(vr)/theta * [1 + gamma*(exp(-x) - 1)/x] + sigma2*vr

    The seed's ``Fn`` in the viscous term is dropped (dimension error). ``(exp(-x)-1)/x``
    is evaluated with ``expm1``; its limits -1 (slip 0) and 0 (slip 1) are taken exactly.
    The peak slip moves with speed (0.26 at 10 m/s, 0.21 at 20 m/s, 0.18 at 40 m/s, dry).
    """

    name = "lugre_pseudo_static"
    params_type = LuGrePseudoStaticParams
    kernel_id = KERNEL_PSEUDO_STATIC
    curve = _pseudo_static_curve

    @classmethod
    def _compile(cls):
        return cached_cfuncs(_pseudo_static_steady, _pseudo_static_force)
