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
* Unstable modes: ROS2's stability function ``R(x) = (1 - (2*gamma - 1)*x)/(1 -
  gamma*x)^2`` follows ``exp(x)`` for a growing mode only while ``x = h*lambda`` stays
  well below its pole at ``1/gamma = 0.59`` (at ``x = 0.5`` it returns -9.7 for
  ``exp(0.5) = 1.65``). Growth that fast is real but short-lived: a wheel pushed towards
  lock-up by a friction that falls with slip (after a jump of theta under the dynamic
  model's bristle damping, rates up to ~1e3 1/s). A step whose Jacobian has an
  eigenvalue with ``h*Re(lambda) > 0.25`` is split into up to 256 parts.
* Lock clamp: the brake is a friction torque. At ``omega <= 0`` the wheel stays locked
  (``domega/dt = 0``) while ``kb*Pb >= r*mu*Fn - sigma_w*omega``; otherwise it spins up.
  After each sub-step ``omega`` is clamped at 0 (``vr <= v``).
* Distance by the trapezoidal rule. When ``v`` crosses ``v_stop`` inside a sub-step the
  state is interpolated to the crossing and the car is frozen there; frozen cars are
  skipped, so stopping distance and time carry no sub-step quantisation.
* Brake modulator (:func:`_actuate`), per sub-step: the applied pressure ``pb`` moves
  towards the command in effect ``u`` by the exact first-order lag ``lag = 1 -
  exp(-h/tau)`` (``lag = 1``: no lag), its change clipped to ``[-dump_rate*h,
  build_rate*h]`` (infinite rates: no limit); a negative ``u`` (``HOLD``: both valves
  closed) keeps ``pb``. A dead time ``D = q*control_dt + b*h`` delays every command:
  the ``q`` commands not yet in effect wait in the plant's queue columns, and the
  command of the period ``q`` periods back takes effect at sub-step ``b``.

The loop runs sub-steps outside and cars inside so that the processor overlaps the
independent cars of a batch. Each car carries a road record ``(theta, q0, q1, q2, q3)``
(:func:`_road`): its road parameter and, for the surface models (Burckhardt, Magic
Formula), its own parameter vector, so that the cars of a batch may be on different
surfaces and a car's surface may change between periods; the other models read only
theta.

Compilation: the kernels run without numba's reference counting (``_nrt=False``: they
allocate nothing, the caller owns every array, scratch included), which took ~0.25 us of
atomic increments out of every call; and with ``fastmath={"contract"}``, which only lets
LLVM fuse a multiply and an add into one FMA (one rounding instead of two; no other
fast-math licence), which shortens the chain of dependent operations a single car's
sub-step waits on.

