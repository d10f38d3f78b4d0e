"""The compiled simulation core: a batch of quarter-cars over one control period.

Two layers (house style): :func:`advance` is a numba kernel that sees only floats and
arrays in SI units; :class:`envs.simulator.Simulator` is the validating Python API.

Integration scheme, per physics sub-step ``h`` (default 0.5 ms), state ``y = (v, vr, z)``
with ``vr = v - r*omega``:

* ROS2, the two-stage L-stable Rosenbrock method of Verwer et al. (1999), second order.
  Its Jacobian holds the derivatives with respect to the stiff variables ``vr`` (slip
  dynamics: time constants down to ~0.1 ms at low speed) and ``z`` (bristle relaxation:
  down to ~0.1 ms when locked at speed); built-in models give them analytically, user
  models by finite differences. Working in ``vr`` rather than ``omega`` puts the stiff
  slip mode on one coordinate, so the ``v`` column can be left out (a W-method: ROS2
  stays second order with any Jacobian approximation).
* Lock clamp: the brake is a friction torque. At ``omega <= 0`` the wheel stays locked
  (``domega/dt = 0``) while ``kb*Pb >= r*mu*Fn - sigma_w*omega``; otherwise it spins up.
  After each sub-step ``omega`` is clamped at 0 (``vr <= v``).
* Distance by the trapezoidal rule. When ``v`` crosses ``v_stop`` inside a sub-step the
  state is interpolated to the crossing and the car is frozen there; frozen cars are
  skipped, so stopping distance and time carry no sub-step quantisation.
* Brake actuator: first-order lag of the applied pressure towards the command, updated
  exactly per sub-step with ``lag = 1 - exp(-h/tau)`` (``lag = 1``: no lag).

The loop runs sub-steps outside and cars inside so that the processor overlaps the
independent cars of a batch.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from observer.kernel import (
    E_Y,
    MU_HAT,
    NU,
    NU_EQ,
    OMEGA_HAT,
    OMEGA_MEAS,
    V_HAT,
    observer_constants,
    observer_substep,
)

from .friction.base import (
    KERNEL_LUGRE_DYNAMIC,
    KERNEL_PARAMETER_BASED,
    KERNEL_PSEUDO_STATIC,
    V_EPS,
)
from .friction.lugre import lugre_dynamic_terms, pseudo_static_terms
from .friction.parameter_based import parameter_based_terms

# Columns of the plant state array ``plant[N, N_PLANT]``.
V, OMEGA, Z, X, T, MU, PB = range(7)
N_PLANT = 7
PLANT_COLUMNS = ("v", "omega", "z", "distance", "time", "mu", "pressure")

# Entries of the vehicle vector (envs.params.VEHICLE_FIELDS).
_R, _J, _M, _SIGMA_V, _SIGMA_W, _KB, _G = range(7)

_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)  # ROS2 parameter (L-stable)
_D_VR = 1e-7  # [m/s] finite-difference step in vr for user models (times max(1, v))
_D_Z = 1e-9  # [m] finite-difference step in z for user models with state


@nb.njit(cache=True, inline="always", error_model="numpy")
def _friction(kid, force, fp, work, has_state, vr, v, z, theta, want):
    """``(mu, dz/dt, dmu/dvr, dmu/dz, d(dz/dt)/dvr, d(dz/dt)/dz)`` of the model; the
    derivatives only when ``want``. Static models: ``slip = vr/max(v, V_EPS)``, odd
    extension, ``|slip|`` saturated at 1."""
    if kid == KERNEL_LUGRE_DYNAMIC:
        return lugre_dynamic_terms(vr, v, z, theta, fp, want)
    if kid == KERNEL_PSEUDO_STATIC or kid == KERNEL_PARAMETER_BASED:
        v_eff = max(v, V_EPS)
        s = vr / v_eff
        sign = 1.0
        if s < 0.0:
            sign = -1.0
            s = -s
        saturated = s > 1.0
        if saturated:
            s = 1.0
        if kid == KERNEL_PSEUDO_STATIC:
            mu, slope = pseudo_static_terms(s, v, theta, fp, want)
        else:
            mu, slope = parameter_based_terms(s, v, theta, fp, want)
        if saturated:
            slope = 0.0
        return sign * mu, 0.0, slope / v_eff, 0.0, 0.0, 0.0
    mu = force(vr, v, z, theta, fp, work)
    zdot = work[0]
    if not want:
        return mu, zdot, 0.0, 0.0, 0.0, 0.0
    d_vr = _D_VR * max(1.0, abs(v))
    mu_vr = (force(vr + d_vr, v, z, theta, fp, work) - mu) / d_vr
    zdot_vr = (work[0] - zdot) / d_vr
    mu_z = 0.0
    zdot_z = 0.0
    if has_state:
        mu_z = (force(vr, v, z + _D_Z, theta, fp, work) - mu) / _D_Z
        zdot_z = (work[0] - zdot) / _D_Z
    return mu, zdot, mu_vr, mu_z, zdot_vr, zdot_z


@nb.njit(cache=True, inline="always")
def _constants(veh):
    """``(r, 1/r, 1/J, r*Fn, g, sigma_v*g, sigma_w, kb)`` from the vehicle vector.

    Scalars, not array reads: numba reloads array entries after an opaque call."""
    g = veh[_G]
    r = veh[_R]
    return (
        r,
        1.0 / r,
        1.0 / veh[_J],
        r * 0.25 * veh[_M] * g,
        g,
        veh[_SIGMA_V] * g,
        veh[_SIGMA_W],
        veh[_KB],
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _plant_terms(kid, force, fp, work, has_state, c, v, vr, z, pb, theta, want):
    """Right-hand side of the plant (MODEL.md 2) in ``(v, vr, z)`` and, when ``want``,
    its Jacobian columns for ``vr`` and ``z``::

        (fv, fvr, fz, mu, jv_vr, jr_vr, jz_vr, jv_z, jr_z, jz_z)
    """
    r, inv_r, inv_j, r_fn, g, drag, sigma_w, kb = c
    mu, zdot, mu_vr, mu_z, zdot_vr, zdot_z = _friction(
        kid, force, fp, work, has_state, vr, v, z, theta, want
    )
    omega = (v - vr) * inv_r
    fv = -drag * v - g * mu  # 4*Fn/m = g on a flat road
    torque = r_fn * mu - sigma_w * omega
    brake = kb * pb
    locked = omega <= 0.0 and brake >= torque  # the brake holds the wheel
    fw = 0.0 if locked else (torque - brake) * inv_j
    jv_vr = -g * mu_vr
    jv_z = -g * mu_z
    jw_vr = 0.0 if locked else (r_fn * mu_vr + sigma_w * inv_r) * inv_j
    jw_z = 0.0 if locked else r_fn * mu_z * inv_j
    return (
        fv,
        fv - r * fw,
        zdot,
        mu,
        jv_vr,
        jv_vr - r * jw_vr,
        zdot_vr,
        jv_z,
        jv_z - r * jw_z,
        zdot_z,
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def _solve_w(w, bv, br, bz):
    """Solve ``W k = b`` for ``W = I - gamma*h*Jhat`` given as
    ``w = (a11, a12, a21, a22, c1, c2, 1/det)`` (the (vr, z) block and the v row)."""
    a11, a12, a21, a22, c1, c2, inv_det = w
    kr = ((1.0 - a22) * br + a12 * bz) * inv_det
    kz = ((1.0 - a11) * bz + a21 * br) * inv_det
    return bv + c1 * kr + c2 * kz, kr, kz


@nb.njit(cache=True, error_model="numpy")
def plant_substep(kid, force, fp, work, has_state, c, v, vr, z, pb, theta, h):
    """One ROS2 sub-step of ``h`` [s] from ``(v, vr, z)``, without the lock clamp.

    Returns ``(v, vr, z, omega_r_rate)``: the new state and ``d(r*omega)/dt`` [m/s^2] at
    the start (for the lock-event predictor)."""
    fv, fr, fz, _, jv_vr, jr_vr, jz_vr, jv_z, jr_z, jz_z = _plant_terms(
        kid, force, fp, work, has_state, c, v, vr, z, pb, theta, True
    )
    gh = _GAMMA * h
    a11, a12, a21, a22 = gh * jr_vr, gh * jr_z, gh * jz_vr, gh * jz_z
    w = (a11, a12, a21, a22, gh * jv_vr, gh * jv_z, 1.0 / ((1.0 - a22) * (1.0 - a11) - a12 * a21))
    k1v, k1r, k1z = _solve_w(w, fv, fr, fz)
    fvs, frs, fzs, _, _, _, _, _, _, _ = _plant_terms(
        kid, force, fp, work, has_state, c, v + h * k1v, vr + h * k1r, z + h * k1z, pb,
        theta, False,
    )
    k2v, k2r, k2z = _solve_w(w, fvs - 2.0 * k1v, frs - 2.0 * k1r, fzs - 2.0 * k1z)
    return (
        v + h * (1.5 * k1v + 0.5 * k2v),
        vr + h * (1.5 * k1r + 0.5 * k2r),
        z + h * (1.5 * k1z + 0.5 * k2z),
        fv - fr,
    )


@nb.njit(cache=True, error_model="numpy")
def wheel_substep(kid, force, fp, work, has_state, c, v, vr, z, pb, theta, h):
    """:func:`plant_substep` with the lock-up located; returns ``(v, vr, z)``.

    A lock-up inside the step is detected when the step ends at ``omega <= 0``, or when
    the linear predictor ``r*omega + h*d(r*omega)/dt`` crosses 0 and the brake holds a
    wheel at rest. The step is then split at the crossing (interpolated), ``omega`` is
    set to 0 there and the rest is taken from the locked state. Without the split the
    kink of the lock costs first-order error at every lock-up, and a step whose second
    stage falls past the kink ends just short of 0 with half the deceleration, which the
    observer would read as a jump in friction."""
    v1, vr1, z1, omega_r_rate = plant_substep(
        kid, force, fp, work, has_state, c, v, vr, z, pb, theta, h
    )
    omega_r0 = v - vr  # r*omega at the start
    if omega_r0 <= 0.0:  # locked at the start: the right-hand side keeps it or frees it
        return v1, min(vr1, v1), z1
    omega_r1 = v1 - vr1
    predicted = omega_r0 + h * omega_r_rate
    if omega_r1 > 0.0:
        if predicted > 0.0:
            return v1, vr1, z1
        fv_l, fr_l, _, _, _, _, _, _, _, _ = _plant_terms(
            kid, force, fp, work, has_state, c, v, v, z, pb, theta, False
        )
        if fr_l != fv_l:  # the brake would not hold a wheel at rest: no lock-up
            return v1, vr1, z1
        frac = omega_r0 / (omega_r0 - predicted)
    else:
        frac = omega_r0 / (omega_r0 - omega_r1)
    va, _, za, _ = plant_substep(
        kid, force, fp, work, has_state, c, v, vr, z, pb, theta, frac * h
    )
    v1, vr1, z1, _ = plant_substep(
        kid, force, fp, work, has_state, c, va, va, za, pb, theta, (1.0 - frac) * h
    )
    return v1, min(vr1, v1), z1


# Entries of the settings vector of :func:`advance`.
S_LAG, S_N_SUB, S_H, S_V_STOP, S_V_FINE, S_OMEGA_NOISE, S_OBSERVER = range(7)
_MAX_FINE = 64  # cap on the low-speed subdivision of a sub-step


@nb.njit(cache=True, error_model="numpy")
def advance(kid, force, fp, has_state, veh, op, plant, obs, pressure_cmd, theta, noise, settings):
    """Advance every car (in place) over one control period with the commanded pressure
    ``pressure_cmd[i]`` [psi] held and road ``theta[i]``; the observer runs at every
    physics sub-step on the measured wheel speed.

    ``kid, force, fp, has_state``: the friction model (its ``kernel_id``, compiled
    ``force``, parameter vector, whether it has state ``z``). ``veh``: vehicle vector.
    ``op``: observer vector (``observer.kernel``). ``plant[N, N_PLANT]`` and
    ``obs[N, N_OBS]``: states. ``noise[N, n_sub]``: standard normal draws, read only when
    the wheel-speed noise fraction is > 0. ``settings``: ``(lag, n_sub, h, v_stop,
    v_fine, omega_noise)``.

    Each sub-step of ``h`` is split into ``ceil(v_fine/v)`` equal parts below ``v_fine``:
    the slip time constant falls in proportion to ``v``. Cars at or below ``v_stop`` are
    left untouched. ``plant[:, MU]`` is the friction coefficient at the period's end.
    """
    work = np.zeros(1)
    c = _constants(veh)
    r, inv_r, inv_j, r_fn, g, drag, sigma_w, kb = c
    lag = settings[S_LAG]
    n_sub = int(settings[S_N_SUB])
    h = settings[S_H]
    v_stop = settings[S_V_STOP]
    v_fine = settings[S_V_FINE]
    omega_noise = settings[S_OMEGA_NOISE]
    observer_on = settings[S_OBSERVER] != 0.0
    oc = observer_constants(op, r, inv_j, drag, sigma_w, kb, veh[_M], r_fn * inv_r, h)
    n = plant.shape[0]
    vr_all = np.empty(n)
    for i in range(n):
        vr_all[i] = plant[i, V] - r * plant[i, OMEGA]
    for k in range(n_sub):
        for i in range(n):
            v = plant[i, V]
            if v <= v_stop:
                continue
            vr = vr_all[i]
            z = plant[i, Z]
            pb = plant[i, PB] + lag * (pressure_cmd[i] - plant[i, PB])
            n_fine = 1 if v >= v_fine else min(int(math.ceil(v_fine / v)), _MAX_FINE)
            hf = h / n_fine
            v1, vr1, z1 = v, vr, z
            for _ in range(n_fine):
                v1, vr1, z1 = wheel_substep(
                    kid, force, fp, work, has_state, c, v1, vr1, z1, pb, theta[i], hf
                )
            frac = 1.0
            if v1 <= v_stop:  # stop at the crossing, interpolated within the sub-step
                frac = (v - v_stop) / (v - v1)
                v1 = v_stop
                vr1 = vr + frac * (vr1 - vr)
                z1 = z + frac * (z1 - z)
            elif observer_on:  # the observer sees the wheel speed at the sub-step's end
                omega_meas = (v1 - vr1) * inv_r
                if omega_noise > 0.0:
                    omega_meas += omega_noise * abs(omega_meas) * noise[i, k]
                omega_hat, v_hat, nu, nu_eq, mu_hat, e_y = observer_substep(
                    oc,
                    obs[i, OMEGA_HAT],
                    obs[i, V_HAT],
                    obs[i, NU_EQ],
                    obs[i, MU_HAT],
                    omega_meas,
                    pb,
                )
                obs[i, OMEGA_HAT] = omega_hat
                obs[i, V_HAT] = v_hat
                obs[i, NU] = nu
                obs[i, NU_EQ] = nu_eq
                obs[i, MU_HAT] = mu_hat
                obs[i, E_Y] = e_y
                obs[i, OMEGA_MEAS] = omega_meas
            plant[i, X] += frac * h * 0.5 * (v + v1)
            plant[i, T] += frac * h
            plant[i, V] = v1
            plant[i, Z] = z1
            plant[i, PB] = pb
            vr_all[i] = vr1
    for i in range(n):
        v = plant[i, V]
        plant[i, OMEGA] = (v - vr_all[i]) * inv_r
        plant[i, MU] = _friction(
            kid, force, fp, work, has_state, vr_all[i], v, plant[i, Z], theta[i], False
        )[0]
