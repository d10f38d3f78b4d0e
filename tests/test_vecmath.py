"""The branch-free exp, expm1, log, atan, sin and cos of the vectorised core, against
numpy."""

import numba as nb
import numpy as np
import pytest

from envs.vecmath import vatan, vcos, vexp, vexpm1, vlog, vsin


@nb.njit(cache=True, error_model="numpy")
def _evaluate(x, out):
    for i in range(x.size):
        out[0, i] = vexp(x[i])
        out[1, i] = vexpm1(x[i])
        out[2, i] = vlog(x[i])


def _ulps(got, want):
    finite = np.isfinite(want) & (np.abs(want) > 1e-300)
    return np.max(np.abs(got[finite] - want[finite]) / np.spacing(np.abs(want[finite])))


@pytest.fixture(scope="module")
def sample():
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            rng.uniform(-720.0, 720.0, 20000),
            rng.uniform(-1.0, 1.0, 20000),
            rng.uniform(-1e-3, 1e-3, 5000),
            np.exp(rng.uniform(-700.0, 700.0, 20000)),  # log over the whole range
            [0.34657359027997264, -0.34657359027997264, 709.78, -708.39, 1.0, 2.0],
        ]
    )
    out = np.empty((3, x.size))
    _evaluate(x, out)
    return x, out


def test_accuracy_in_units_in_the_last_place(sample):
    x, out = sample
    with np.errstate(all="ignore"):
        assert _ulps(out[0], np.exp(x)) <= 2.0
        assert _ulps(out[1], np.expm1(x)) <= 3.0
        assert _ulps(out[2], np.log(x)) <= 2.0


def test_special_values():
    x = np.array([0.0, -1.0, np.inf, -np.inf, np.nan, 1e-9, 800.0, -800.0])
    out = np.empty((3, x.size))
    _evaluate(x, out)
    exp, expm1, log = out
    np.testing.assert_array_equal(exp[[0, 2, 3, 6, 7]], [1.0, np.inf, 0.0, np.inf, 0.0])
    assert np.isnan(exp[4]) and np.isnan(expm1[4]) and np.isnan(log[4])
    np.testing.assert_array_equal(expm1[[0, 3, 7]], [0.0, -1.0, -1.0])
    assert log[0] == -np.inf and np.isnan(log[1]) and log[2] == np.inf
    assert log[5] == pytest.approx(np.log(1e-9), rel=1e-15)


@nb.njit(cache=True, error_model="numpy")
def _evaluate_trig(x, out):
    for i in range(x.size):
        out[0, i] = vatan(x[i])
        out[1, i] = vsin(x[i])
        out[2, i] = vcos(x[i])


def test_atan_sin_cos_in_units_in_the_last_place():
    """atan over the whole range (and around fdlibm's breakpoints 7/16, 11/16, 19/16,
    39/16); sin and cos up to 1e4 (the Magic Formula needs |x| < C*pi/2), near multiples
    of pi/2 and at the smallest arguments."""
    rng = np.random.default_rng(1)
    breaks = np.array([0.4375, 0.6875, 1.1875, 2.4375])
    x = np.concatenate(
        [
            rng.uniform(-10.0, 10.0, 20000),
            rng.uniform(-1e4, 1e4, 20000),
            rng.uniform(-1e-3, 1e-3, 5000),
            np.exp(rng.uniform(-700.0, 700.0, 10000)) * rng.choice([-1.0, 1.0], 10000),
            (breaks * (1.0 + rng.uniform(-1e-3, 1e-3, (500, 1)))).ravel(),
            np.arange(-40, 41) * (np.pi / 2),
        ]
    )
    out = np.empty((3, x.size))
    _evaluate_trig(x, out)
    assert _ulps(out[0], np.arctan(x)) <= 2.0
    trig = np.abs(x) < 1e5
    assert _ulps(out[1, trig], np.sin(x[trig])) <= 2.0
    assert _ulps(out[2, trig], np.cos(x[trig])) <= 2.0


def test_atan_sin_cos_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e300, 2.0**50, np.pi])
    out = np.empty((3, x.size))
    _evaluate_trig(x, out)
    atan, sin, cos = out
    np.testing.assert_array_equal(atan[[0, 2, 3, 5]], [0.0, np.pi / 2, -np.pi / 2, np.pi / 2])
    assert np.signbit(atan[1]) and np.signbit(sin[1]) and sin[0] == 0.0 and cos[1] == 1.0
    assert np.isnan(atan[4]) and np.all(np.isnan(sin[2:7])) and np.all(np.isnan(cos[2:7]))
    assert sin[7] == np.sin(np.pi) and cos[7] == -1.0  # pi/2 in three parts: exact here
