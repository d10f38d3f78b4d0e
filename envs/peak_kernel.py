"""Compiled kernels of the peak estimators: the road's friction potential (the peak slip
``lambda*`` and the peak friction ``mu_max``, docs/model.md section 11) estimated online,
per car, from the observer's outputs.

**The recursive fit** (``rls_update``). The curve family is Burckhardt's without its speed
factor, ``mu(s) = c1*(1 - exp(-c2*s)) - c3*s``. For each ``c2`` of a fixed grid
``c2_1 < ... < c2_K`` the model is linear in ``(c1, c3)``, so an exponentially weighted
least-squares fit is exact from the sufficient statistics, updated per sample ``(s, y)``
(``s`` the slip, ``y`` the friction) with the forgetting factor ``f = exp(-dt/memory)``::

    A_j <- f*A_j + phi_j*phi_j',  b_j <- f*b_j + phi_j*y,  yy <- f*yy + y^2,  W <- f*W + 1
    phi_j = (1 - exp(-c2_j*s), -s)
    (c1, c3)_j = (A_j + ridge*I)^-1 b_j,   r_j = yy - 2*theta_j'b_j + theta_j'A_j*theta_j

A sample counts only while the slip exceeds ``slip_floor`` and the speed ``speed_floor``
(below that the slip is noise over a small speed): then nothing is forgotten either, and
the estimate holds. The ``K`` fits are averaged with the weights of a posterior over the
grid, ``w_j ~ exp(-(r_j - r_min)/(2*sigma^2) - ln(c2_j/prior_c2)^2/(2*prior_width^2))``,
``sigma^2 = max(r_min/(W - 3), noise_floor^2)``; each fit's peak is in closed form::

    lambda_j = ln(c1*c2/c3)/c2  in [slip_min, top]  (top when c3 <= 0 or c1*c2 <= c3)
    mu_j     = c1*(1 - exp(-c2*lambda_j)) - c3*lambda_j,    top = min(lock_slip, s_max + reach)

``s_max`` the largest (lagged) slip met in the stop: the fit does not place the peak
more than ``reach`` beyond the slips it has seen, where the curve is extrapolation; a
controller that tracks the estimate then climbs towards a peak beyond them by at most
``reach`` at a time.

and the outputs are ``lambda_star_hat = sum w_j*lambda_j``, ``mu_max_hat = sum w_j*mu_j``
and ``lambda_star_std``, the posterior standard deviation of ``lambda_j``. Before
``min_samples`` samples the outputs are the prior ``prior_lambda``, the current friction
and ``prior_std``. The slip is first given the lag of the observer's ``mu_hat`` filter
(``s += lag_gain*(slip - s)``, ``lag_gain = 1 - exp(-dt/tau_mu)``, 1 without a filter), so
that the two signals pair alike.

**The learned correction** (``learned_update``). The same fit, then a small network
(``tanh`` layers) maps the fit's ``features`` (the posterior weights, the fit's outputs,
the current slip, friction and speed, the time since the onset, the largest slip met) to
a bounded correction of the fit's outputs: ``lambda_star_hat`` moves by at most
``lambda_gain`` and stays within the fit's bound ``top``, ``mu_max_hat`` by at most a
share ``mu_gain``; the standard deviation stays the fit's.

Everything here is per car, on rows ``[lo, hi)`` of arrays the caller owns, and
allocates nothing but the per-call scratch of the network.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .vecmath import vexp, vexpm1, vlog

PEAK_NAMES = ("lambda_star_hat", "mu_max_hat", "lambda_star_std")  # the outputs, in order
P_LAMBDA, P_MU, P_STD = range(3)
N_PEAK = len(PEAK_NAMES)

# The fit's settings vector (fit_vector): these fields, the c2 grid, its prior penalties.
FIT_FIELDS = (
    "memory", "slip_floor", "speed_floor", "lock_slip", "slip_min", "ridge", "prior_c2",
    "prior_width", "noise_floor", "min_samples", "prior_lambda", "prior_std", "speed_scale",
    "time_scale", "output_every", "reach", "speed_ref", "change_threshold", "change_time",
    "onset_skip",
)
(F_MEMORY, F_SLIP_FLOOR, F_SPEED_FLOOR, F_LOCK, F_SLIP_MIN, F_RIDGE, F_PRIOR_C2,
 F_PRIOR_WIDTH, F_NOISE_FLOOR, F_MIN_SAMPLES, F_PRIOR_LAMBDA, F_PRIOR_STD, F_SPEED_SCALE,
 F_TIME_SCALE, F_OUTPUT_EVERY, F_REACH, F_SPEED_REF, F_CHANGE_THRESHOLD,
 F_CHANGE_TIME, F_ONSET_SKIP) = range(len(FIT_FIELDS))
F_GRID = len(FIT_FIELDS)


def fit_vector(settings: dict, grid: np.ndarray) -> np.ndarray:
    """The fit's settings vector: ``FIT_FIELDS`` from ``settings``, the ``K`` values of
    ``c2`` in ``grid``, then each one's prior penalty ``ln(c2/prior_c2)^2/(2*prior_width^2)``."""
    penalty = 0.5 * (np.log(grid / settings["prior_c2"]) / settings["prior_width"]) ** 2
    return np.concatenate([[float(settings[k]) for k in FIT_FIELDS], grid, penalty])