What compiles, per model: the friction terms, the plant terms and the ROS2 step
(functions of their own that LLVM inlines where they are called: ``forceinline``), the
regular pass, the low-speed pass, the scalar ROS2 step and the general sub-step, and the
entry that calls :func:`advance` (``envs.control_period.episode_entry``), which inlines the
rest of the core (numba's ``inline="always"``). The helpers that do not depend on the
model (road record, modulator, solve, the state's copies, the observer) are compiled
once for every model. Numba types a function inlined with ``inline="always"`` again at
every call site, and optimises and compiles a called function's code again inside every
caller, so the split is chosen for the fewest of both. LLVM inlines before it fuses
multiply-adds, so the results are the same to the bit as with every helper inlined by
numba (``benchmarks/fingerprint.py`` checks it on every model and path).
"""

from __future__ import annotations

import math

import numba as nb
from numba import literally
from numba.core import types
from numba.extending import overload

from observer.kernel import (
    E_Y,
    MU_HAT,
    N_OBS,
    NU,
    NU_EQ,
    OMEGA_HAT,
    OMEGA_MEAS,
    V_HAT,
    observer_substep,
    observer_tuple,
)

from .friction.base import (
    KERNEL_BURCKHARDT,
    KERNEL_LUGRE_DYNAMIC,
    KERNEL_MAGIC_FORMULA,
    KERNEL_PARAMETER_BASED,
    KERNEL_PSEUDO_STATIC,
    KERNEL_USER,
    N_SURFACE,
)
from .friction.burckhardt import burckhardt_vr_terms
from .friction.lugre import _ALPHA, lugre_dynamic_terms, pseudo_static_vr_terms
from .friction.magic_formula import magic_formula_vr_terms
from .friction.parameter_based import parameter_based_vr_terms

# Columns of the plant state array ``plant[N, N_PLANT + q]``: the state, then the ``q``
# commands of the modulator's dead time not yet in effect (oldest first).
V, OMEGA, Z, X, T, MU, PB, CMD = range(8)
N_PLANT = 8
PLANT_COLUMNS = ("v", "omega", "z", "distance", "time", "mu", "pressure", "command")
HOLD = -1.0  # [psi] a command below 0: the modulator holds the applied pressure

# Entries of the vehicle vector (envs.params.VEHICLE_FIELDS).
_R, _J, _M, _SIGMA_V, _SIGMA_W, _KB, _G = range(7)

# The kernels' flags (``want``: the Jacobian too; ``sqrt_exponent``: the LuGre exponent
# is 0.5; ``has_state``) are floats, 1.0 or 0.0, not bools: a bool constant reaches a
# compiled callee as a literal type, so that numba would compile it once per value; a float
# is one type. Where the callee is inlined (LLVM), its branches on a constant flag fold.
_ON, _OFF = 1.0, 0.0

_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)  # ROS2 parameter (L-stable)
_D_VR = 1e-7  # [m/s] finite-difference step in vr for user models (times max(1, v))
_D_Z = 1e-9  # [m] finite-difference step in z for user models with state


# A helper used in several places is compiled once, as a function of its own, and LLVM
# inlines it where it is called (``forceinline``): numba's own inlining (``inline="always"``)
# would type its body again at every call site. Its options are given in full, so that
# they do not depend on the caller it is first compiled for.
_INLINED = {"cache": True, "forceinline": True, "error_model": "numpy", "_nrt": False,
            "fastmath": {"contract"}}


@nb.njit(**_INLINED)
def _lugre_dynamic_friction(pt, vr, v, z, theta, want, sqrt_exponent):
    return lugre_dynamic_terms(vr, v, z, theta, pt, want, sqrt_exponent)


@nb.njit(**_INLINED)
def _pseudo_static_friction(pt, vr, v, theta, want, sqrt_exponent):
    mu, slope = pseudo_static_vr_terms(abs(vr), v, theta, pt, want, sqrt_exponent)
    return (-mu if vr < 0.0 else mu), 0.0, slope, 0.0, 0.0, 0.0


@nb.njit(**_INLINED)
def _parameter_based_friction(pt, vr, v, theta, want):
    mu, slope = parameter_based_vr_terms(abs(vr), v, theta, pt, want)
    return (-mu if vr < 0.0 else mu), 0.0, slope, 0.0, 0.0, 0.0


@nb.njit(**_INLINED)
def _burckhardt_friction(road, vr, v, want):
    q = (road[1], road[2], road[3], road[4])  # the car's c1, c2, c3, c4
    mu, slope = burckhardt_vr_terms(abs(vr), v, road[0], q, want)
    return (-mu if vr < 0.0 else mu), 0.0, slope, 0.0, 0.0, 0.0


@nb.njit(**_INLINED)
def _magic_formula_friction(road, vr, v, want):
    q = (road[1], road[2], road[3], road[4])  # the car's B, C, D, E
    mu, slope = magic_formula_vr_terms(abs(vr), v, road[0], q, want)
    return (-mu if vr < 0.0 else mu), 0.0, slope, 0.0, 0.0, 0.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def _user_friction(force, fp, work, has_state, vr, v, z, theta, want):
    """A user model through its compiled ``force``; derivatives by finite differences."""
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


def _friction(kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent):
    """``(mu, dz/dt, dmu/dvr, dmu/dz, d(dz/dt)/dvr, d(dz/dt)/dz)`` of the model; the
    derivatives only when ``want``. ``road``: the car's road record ``(theta, q0, q1, q2,
    q3)`` (:func:`_road`). Built-in models read their parameters from the tuple ``pt``
    (:func:`param_tuple`), user models from the array ``fp``, except the surface models
    (Burckhardt, Magic Formula), which read them from ``road[1:]``, per car: a road can
    change its surface along its length.

    Compiled only (an ``overload``) and only for a compile-time constant ``kid``: every
    caller makes it one with ``literally``, so only that model's formula is compiled,
    which keeps the loops small enough to vectorise and quick to compile."""
    raise NotImplementedError("compiled only")


@overload(_friction, inline="always", prefer_literal=True)
def _friction_overload(kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent):
    model = kid.literal_value if isinstance(kid, types.IntegerLiteral) else None
    if model == KERNEL_LUGRE_DYNAMIC:

        def lugre_dynamic(
            kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent
        ):
            return _lugre_dynamic_friction(pt, vr, v, z, road[0], want, sqrt_exponent)

        return lugre_dynamic
    if model == KERNEL_PSEUDO_STATIC:

        def pseudo_static(
            kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent
        ):
            return _pseudo_static_friction(pt, vr, v, road[0], want, sqrt_exponent)

        return pseudo_static
    if model == KERNEL_PARAMETER_BASED:

        def parameter_based(
            kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent
        ):
            return _parameter_based_friction(pt, vr, v, road[0], want)

        return parameter_based
    if model == KERNEL_BURCKHARDT:

        def burckhardt(kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent):
            return _burckhardt_friction(road, vr, v, want)

        return burckhardt
    if model == KERNEL_MAGIC_FORMULA:

        def magic_formula(
            kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent
        ):
            return _magic_formula_friction(road, vr, v, want)

        return magic_formula
    if model == KERNEL_USER:

        def user(kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent):
            return _user_friction(force, fp, work, has_state, vr, v, z, road[0], want)

        return user

    return None  # kid must be a compile-time constant (see the callers' literally)


@nb.njit(**_INLINED)
def _constants(veh):
    """``(r, 1/r, 1/J, r*Fn, g, sigma_v*g, sigma_w, kb, k_mu, r/J, c_w)`` from the vehicle
    vector, with the free wheel's ``d(dvr/dt)/dmu = k_mu = -g - r^2*Fn/J`` and
    ``-d(dvr/dt)/dvr = c_w = sigma_w/J`` at fixed ``mu`` (see :func:`_plant_terms`).

    Scalars, not array reads: numba reloads array entries after an opaque call."""
    g = veh[_G]
    r = veh[_R]
    inv_r = 1.0 / r
    inv_j = 1.0 / veh[_J]
    r_fn = r * 0.25 * veh[_M] * g
    r_inv_j = r * inv_j
    return (
        r,
        inv_r,
        inv_j,
        r_fn,
        g,
        veh[_SIGMA_V] * g,
        veh[_SIGMA_W],
        veh[_KB],
        -g - r_inv_j * r_fn,
        r_inv_j,
        veh[_SIGMA_W] * inv_j,
    )


@nb.njit(**_INLINED)
def _plant_terms(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, want, sqrt_exponent):
    """Right-hand side of the plant (docs/model.md 2) in ``(v, vr, z)`` and, when ``want``,
    its Jacobian columns for ``vr`` and ``z``::

        (fv, fvr, fz, mu, jv_vr, jr_vr, jz_vr, jv_z, jr_z, jz_z)

    With ``dvr/dt = dv/dt - r*domega/dt`` and ``J*domega/dt = r*Fn*mu - sigma_w*omega -
    kb*pb`` the free wheel's ``dvr/dt`` is affine in ``mu``: ``k_mu*mu + (-sigma_v*g*v +
    (r/J)*(sigma_w*omega + kb*pb))``, one multiply-add after ``mu`` (the chain a single
    car waits on). A held wheel (``omega <= 0`` and ``kb*pb >= r*Fn*mu - sigma_w*omega``)
    has ``dvr/dt = dv/dt`` exactly.
    """
    literally(kid)
    r, inv_r, inv_j, r_fn, g, drag, sigma_w, kb, k_mu, r_inv_j, c_w = c
    mu, zdot, mu_vr, mu_z, zdot_vr, zdot_z = _friction(
        kid, force, fp, pt, work, has_state, vr, v, z, road, want, sqrt_exponent
    )
    omega = (v - vr) * inv_r
    brake = kb * pb
    drag_v = -drag * v
    fv = drag_v - g * mu  # 4*Fn/m = g on a flat road
    fr_free = k_mu * mu + (drag_v + r_inv_j * (sigma_w * omega + brake))
    locked = omega <= 0.0 and brake >= r_fn * mu - sigma_w * omega  # the brake holds it
    jv_vr = -g * mu_vr
    jv_z = -g * mu_z
    return (
        fv,
        fv if locked else fr_free,
        zdot,
        mu,
        jv_vr,
        jv_vr if locked else k_mu * mu_vr - c_w,
        zdot_vr,
        jv_z,
        jv_z if locked else k_mu * mu_z,
        zdot_z,
    )


@nb.njit(**_INLINED)
def _solve_w(w, bv, br, bz, static):
    """Solve ``W k = b`` for ``W = I - gamma*h*Jhat`` given as
    ``w = (a11, a12, a21, a22, c1, c2, 1/det)`` (the (vr, z) block and the v row).
    ``static`` (a compile-time constant): no z, so ``kz = 0`` and ``kr = br/det``.

    A held wheel's v row equals its vr row (``c1 = a11``, ``c2 = a12``), so that ``kv =
    kr + (bv - br)`` exactly; taken so, ``vr = v`` stays bit for bit (``omega = 0``,
    not a rounding residue above it)."""
    a11, a12, a21, a22, c1, c2, inv_det = w
    held = (c1 == a11) & (c2 == a12)
    if static:
        k_r = br * inv_det
        return (k_r + (bv - br)) if held else (bv + c1 * k_r), k_r, 0.0
    kr = ((1.0 - a22) * br + a12 * bz) * inv_det
    kz = ((1.0 - a11) * bz + a21 * br) * inv_det
    return (kr + (bv - br)) if held else (bv + c1 * kr + c2 * kz), kr, kz


_GROWTH_MAX = 0.25  # largest h*Re(lambda) of the (vr, z) Jacobian a ROS2 step may take
_MAX_SPLIT = 256  # cap on the parts of a step split for a fast-growing mode


@nb.njit(**_INLINED)
def _grows_too_fast(h, jr_vr, jr_z, jz_vr, jz_z):
    """Whether the (vr, z) Jacobian has an eigenvalue with ``h*Re(lambda) > _GROWTH_MAX``,
    without a square root: with ``m = _GROWTH_MAX/h`` and the characteristic polynomial
    ``p(x) = x^2 - T*x + D``, some eigenvalue lies beyond ``m`` exactly when ``p(m) < 0``
    (a real root on either side of ``m``) or ``T/2 > m`` (both roots, or the real part
    of a complex pair, beyond it). In ``k = 1/m``: ``p(m)/m^2 = 1 - k*T + k^2*D < 0`` or
    ``k*T > 2``."""
    k = h * (1.0 / _GROWTH_MAX)
    trace = jr_vr + jz_z
    det = jr_vr * jz_z - jr_z * jz_vr
    return (1.0 - k * trace + k * k * det < 0.0) | (k * trace > 2.0)


@nb.njit(**_INLINED)
def _ros2(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h, sqrt_exponent):
    """One ROS2 sub-step of ``h`` [s] from ``(v, vr, z)``, without the lock clamp.

    Returns ``(v, vr, z, omega_r_rate, too_fast)``: the new state, ``d(r*omega)/dt``
    [m/s^2] at the start (for the lock-event predictor) and whether the Jacobian there
    has a mode growing too fast for ``h`` (:func:`_grows_too_fast`)."""
    literally(kid)
    fv, fr, fz, _, jv_vr, jr_vr, jz_vr, jv_z, jr_z, jz_z = _plant_terms(
        kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, _ON, sqrt_exponent
    )
    too_fast = _grows_too_fast(h, jr_vr, jr_z, jz_vr, jz_z)
    gh = _GAMMA * h
    # No z for the static built-in models (a compile-time constant): W is then its vr
    # entry and the v row, and the solve does not wait for the z terms, which are 0.
    static = (
        kid == KERNEL_PSEUDO_STATIC
        or kid == KERNEL_PARAMETER_BASED
        or kid == KERNEL_BURCKHARDT
        or kid == KERNEL_MAGIC_FORMULA
    )
    a11, a12, a21, a22 = gh * jr_vr, gh * jr_z, gh * jz_vr, gh * jz_z
    det = (1.0 - a11) if static else (1.0 - a22) * (1.0 - a11) - a12 * a21
    w = (a11, a12, a21, a22, gh * jv_vr, gh * jv_z, 1.0 / det)
    k1v, k1r, k1z = _solve_w(w, fv, fr, fz, static)
    fvs, frs, fzs, _, _, _, _, _, _, _ = _plant_terms(
        kid,
        force,
        fp,
        pt,
        work,
        has_state,
        c,
        v + h * k1v,
        vr + h * k1r,
        z + h * k1z,
        pb,
        road,
        _OFF,
        sqrt_exponent,
    )
    k2v, k2r, k2z = _solve_w(w, fvs - 2.0 * k1v, frs - 2.0 * k1r, fzs - 2.0 * k1z, static)
    return (
        v + h * (1.5 * k1v + 0.5 * k2v),
        vr + h * (1.5 * k1r + 0.5 * k2r),
        z + h * (1.5 * k1z + 0.5 * k2z),
        fv - fr,
        too_fast,
    )


@nb.njit(cache=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def plant_substep(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h):
    """:func:`_ros2` as a function of its own (the scalar path's building block)."""
    literally(kid)
    return _ros2(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h, _OFF)


@nb.njit(inline="always")
def wheel_substep(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h):
    """:func:`plant_substep` with the lock-up located; returns ``(v, vr, z)``.

    A lock-up inside the step is detected when the step ends at ``omega <= 0``, or when
    the linear predictor ``r*omega + h*d(r*omega)/dt`` crosses 0 and the brake holds a
    wheel at rest. The step is then split at the crossing (interpolated), ``omega`` is
    set to 0 there and the rest is taken from the locked state. Without the split the
    kink of the lock costs first-order error at every lock-up, and a step whose second
    stage falls past the kink ends just short of 0 with half the deceleration, which the
    observer would read as a jump in friction."""
    v1, vr1, z1, omega_r_rate, _ = plant_substep(
        kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h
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
            kid, force, fp, pt, work, has_state, c, v, v, z, pb, road, _OFF, _OFF
        )
        if fr_l != fv_l:  # the brake would not hold a wheel at rest: no lock-up
            return v1, vr1, z1
        frac = omega_r0 / (omega_r0 - predicted)
    else:
        frac = omega_r0 / (omega_r0 - omega_r1)
    va, _, za, _, _ = plant_substep(
        kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, frac * h
    )
    v1, vr1, z1, _, _ = plant_substep(
        kid, force, fp, pt, work, has_state, c, va, va, za, pb, road, (1.0 - frac) * h
    )
    return v1, min(vr1, v1), z1


@nb.njit(inline="always")
def _split_count(kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, h):
    """The number of equal parts (a power of 2, at most ``_MAX_SPLIT``) that a step of
    ``h`` [s] from ``(v, vr, z)`` needs for no mode of the Jacobian there to grow too
    fast for ROS2 (:func:`_grows_too_fast`); 1 for nearly every step."""
    _, _, _, _, _, jr_vr, jz_vr, _, jr_z, jz_z = _plant_terms(
        kid, force, fp, pt, work, has_state, c, v, vr, z, pb, road, _ON, _OFF
    )
    m = 1
    while m < _MAX_SPLIT and _grows_too_fast(h / m, jr_vr, jr_z, jz_vr, jz_z):
        m *= 2
    return m


# Entries of the settings vector of :func:`advance`.
S_LAG, S_N_SUB, S_H, S_V_STOP, S_V_FINE, S_OMEGA_NOISE, S_OBSERVER = range(7)
S_BUILD, S_DUMP, S_SWITCH = 7, 8, 9  # [psi] per sub-step, [psi] per sub-step, sub-step b
N_SETTINGS = 10
_MAX_FINE = 64  # cap on the low-speed subdivision of a sub-step

# Rows of the scratch array ``st[N_ROWS, N]`` that :func:`advance` works on: one column per
# car (structure of arrays, so that the loops over cars vectorise). R_THETA and the
# N_SURFACE rows from R_Q hold the car's road record (:func:`_road`). R_CMD is the command
# in effect, R_NEXT the one that takes effect at the dead time's sub-step ``b``.
R_V, R_VR, R_Z, R_X, R_T, R_PB, R_CMD, R_THETA, R_STATUS, R_NEXT, R_Q = range(11)
N_ROWS = R_Q + N_SURFACE  # then a row of work space for user models, and the low-speed
# pass's rows: the cars below v_fine, packed (column k: the k-th of them), for
# :func:`_low_speed_pass`, with their road records in L_THETA and from L_Q.
L_CAR, L_V, L_VR, L_Z, L_PB, L_THETA, L_HF, L_PARTS, L_OK, L_V1, L_VR1, L_Z1, L_Q = range(
    N_ROWS + 1, N_ROWS + 14
)
N_SCRATCH = L_Q + N_SURFACE
# R_STATUS of a car after a sub-step's first pass.
FROZEN, REGULAR, SPECIAL = 0.0, 1.0, 2.0


@nb.njit(**_INLINED)
def _road(st, row_theta, row_q, i):
    """The road record of column ``i`` of ``st``: ``(theta, q0, q1, q2, q3)``, the road
    parameter and the ``N_SURFACE`` entries from row ``row_q`` (a surface model's
    parameters for this car; unused by the other models, whose loads LLVM drops)."""
    return (
        st[row_theta, i], st[row_q, i], st[row_q + 1, i], st[row_q + 2, i], st[row_q + 3, i]
    )


@nb.njit(**_INLINED)
def _actuate(pb, u, lag, up, down):
    """The applied pressure after one sub-step of the modulator from ``pb`` [psi] under
    the command in effect ``u`` [psi]: ``pb + clip(lag*(u - pb), -down, up)`` with
    ``up = build_rate*h`` and ``down = dump_rate*h`` [psi] (inf: unlimited), or ``pb``
    while ``u < 0`` (``HOLD``)."""
    step = min(max(lag * (u - pb), -down), up)
    return pb if u < 0.0 else pb + step


@nb.njit(cache=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def car_substep(kid, force, fp, pt, work, has_state, c, st, i, act, h, v_stop, v_fine):
    """The general sub-step of car ``i`` (any model, any state), in place in ``st``.

    Below ``v_fine`` the sub-step is split into ``ceil(v_fine/v)`` equal parts: the slip
    time constant falls in proportion to ``v``. A part whose Jacobian has a mode growing
    too fast for it is split again (:func:`_split_count`). Every part locates lock-ups
    (:func:`wheel_substep`). When ``v`` crosses ``v_stop`` the state is interpolated to
    the crossing. Returns whether the car is still moving."""
    literally(kid)
    v = st[R_V, i]
    vr = st[R_VR, i]
    z = st[R_Z, i]
    pb = _actuate(st[R_PB, i], st[R_CMD, i], act[0], act[1], act[2])
    n_fine = 1 if v >= v_fine else min(int(math.ceil(v_fine / v)), _MAX_FINE)
    hf = h / n_fine
    v1, vr1, z1 = v, vr, z
    road = _road(st, R_THETA, R_Q, i)
    for _ in range(n_fine):
        m = _split_count(kid, force, fp, pt, work, has_state, c, v1, vr1, z1, pb, road, hf)
        for _ in range(m):
            v1, vr1, z1 = wheel_substep(
                kid, force, fp, pt, work, has_state, c, v1, vr1, z1, pb, road, hf / m
            )
    return _car_store(st, i, v, vr, z, v1, vr1, z1, pb, h, v_stop)


@nb.njit(**_INLINED)
def _car_store(st, i, v, vr, z, v1, vr1, z1, pb, h, v_stop):
    """The end of :func:`car_substep`: car ``i`` from ``(v, vr, z)`` to ``(v1, vr1, z1)``
    under pressure ``pb``, interpolated to the stop when ``v1`` is at or below ``v_stop``;
    returns whether it is still moving."""
    frac = 1.0
    moving = v1 > v_stop
    if not moving:  # stop at the crossing, interpolated within the sub-step
        frac = (v - v_stop) / (v - v1)
        v1 = v_stop
        vr1 = vr + frac * (vr1 - vr)
        z1 = z + frac * (z1 - z)
    st[R_X, i] += frac * h * 0.5 * (v + v1)
    st[R_T, i] += frac * h
    st[R_V, i] = v1
    st[R_VR, i] = vr1
    st[R_Z, i] = z1
    st[R_PB, i] = pb
    return moving


@nb.njit(cache=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def _regular_pass(kid, force, fp, pt, work, c, st, act, h, v_stop, v_fine):
    """First pass of a sub-step for a built-in model, over all cars, written without
    branches so that it vectorises: one plain ROS2 step per car.

    A car whose step is regular (above ``v_fine``, no lock-up inside the step, no mode
    growing too fast for it, still above ``v_stop`` at its end) is advanced;
    ``R_STATUS`` marks it ``REGULAR``. Cars at or below ``v_stop`` are ``FROZEN``. The
    others are left untouched and marked ``SPECIAL``, for :func:`_low_speed_pass` (those
    below ``v_fine``) and then :func:`car_substep` (the same arithmetic on regular
    steps). The LuGre models' Stribeck exponent must be 0.5 here (``sqrt_exponent``)."""
    literally(kid)
    for i in range(st.shape[1]):
        v = st[R_V, i]
        vr = st[R_VR, i]
        z = st[R_Z, i]
        pb_old = st[R_PB, i]
        pb = _actuate(pb_old, st[R_CMD, i], act[0], act[1], act[2])
        v1, vr1, z1, omega_r_rate, too_fast = _ros2(
            kid, force, fp, pt, work, _OFF, c, v, vr, z, pb, _road(st, R_THETA, R_Q, i), h, _ON
        )
        omega_r0 = v - vr
        lock_event = (omega_r0 > 0.0) & ((v1 - vr1 <= 0.0) | (omega_r0 + h * omega_r_rate <= 0.0))
        active = v > v_stop
        regular = active & (v >= v_fine) & (v1 > v_stop) & (not lock_event) & (not too_fast)
        st[R_STATUS, i] = REGULAR if regular else (SPECIAL if active else FROZEN)
        st[R_X, i] += h * 0.5 * (v + v1) if regular else 0.0
        st[R_T, i] += h if regular else 0.0
        st[R_V, i] = v1 if regular else v
        st[R_VR, i] = min(vr1, v1) if regular else vr
        st[R_Z, i] = z1 if regular else z
        st[R_PB, i] = pb if regular else pb_old


@nb.njit(**_INLINED)
def _pack_slow(st, act, h, v_fine, surfaces):
    """:func:`_low_speed_pass`'s cars (``SPECIAL`` and below ``v_fine``) packed into the
    ``L_*`` rows, with their applied pressure, part length and surface records (with
    ``surfaces``, 1.0 for a surface model); returns ``(cars, most parts)``."""
    m = 0
    parts_max = 0
    for i in range(st.shape[1]):
        v = st[R_V, i]
        if st[R_STATUS, i] == SPECIAL and v < v_fine:
            parts = min(int(math.ceil(v_fine / v)), _MAX_FINE)
            parts_max = max(parts_max, parts)
            st[L_CAR, m] = i
            st[L_V, m] = v
            st[L_VR, m] = st[R_VR, i]
            st[L_Z, m] = st[R_Z, i]
            st[L_PB, m] = _actuate(st[R_PB, i], st[R_CMD, i], act[0], act[1], act[2])
            st[L_THETA, m] = st[R_THETA, i]
            if surfaces:
                for j in range(N_SURFACE):
                    st[L_Q + j, m] = st[R_Q + j, i]
            st[L_HF, m] = h / parts
            st[L_PARTS, m] = parts
            st[L_OK, m] = 1.0
            st[L_V1, m] = v
            st[L_VR1, m] = st[R_VR, i]
            st[L_Z1, m] = st[R_Z, i]
            m += 1
    return m, parts_max


@nb.njit(**_INLINED)
def _unpack_slow(st, m, h, v_stop):
    """The packed cars of :func:`_low_speed_pass` that it advanced back into their
    columns, ``REGULAR``."""
    for k in range(m):
        v1 = st[L_V1, k]
        if st[L_OK, k] != 0.0 and v1 > v_stop:
            i = int(st[L_CAR, k])
            st[R_X, i] += h * 0.5 * (st[L_V, k] + v1)
            st[R_T, i] += h
            st[R_V, i] = v1
            st[R_VR, i] = st[L_VR1, k]
            st[R_Z, i] = st[L_Z1, k]
            st[R_PB, i] = st[L_PB, k]
            st[R_STATUS, i] = REGULAR


@nb.njit(cache=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def _low_speed_pass(kid, force, fp, pt, work, c, st, act, h, v_stop, v_fine):
    """Second pass of a sub-step for a built-in model: the cars the first pass left for
    being below ``v_fine`` (``SPECIAL``, ``v_stop < v < v_fine``), whose sub-step is
    ``n = min(ceil(v_fine/v), 64)`` parts of ``h/n`` (:func:`car_substep`), advanced
    together: packed into the ``L_*`` rows, then one vectorised loop over them per part.

    A car is advanced (``REGULAR``) when none of its parts has a lock-up event (the test
    of :func:`wheel_substep`) or a mode growing too fast for it, and it ends above
    ``v_stop``; the others are left as they were, ``SPECIAL``, for :func:`car_substep`.
    Distance and time as there: trapezoid of the sub-step's end speeds over ``h``."""
    literally(kid)
    surfaces = _ON if kid == KERNEL_BURCKHARDT or kid == KERNEL_MAGIC_FORMULA else _OFF
    m, parts_max = _pack_slow(st, act, h, v_fine, surfaces)
    for j in range(parts_max):
        for k in range(m):
            v = st[L_V1, k]
            vr = st[L_VR1, k]
            z = st[L_Z1, k]
            hf = st[L_HF, k]
            v1, vr1, z1, omega_r_rate, too_fast = _ros2(
                kid,
                force,
                fp,
                pt,
                work,
                _OFF,
                c,
                v,
                vr,
                z,
                st[L_PB, k],
                _road(st, L_THETA, L_Q, k),
                hf,
                _ON,
            )
            omega_r0 = v - vr
            event = (omega_r0 > 0.0) & ((v1 - vr1 <= 0.0) | (omega_r0 + hf * omega_r_rate <= 0.0))
            event = event | too_fast
            run = (j < st[L_PARTS, k]) & (st[L_OK, k] != 0.0)
            st[L_OK, k] = 0.0 if run and event else st[L_OK, k]
            st[L_V1, k] = v1 if run else v
            st[L_VR1, k] = min(vr1, v1) if run else vr
            st[L_Z1, k] = z1 if run else z
    _unpack_slow(st, m, h, v_stop)


@nb.njit(**_INLINED)
def _observe_car(oc, st, obs, i, omega_meas, v_stop):
    """The observer's sub-step of car ``i`` on ``omega_meas`` if the car moved and is
    still moving (written as selects, so that the loop over cars vectorises)."""
    run = (st[R_STATUS, i] != FROZEN) & (st[R_V, i] > v_stop)
    omega_hat, v_hat, nu, nu_eq, mu_hat, e_y = observer_substep(
        oc,
        obs[OMEGA_HAT, i],
        obs[V_HAT, i],
        obs[NU_EQ, i],
        obs[MU_HAT, i],
        omega_meas,
        st[R_PB, i],
    )
    obs[OMEGA_HAT, i] = omega_hat if run else obs[OMEGA_HAT, i]
    obs[V_HAT, i] = v_hat if run else obs[V_HAT, i]
    obs[NU, i] = nu if run else obs[NU, i]
    obs[NU_EQ, i] = nu_eq if run else obs[NU_EQ, i]
    obs[MU_HAT, i] = mu_hat if run else obs[MU_HAT, i]
    obs[E_Y, i] = e_y if run else obs[E_Y, i]
    obs[OMEGA_MEAS, i] = omega_meas if run else obs[OMEGA_MEAS, i]


@nb.njit(cache=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def _observer_pass(oc, inv_r, st, obs, noise, k, omega_noise, v_stop):
    """The observer's sub-step for every car that moved and is still moving, on the
    wheel speed at the sub-step's end (vectorised: the others keep their values). The
    noise-free loop does not touch ``noise``, whose column ``k`` is strided."""
    if omega_noise > 0.0:
        for i in range(st.shape[1]):
            omega = (st[R_V, i] - st[R_VR, i]) * inv_r
            omega_meas = omega + omega_noise * abs(omega) * noise[i, k]
            _observe_car(oc, st, obs, i, omega_meas, v_stop)
    else:
        for i in range(st.shape[1]):
            _observe_car(oc, st, obs, i, (st[R_V, i] - st[R_VR, i]) * inv_r, v_stop)


_N_PARAMS = 9  # length of the parameter tuple (the longest built-in vector)


@nb.njit(**_INLINED)
def param_tuple(fp):
    """The first ``_N_PARAMS`` entries of ``fp`` as a tuple, zero-padded: loop-invariant
    scalars for the compiler (array entries are reloaded after every store)."""
    return (
        fp[0] if fp.size > 0 else 0.0,
        fp[1] if fp.size > 1 else 0.0,
        fp[2] if fp.size > 2 else 0.0,
        fp[3] if fp.size > 3 else 0.0,
        fp[4] if fp.size > 4 else 0.0,
        fp[5] if fp.size > 5 else 0.0,
        fp[6] if fp.size > 6 else 0.0,
        fp[7] if fp.size > 7 else 0.0,
        fp[8] if fp.size > 8 else 0.0,
    )


@nb.njit(inline="always")
def _substeps(kid, force, fp, pt, work, has_state, c, oc, st, obs, noise, settings):
    """All sub-steps of one control period, then ``mu`` at its end (returned in
    ``st[R_STATUS]``). Inlined in :func:`advance`; the passes it calls are compiled once
    per model (``kid`` is made a compile-time constant with ``literally``), so that a
    model's first use compiles only its own formulas."""
    act = (settings[S_LAG], settings[S_BUILD], settings[S_DUMP])
    switch = int(settings[S_SWITCH])
    n_sub = int(settings[S_N_SUB])
    h = settings[S_H]
    v_stop = settings[S_V_STOP]
    v_fine = settings[S_V_FINE]
    omega_noise = settings[S_OMEGA_NOISE]
    observer_on = settings[S_OBSERVER] != 0.0
    state = _ON if has_state else _OFF
    n = st.shape[1]
    # The vectorised pass holds the LuGre models' Stribeck exponent 0.5 (their default) only.
    lugre = kid == KERNEL_LUGRE_DYNAMIC or kid == KERNEL_PSEUDO_STATIC
    general = kid == KERNEL_USER or (lugre and pt[_ALPHA] != 0.5)
    for k in range(n_sub):
        if k == switch and k > 0:  # the dead time's next command takes effect
            for i in range(n):
                st[R_CMD, i] = st[R_NEXT, i]
        if general:  # every step through the general path
            for i in range(n):
                st[R_STATUS, i] = SPECIAL if st[R_V, i] > v_stop else FROZEN
        else:
            _regular_pass(kid, force, fp, pt, work, c, st, act, h, v_stop, v_fine)
            _low_speed_pass(kid, force, fp, pt, work, c, st, act, h, v_stop, v_fine)
        for i in range(n):
            if st[R_STATUS, i] == SPECIAL:
                moving = car_substep(
                    kid, force, fp, pt, work, state, c, st, i, act, h, v_stop, v_fine
                )
                st[R_STATUS, i] = SPECIAL if moving else FROZEN
        if observer_on:
            _observer_pass(oc, c[1], st, obs, noise, k, omega_noise, v_stop)
    for i in range(n):
        st[R_STATUS, i] = _friction(
            kid,
            force,
            fp,
            pt,
            work,
            state,
            st[R_VR, i],
            st[R_V, i],
            st[R_Z, i],
            _road(st, R_THETA, R_Q, i),
            _OFF,
            _OFF,
        )[0]


@nb.njit(**_INLINED)
def _load(plant, obs, pressure_cmd, theta, surface, settings, st, ob, r, surfaces):
    """The cars' state into the scratch ``st`` and ``ob`` (:func:`advance`): ``vr = v -
    r*omega``, the command in effect and the next one (the dead time's queue moves on),
    theta, and with ``surfaces`` (1.0: a surface model) the cars' surface records."""
    n = plant.shape[0]
    q = plant.shape[1] - N_PLANT
    switch = int(settings[S_SWITCH])
    for i in range(n):
        st[R_V, i] = plant[i, V]
        st[R_VR, i] = plant[i, V] - r * plant[i, OMEGA]
        st[R_Z, i] = plant[i, Z]
        st[R_X, i] = plant[i, X]
        st[R_T, i] = plant[i, T]
        st[R_PB, i] = plant[i, PB]
        nxt = pressure_cmd[i] if q == 0 else plant[i, N_PLANT]  # the dead time's queue
        for j in range(N_PLANT, N_PLANT + q - 1):
            plant[i, j] = plant[i, j + 1]
        if q > 0:
            plant[i, N_PLANT + q - 1] = pressure_cmd[i]
        st[R_NEXT, i] = nxt
        st[R_CMD, i] = nxt if switch == 0 else plant[i, CMD]
        st[R_THETA, i] = theta[i]
        for j in range(N_OBS):
            ob[j, i] = obs[i, j]
    if surfaces:
        for i in range(n):
            for j in range(N_SURFACE):
                st[R_Q + j, i] = surface[i, j]


@nb.njit(**_INLINED)
def _store(plant, obs, st, ob, inv_r):
    """The scratch back into the cars' state (:func:`advance`); ``mu`` from ``R_STATUS``."""
    for i in range(plant.shape[0]):
        v = st[R_V, i]
        plant[i, V] = v
        plant[i, OMEGA] = (v - st[R_VR, i]) * inv_r
        plant[i, Z] = st[R_Z, i]
        plant[i, X] = st[R_X, i]
        plant[i, T] = st[R_T, i]
        plant[i, PB] = st[R_PB, i]
        plant[i, CMD] = st[R_CMD, i]
        plant[i, MU] = st[R_STATUS, i]
        for j in range(N_OBS):
            obs[i, j] = ob[j, i]


def _advance(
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
):
    """Advance every car (in place) over one control period with the pressure command
    ``pressure_cmd[i]`` [psi] (``HOLD`` < 0: hold) issued at its start, in effect after
    the modulator's dead time (module docstring), and road ``theta[i]``; the observer runs at every
    physics sub-step on the measured wheel speed. ``surface[N, N_SURFACE]``: each car's
    parameter vector, read by the surface models (Burckhardt, Magic Formula) instead of
    ``fp``, so that each car may be on a surface of its own; ignored by the others.

    ``kid, force, fp, has_state``: the friction model (its ``kernel_id``, compiled
    ``force``, parameter vector, whether it has state ``z``). ``veh``: vehicle vector.
    ``oc``: the observer's constants (:func:`observer.kernel.observer_constants` as an
    array). ``plant[N, N_PLANT + q]`` (``q``: the dead time's whole control periods) and
    ``obs[N, N_OBS]``: states. ``noise[N, n_sub]``: standard normal draws, used only
    when the wheel-speed noise fraction is > 0. ``settings``: ``(lag, n_sub, h, v_stop,
    v_fine, omega_noise, observer_on, build_rate*h, dump_rate*h, b)`` (``S_*``).
    ``st[N_SCRATCH, N]`` and ``ob[N_OBS, N]``: scratch, owned by the caller so that a
    period allocates nothing (one car's period costs about 2 us; an allocation ~0.1 us).

    Each sub-step is one pass over all cars that vectorises (built-in models: the
    regular steps), a vectorised pass over the cars below ``v_fine`` (built-in models),
    then the cars with an event (lock-up, the stop; every step of user models) one by
    one, then the observer of every car (vectorised). Cars at or below ``v_stop`` are
    left untouched. ``plant[:, MU]`` is the friction coefficient at the period's end.
    """
    work = st[N_ROWS]  # user models' dz/dt output (entry 0)
    pt = param_tuple(fp)
    c = _constants(veh)
    surfaces = _ON if kid == KERNEL_BURCKHARDT or kid == KERNEL_MAGIC_FORMULA else _OFF
    _load(plant, obs, pressure_cmd, theta, surface, settings, st, ob, c[0], surfaces)
    _substeps(kid, force, fp, pt, work, has_state, c, observer_tuple(oc), st, ob, noise, settings)
    _store(plant, obs, st, ob, c[1])

# The kernels' compile options: no reference counting, numpy's error model (a division by
# 0 gives inf or nan), multiply-add fusion (module docstring).
KERNEL_OPTIONS = {"error_model": "numpy", "_nrt": False, "fastmath": {"contract"}}
advance = nb.njit(cache=True, **KERNEL_OPTIONS)(_advance)
# The same for a compiled caller with KERNEL_OPTIONS to inline (numba's IR): numba links
# a compiled callee's code into its caller and optimises and compiles it again there, so
# that a caller of ``advance`` would compile the whole core twice.
advance_inline = nb.njit(inline="always")(_advance)
