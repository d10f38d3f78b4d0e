"""The observer's discrete update, inlined by the compiled core at every physics step.

Why implicit: near ``e_y = 0`` the injection acts as a gain ``(r/J)*K/delta ~ 1.1e6 1/s``,
so explicit integration is stable only below ~1.8 microseconds. Backward Euler in ``e_y``
(injection and ``g2`` term taken at the end of the step) is stable at any step and gives,
during sliding, the step-averaged injection: ``nu`` is then the equivalent injection
without chattering. The scalar equation it gives,

    e*(1 + h*g2 + h*k/(|e| + delta)) = b,      k = r*K/J,

with ``b`` the output error predicted without injection, has ``sgn(e) = sgn(b)`` and
``|e|`` the positive root of ``a*|e|^2 + (a*delta + h*k - |b|)*|e| - |b|*delta = 0``,
``a = 1 + h*g2``, evaluated in the cancellation-free form.

Locked wheel: the plant's brake is a friction torque that holds the wheel at 0; the
observer's model gets the same constraint (``omega_hat >= 0``). While it holds, the
friction is not observable from the wheel speed, so ``nu_eq`` and ``mu_hat`` keep their
last value and ``v_hat`` is propagated with it.
"""

from __future__ import annotations

import math

import numba as nb

# Columns of the observer state array ``obs[N, N_OBS]``.
OMEGA_HAT, V_HAT, NU, NU_EQ, MU_HAT, E_Y, OMEGA_MEAS = range(7)
N_OBS = 7
OBS_COLUMNS = ("omega_hat", "v_hat", "nu", "nu_eq", "mu_hat", "e_y", "omega_measured")

# Entries of the observer parameter vector ``op`` handed to the core.
G1, G2, K_GAIN, DELTA, TAU_EQ, TAU_MU = range(6)


def filter_lag(h, tau):
    """Exact first-order filter factor ``1 - exp(-h/tau)``; 1 (no filter) for tau = 0."""
    return 1.0 if tau <= 0.0 else -math.expm1(-h / tau)


def observer_constants(op, r, inv_j, sigma_v_g, sigma_w, kb, m, fn, h):
    """The constant tuple of :func:`observer_substep` for step ``h`` [s]: ``(h, g1,
    delta, hk, sigma_v*g, sigma_w/J, kb/J, 4/m, lag_eq, lag_mu, 1/Fn, a, 1/(2a), K/hk)``
    with ``hk = h*r*K/J`` and ``a = 1 + h*g2``.

    Python, computed once per simulator (``envs.simulator``): the core reads the tuple
    from an array (:func:`observer_tuple`). The arithmetic is IEEE double precision as
    in compiled code without fused multiply-adds, and ``math.expm1`` is the C library's
    in both."""
    a = 1.0 + h * op[G2]
    return (
        h,
        op[G1],
        op[DELTA],
        h * r * op[K_GAIN] * inv_j,
        sigma_v_g,
        sigma_w * inv_j,
        kb * inv_j,
        4.0 / m,
        filter_lag(h, op[TAU_EQ]),
        filter_lag(h, op[TAU_MU]),
        1.0 / fn,
        a,
        0.5 / a,
        1.0 / (h * r * inv_j),  # K/hk [N s/rad]: nu from the output-error residual
    )



@nb.njit(cache=True, forceinline=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def observer_tuple(oc):
    """The array of :func:`observer_constants` back as its tuple (loop-invariant scalars)."""
    return (
        oc[0], oc[1], oc[2], oc[3], oc[4], oc[5], oc[6], oc[7], oc[8], oc[9], oc[10],
        oc[11], oc[12], oc[13],
    )


@nb.njit(cache=True, inline="always", error_model="numpy")
def implicit_output_error(b, a, inv_2a, hk, delta):
    """``e`` solving ``e*(a + hk/(|e| + delta)) = b`` (module docstring); ``inv_2a =
    1/(2a)``, a constant, so that the vectorised pass divides twice, not three times."""
    b_abs = abs(b)
    q = a * delta + hk - b_abs
    root = math.sqrt(q * q + 4.0 * a * b_abs * delta)
    if q >= 0.0:
        e_abs = 2.0 * b_abs * delta / (q + root)
    else:
        e_abs = (root - q) * inv_2a
    return e_abs if b >= 0.0 else -e_abs


@nb.njit(cache=True, forceinline=True, error_model="numpy", _nrt=False, fastmath={"contract"})
def observer_substep(oc, omega_hat, v_hat, nu_eq, mu_hat, omega_meas, pb):
    """One step of ``h`` [s] with measured wheel speed ``omega_meas`` [rad/s] at its end
    and applied pressure ``pb`` [psi] over it; ``oc`` from :func:`observer_constants`.
    Returns ``(omega_hat, v_hat, nu, nu_eq, mu_hat, e_y)``; ``nu`` and ``nu_eq`` in N.
    """
    (
        h, g1, delta, hk, drag, damp_w, kb_over_j, four_over_m, lag_eq, lag_mu, inv_fn, a,
        inv_2a, k_over_hk,
    ) = oc
    # Output error predicted by the injection-free part (explicit), then made implicit.
    omega_free = omega_hat + h * (-damp_w * omega_hat - kb_over_j * pb)
    b = omega_meas - omega_free
    e = implicit_output_error(b, a, inv_2a, hk, delta)
    if omega_meas <= 0.0 or omega_meas - e < 0.0:
        # The wheel is locked, or the estimated one would turn backwards: the brake (a
        # friction torque) holds both at 0. Friction is then not observable (the brake
        # torque balances whatever the road gives), so the estimate is held and v_hat
        # dead-reckons with it; omega_hat stays at 0 instead of running away.
        v_hat = v_hat + h * (-drag * v_hat - four_over_m * nu_eq)
        return 0.0, v_hat, nu_eq, nu_eq, mu_hat, omega_meas
    # nu = K*e/(|e| + delta) = (K/hk)*(b - a*e) by the implicit equation: no division
    nu = k_over_hk * (b - a * e)
    v_hat = v_hat + h * (-drag * v_hat + g1 * e - four_over_m * nu)
    nu_eq = nu_eq + lag_eq * (nu - nu_eq)
    mu_hat = mu_hat + lag_mu * (nu_eq * inv_fn - mu_hat)
    return omega_meas - e, v_hat, nu, nu_eq, mu_hat, e