@nb.njit(cache=True, _nrt=False, inline="always")
def _grid_size(fit):
    return (fit.size - F_GRID) // 2

# A car's state: these entries, then nine statistics of the grid points, each stored for
# all K points in a row (A11, A12, A13, A22, A23, A33, b1, b2, b3; K values each).
STATE_FIELDS = ("slip", "yy", "weight", "time", "slip_max", "periods", "speed", "error",
                "c1", "c2", "c3")
(S_SLIP, S_YY, S_W, S_TIME, S_SLIP_MAX, S_PERIODS, S_SPEED, S_ERROR, S_C1, S_C2,
 S_C3) = range(len(STATE_FIELDS))
S_BANK = len(STATE_FIELDS)
N_STATS = 9

N_FIT_FEATURES = 8  # the features besides the K posterior weights


def state_width(k: int) -> int:
    """Floats of a car's state for a grid of ``k`` values of ``c2``."""
    return S_BANK + N_STATS * k


def feature_width(k: int) -> int:
    """Inputs of the learned correction for a grid of ``k`` values of ``c2``."""
    return k + N_FIT_FEATURES


@nb.njit(cache=True, _nrt=False)
def fit_reset(state, i):
    """Forget car ``i``'s samples: a new stop begins."""
    for k in range(state.shape[1]):
        state[i, k] = 0.0


@nb.njit(cache=True, _nrt=False, inline="always")
def _due(state, i, every):
    """Whether car ``i``'s outputs are renewed this period: its first, then every
    ``every``-th (in between they hold)."""
    state[i, S_PERIODS] += 1.0
    return (state[i, S_PERIODS] - 1.0) % every == 0.0


@nb.njit(cache=True, _nrt=False, inline="always")
def _road_changed(state, fit, i, s, mu, dt):
    """Whether car ``i``'s road has changed: the prediction error of its last fitted
    curve (``c1, c2, c3`` of its best grid point at the last renewal of the outputs;
    none before the first), ``e = mu - (c1*(1 - exp(-c2*s)) - c3*s)``, low-passed over
    ``change_time``
    (``E += (1 - exp(-dt/change_time))*(e - E)``), exceeds ``change_threshold`` of the
    predicted friction (at least of 0.05)."""
    predicted = -state[i, S_C1] * vexpm1(-state[i, S_C2] * s) - state[i, S_C3] * s
    gain = -vexpm1(-dt / fit[F_CHANGE_TIME])
    error = state[i, S_ERROR] + gain * (mu - predicted - state[i, S_ERROR])
    state[i, S_ERROR] = error
    return abs(error) > fit[F_CHANGE_THRESHOLD] * max(abs(predicted), 0.05)


