"""The core's maths as a plain Python loop (no numba): the baseline of bench_core.py.

One ROS2 sub-step per physics step with the same analytic friction terms (their pure
Python ``py_func``), lock clamp and the observer's implicit update; no batching.
"""

from __future__ import annotations

import math
import types

from envs.friction import burckhardt, lugre
from envs.friction.magic_formula import magic_formula_terms
from envs.friction.parameter_based import parameter_based_terms

_MATH = {  # for envs.vecmath
    "vexp": math.exp, "vexpm1": math.expm1, "vlog": math.log, "vatan": math.atan,
    "vsin": math.sin, "vcos": math.cos,
}


def _pure(dispatcher, **callees):
    """The Python source of a numba function, with its compiled callees replaced by
    Python versions (so that no call goes through numba's dispatcher)."""
    f = dispatcher.py_func
    scope = {**f.__globals__, **_MATH, **callees}
    return types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__)


_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)
_STRIBECK = _pure(lugre.stribeck)
_DYNAMIC = _pure(lugre.lugre_dynamic_terms, stribeck=_STRIBECK)
_TERMS = {
    "lugre_pseudo_static": _pure(
        lugre.pseudo_static_terms, _pseudo_static=_pure(lugre._pseudo_static, stribeck=_STRIBECK)
    ),
    "parameter_based": _pure(parameter_based_terms),
    "burckhardt": _pure(burckhardt.burckhardt_terms, _burckhardt=_pure(burckhardt._burckhardt)),
    "magic_formula": _pure(magic_formula_terms),
}


def _friction(name, p, vr, v, z, theta):
    if name == "lugre_dynamic":
        return _DYNAMIC(vr, v, z, theta, p, True)
    s = vr / max(v, 1e-3)
    sign = -1.0 if s < 0 else 1.0
    mu, slope = _TERMS[name](min(abs(s), 1.0), v, theta, p, True)
    return sign * mu, 0.0, slope / max(v, 1e-3), 0.0, 0.0, 0.0


def _rhs(name, p, veh, v, vr, z, pb, theta):
    r, J, m, sv, sw, kb, g = veh
    mu, zd, mu_vr, mu_z, zd_vr, zd_z = _friction(name, p, vr, v, z, theta)
    omega = (v - vr) / r
    fv = -sv * g * v - g * mu
    torque = r * mu * m * g / 4.0 - sw * omega
    locked = omega <= 0.0 and kb * pb >= torque
    fw = 0.0 if locked else (torque - kb * pb) / J
    jw_vr = 0.0 if locked else (r * m * g / 4.0 * mu_vr + sw / r) / J
    jw_z = 0.0 if locked else r * m * g / 4.0 * mu_z / J
    jac = (-g * mu_vr, -g * mu_vr - r * jw_vr, zd_vr, -g * mu_z, -g * mu_z - r * jw_z, zd_z)
    return (fv, fv - r * fw, zd), jac


def _solve(w, b):
    a11, a12, a21, a22, c1, c2 = w
    det = (1 - a11) * (1 - a22) - a12 * a21
    kr = ((1 - a22) * b[1] + a12 * b[2]) / det
    kz = ((1 - a11) * b[2] + a21 * b[1]) / det
    return (b[0] + c1 * kr + c2 * kz, kr, kz)


def python_period(model, sim, state, pressure):
    """Advance ``state = [v, omega, z]`` by one control period at ``pressure`` [psi],
    with the observer of ``sim`` updated alongside (its state kept on the function)."""
    veh = tuple(sim.vehicle.as_array())
    p = model.param_vector()
    h = sim.physics_dt
    r = veh[0]
    v, omega, z = state
    vr = v - r * omega
    obs = python_period.__dict__.setdefault("obs", [omega, v])
    g1, g2 = sim.observer.gains(sim.vehicle)
    k_gain, delta = sim.observer.K, sim.observer.delta
    for _ in range(sim.n_sub):
        f0, jac = _rhs(model.name, p, veh, v, vr, z, pressure, 1.0)
        gh = _GAMMA * h
        w = (gh * jac[1], gh * jac[4], gh * jac[2], gh * jac[5], gh * jac[0], gh * jac[3])
        k1 = _solve(w, f0)
        stage = (v + h * k1[0], vr + h * k1[1], z + h * k1[2])
        fs, _ = _rhs(model.name, p, veh, *stage, pressure, 1.0)
        k2 = _solve(w, tuple(fs[i] - 2 * k1[i] for i in range(3)))
        v += h * (1.5 * k1[0] + 0.5 * k2[0])
        vr = min(vr + h * (1.5 * k1[1] + 0.5 * k2[1]), v)
        z += h * (1.5 * k1[2] + 0.5 * k2[2])
        # observer: implicit output error, explicit v_hat
        omega_m = (v - vr) / r
        w_hat, v_hat = obs
        free = w_hat + h * (-veh[4] / veh[1] * w_hat - veh[5] / veh[1] * pressure)
        b = omega_m - free
        a, hk = 1 + h * g2, h * r * k_gain / veh[1]
        q = a * delta + hk - abs(b)
        e = math.copysign((-q + math.sqrt(q * q + 4 * a * abs(b) * delta)) / (2 * a), b)
        nu = k_gain * e / (abs(e) + delta)
        obs[:] = [omega_m - e, v_hat + h * (-veh[3] * veh[6] * v_hat + g1 * e - 4 / veh[2] * nu)]
    return [v, (v - vr) / r, z]
