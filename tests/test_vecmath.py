"""The branch-free exp, expm1 and log of the vectorised core, against numpy."""

import numba as nb
import numpy as np
import pytest

from envs.vecmath import vexp, vexpm1, vlog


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