@nb.njit(cache=True, _nrt=False, inline="always")
def _absorb(state, fit, i, slip, mu, v, lag_gain, dt, f):
    """Take one sample of car ``i`` into its statistics (module doc; ``f`` the
    forgetting factor ``exp(-dt/memory)``)."""
    s = state[i, S_SLIP] + lag_gain * (slip - state[i, S_SLIP])
    state[i, S_SLIP] = s
    state[i, S_TIME] += dt
    if not (s > fit[F_SLIP_FLOOR] and v > fit[F_SPEED_FLOOR] and math.isfinite(mu)
            and state[i, S_TIME] > fit[F_ONSET_SKIP]):
        return
    state[i, S_SPEED] = v
    if state[i, S_C2] > 0.0 and _road_changed(state, fit, i, s, mu, dt):
        for m in range(S_BANK, state.shape[1]):  # forget the old road's samples
            state[i, m] = 0.0
        for m in (S_YY, S_W, S_SLIP_MAX, S_ERROR, S_C1, S_C2, S_C3):
            state[i, m] = 0.0
    state[i, S_SLIP_MAX] = max(state[i, S_SLIP_MAX], s)
    state[i, S_YY] = f * state[i, S_YY] + mu * mu
    state[i, S_W] = f * state[i, S_W] + 1.0
    k = _grid_size(fit)
    u = (v - fit[F_SPEED_REF]) / fit[F_SPEED_REF]
    stats = state[i, S_BANK : S_BANK + N_STATS * k].reshape((N_STATS, k))
    grid = fit[F_GRID : F_GRID + k]
    for j in range(k):  # contiguous statistics: the loop vectorises
        p1 = -vexpm1(-grid[j] * s)
        p2 = -s
        p3 = p1 * u
        stats[0, j] = f * stats[0, j] + p1 * p1
        stats[1, j] = f * stats[1, j] + p1 * p2
        stats[2, j] = f * stats[2, j] + p1 * p3
        stats[3, j] = f * stats[3, j] + p2 * p2
        stats[4, j] = f * stats[4, j] + p2 * p3
        stats[5, j] = f * stats[5, j] + p3 * p3
        stats[6, j] = f * stats[6, j] + p1 * mu
        stats[7, j] = f * stats[7, j] + p2 * mu
        stats[8, j] = f * stats[8, j] + p3 * mu


@nb.njit(cache=True, _nrt=False, inline="always")
def _grid_fit(state, fit, i, j):
    """``(c1, c3, d, residual)`` of grid point ``j``'s fit for car ``i``: the 3 x 3
    system ``(A + ridge*I) theta = b`` by cofactors, the residual with ``A``."""
    k = _grid_size(fit)
    base = S_BANK + j
    a11, a12, a13 = state[i, base], state[i, base + k], state[i, base + 2 * k]
    a22, a23, a33 = state[i, base + 3 * k], state[i, base + 4 * k], state[i, base + 5 * k]
    b1, b2, b3 = state[i, base + 6 * k], state[i, base + 7 * k], state[i, base + 8 * k]
    ridge = fit[F_RIDGE]
    r11, r22, r33 = a11 + ridge, a22 + ridge, a33 + ridge
    m11 = r22 * r33 - a23 * a23
    m12 = a13 * a23 - a12 * r33
    m13 = a12 * a23 - a13 * r22
    m22 = r11 * r33 - a13 * a13
    m23 = a12 * a13 - r11 * a23
    m33 = r11 * r22 - a12 * a12
    det = r11 * m11 + a12 * m12 + a13 * m13
    c1 = (m11 * b1 + m12 * b2 + m13 * b3) / det
    c3 = (m12 * b1 + m22 * b2 + m23 * b3) / det
    d = (m13 * b1 + m23 * b2 + m33 * b3) / det
    quad = (c1 * c1 * a11 + c3 * c3 * a22 + d * d * a33
            + 2.0 * (c1 * c3 * a12 + c1 * d * a13 + c3 * d * a23))
    resid = state[i, S_YY] - 2.0 * (c1 * b1 + c3 * b2 + d * b3) + quad
    return c1, c3, d, max(resid, 0.0)


@nb.njit(cache=True, _nrt=False)
def best_fit(state, fit, i):
    """``(c1, c2, c3, residual)`` of car ``i``'s grid point of the smallest residual,
    ``c1`` at its last speed: ``c1 + d*u``."""
    best, c1_best, c2_best, c3_best = 1e300, 0.0, 0.0, 0.0
    u = (state[i, S_SPEED] - fit[F_SPEED_REF]) / fit[F_SPEED_REF]
    for j in range(_grid_size(fit)):
        c1, c3, d, resid = _grid_fit(state, fit, i, j)
        if resid < best:
            best, c1_best, c2_best, c3_best = resid, c1 + d * u, fit[F_GRID + j], c3
    return c1_best, c2_best, c3_best, best


@nb.njit(cache=True, _nrt=False, inline="always")
def curve_peak(c1, c2, c3, slip_min, lock_slip):
    """``(lambda, mu)`` of the peak of ``c1*(1 - exp(-c2*s)) - c3*s`` over
    ``[slip_min, lock_slip]``: ``ln(c1*c2/c3)/c2`` when that is an interior maximum, else
    the bound ``lock_slip`` (a curve rising all the way)."""
    if c3 > 0.0 and c1 * c2 > c3:
        lam = min(max(vlog(c1 * c2 / c3) / c2, slip_min), lock_slip)
    else:
        lam = lock_slip
    return lam, -c1 * vexpm1(-c2 * lam) - c3 * lam


@nb.njit(cache=True, _nrt=False, inline="always")
def _posterior(state, fit, i, weights, peaks):
    """The posterior weights of the grid for car ``i`` (normalised, into ``weights``) and
    the averaged ``(lambda, mu, std)`` (module doc; a grid point of weight below 1e-9 of
    the total is left out); ``peaks[2, K]`` is scratch."""
    k = _grid_size(fit)
    u = (state[i, S_SPEED] - fit[F_SPEED_REF]) / fit[F_SPEED_REF]
    best = 1e300
    for j in range(k):
        c1, c3, d, resid = _grid_fit(state, fit, i, j)
        weights[j] = resid
        peaks[0, j], peaks[1, j] = c1 + d * u, c3
        if resid < best:  # the curve the change detection predicts with
            best = resid
            state[i, S_C1], state[i, S_C2], state[i, S_C3] = c1 + d * u, fit[F_GRID + j], c3
    sigma2 = max(best / max(state[i, S_W] - 4.0, 1.0), fit[F_NOISE_FLOOR] ** 2)
    total = 0.0
    for j in range(k):
        weights[j] = vexp(-(weights[j] - best) / (2.0 * sigma2) - fit[F_GRID + k + j])
        total += weights[j]
    lam_sum = mu_sum = lam2_sum = 0.0
    top = min(fit[F_LOCK], state[i, S_SLIP_MAX] + fit[F_REACH])
    for j in range(k):  # the peaks of the grid points that carry weight
        w = weights[j]
        if w > 1e-9 * total:
            lam, mu = curve_peak(peaks[0, j], fit[F_GRID + j], peaks[1, j], fit[F_SLIP_MIN],
                                 top)
            lam_sum += w * lam
            mu_sum += w * mu
            lam2_sum += w * lam * lam
    for j in range(k):
        weights[j] /= total
    lam = lam_sum / total
    return lam, mu_sum / total, math.sqrt(max(lam2_sum / total - lam * lam, 0.0))


@nb.njit(cache=True, _nrt=False, inline="always")
def _fit_outputs(state, fit, i, mu, weights, peaks, out):
    """The fit's outputs of car ``i`` into ``out[i]`` (the prior before ``min_samples``)."""
    if state[i, S_W] < fit[F_MIN_SAMPLES]:
        out[i, P_LAMBDA] = fit[F_PRIOR_LAMBDA]
        out[i, P_MU] = max(mu, 0.0) if math.isfinite(mu) else 0.0
        out[i, P_STD] = fit[F_PRIOR_STD]
        for j in range(weights.size):
            weights[j] = 1.0 / weights.size
        return
    lam, mu_max, std = _posterior(state, fit, i, weights, peaks)
    out[i, P_LAMBDA] = lam
    out[i, P_MU] = mu_max
    out[i, P_STD] = std


@nb.njit(cache=True)
def rls_update(state, fit, slip, mu, v, lag_gain, dt, out, lo, hi):
    """One control period of the fit for cars ``[lo, hi)``: absorb each car's sample
    ``(slip[i], mu[i])`` at speed ``v[i]`` [m/s] (``lag_gain[i]``: the slip's lag, module
    doc; ``dt`` [s] the period), then write its ``PEAK_NAMES`` to ``out[i]``."""
    weights = np.empty(_grid_size(fit))
    peaks = np.empty((2, weights.size))
    every = fit[F_OUTPUT_EVERY]
    f = vexp(-dt / fit[F_MEMORY])
    for i in range(lo, hi):
        _absorb(state, fit, i, slip[i], mu[i], v[i], lag_gain[i], dt, f)
        if _due(state, i, every):
            _fit_outputs(state, fit, i, mu[i], weights, peaks, out)


@nb.njit(cache=True, _nrt=False, inline="always")
def _features(state, fit, i, mu, v, weights, out, x):
    """The learned correction's inputs for car ``i`` into ``x`` (after
    :func:`_fit_outputs` filled ``weights`` and ``out[i]``)."""
    k = weights.size
    for j in range(k):
        x[j] = weights[j]
    x[k] = out[i, P_LAMBDA]
    x[k + 1] = out[i, P_MU]
    x[k + 2] = out[i, P_STD]
    x[k + 3] = state[i, S_SLIP]
    x[k + 4] = mu if math.isfinite(mu) else 0.0
    x[k + 5] = v / fit[F_SPEED_SCALE]
    x[k + 6] = min(state[i, S_TIME], fit[F_TIME_SCALE]) / fit[F_TIME_SCALE]
    x[k + 7] = state[i, S_SLIP_MAX]


@nb.njit(cache=True)
def fit_features(state, fit, mu, v, out, features):
    """The learned correction's inputs of every car (``features[n, feature_width(K)]``)
    from the fit's state after its update this period (``out``: its outputs); the
    training data of the network."""
    weights = np.empty(_grid_size(fit))
    peaks = np.empty((2, weights.size))
    for i in range(state.shape[0]):
        _fit_outputs(state, fit, i, mu[i], weights, peaks, out)
        _features(state, fit, i, mu[i], v[i], weights, out, features[i])


@nb.njit(cache=True, _nrt=False, inline="always")
def _dense(w, b, x, y, squash):
    """``y = tanh(w @ x + b)`` (or without the ``tanh`` when ``squash`` is 0)."""
    for r in range(w.shape[0]):
        acc = b[r]
        for c in range(w.shape[1]):
            acc += w[r, c] * x[c]
        y[r] = math.tanh(acc) if squash else acc


@nb.njit(cache=True)
def learned_update(state, fit, slip, mu, v, lag_gain, dt, net, out, lo, hi):
    """:func:`rls_update`, then a bounded correction of the fit's outputs by the network
    ``net = (x_mean, x_scale, w1, b1, w2, b2, w3, b3, gains)``: ``y`` of each car's
    standardised features ``(x - x_mean)/x_scale`` and ``gains = (lambda_gain, mu_gain)``
    give::

        lambda_star_hat = clip(lambda_rls + lambda_gain*tanh(y0), slip_min, top)
        mu_max_hat      = mu_rls*(1 + mu_gain*tanh(y1))
        top             = min(lock_slip, max(s_max + reach, lambda_rls))

    ``top`` the fit's own bound (``lambda_rls`` itself allowed: the prior before
    ``min_samples`` may exceed it); the standard deviation stays the fit's."""
    x_mean, x_scale, w1, b1, w2, b2, w3, b3, gains = net
    k = _grid_size(fit)
    weights = np.empty(k)
    peaks = np.empty((2, k))
    every = fit[F_OUTPUT_EVERY]
    f = vexp(-dt / fit[F_MEMORY])
    x = np.empty(k + N_FIT_FEATURES)
    h1 = np.empty(w1.shape[0])
    h2 = np.empty(w2.shape[0])
    y = np.empty(w3.shape[0])
    for i in range(lo, hi):
        _absorb(state, fit, i, slip[i], mu[i], v[i], lag_gain[i], dt, f)
        if not _due(state, i, every):
            continue
        _fit_outputs(state, fit, i, mu[i], weights, peaks, out)
        _features(state, fit, i, mu[i], v[i], weights, out, x)
        for j in range(x.size):
            x[j] = (x[j] - x_mean[j]) / x_scale[j]
        _dense(w1, b1, x, h1, 1)
        _dense(w2, b2, h1, h2, 1)
        _dense(w3, b3, h2, y, 0)
        lam = out[i, P_LAMBDA]
        top = min(fit[F_LOCK], max(state[i, S_SLIP_MAX] + fit[F_REACH], lam))
        out[i, P_LAMBDA] = min(max(lam + gains[0] * math.tanh(y[0]), fit[F_SLIP_MIN]), top)
        out[i, P_MU] = out[i, P_MU] * (1.0 + gains[1] * math.tanh(y[1]))


@nb.njit(cache=True, _nrt=False)
def fill_slots(entry_observation, values, low, high, observation):
    """``observation[:, :5]`` from the period's ``entry_observation`` and the slots
    ``observation[:, 5:]`` from ``values`` clipped to ``[low, high]`` (float32)."""
    for i in range(observation.shape[0]):
        for k in range(entry_observation.shape[1]):
            observation[i, k] = entry_observation[i, k]
        for k in range(values.shape[1]):
            observation[i, 5 + k] = min(max(values[i, k], low[k]), high[k])
