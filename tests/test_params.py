import dataclasses

import pytest

from envs.params import VehicleParams


def test_defaults_are_the_papers():
    p = VehicleParams()
    assert (p.r, p.J, p.m, p.sigma_v, p.sigma_w, p.kb, p.g) == (
        0.323,
        2.603,
        1701.0,
        0.005,
        1.0,
        0.9,
        9.81,
    )
    assert p.Fn == pytest.approx(1701 * 9.81 / 4)
    assert p.lock_pressure(1.0) == pytest.approx(0.323 * p.Fn / 0.9)


def test_immutable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        VehicleParams().m = 1.0


@pytest.mark.parametrize("field", ["r", "J", "m", "kb", "g"])
@pytest.mark.parametrize(
    "value, match",
    [
        (0.0, "finite and > 0"),
        (-1.0, "finite and > 0"),
        (float("nan"), "finite"),
        (float("inf"), "finite"),
    ],
)
def test_rejects_non_positive(field, value, match):
    with pytest.raises(ValueError, match=f"VehicleParams.{field} must be {match}, got"):
        VehicleParams(**{field: value})


@pytest.mark.parametrize("field", ["sigma_v", "sigma_w"])
def test_damping_may_be_zero_not_negative(field):
    VehicleParams(**{field: 0.0})
    with pytest.raises(ValueError, match=f"VehicleParams.{field} must be finite and >= 0"):
        VehicleParams(**{field: -0.1})


def test_rejects_non_numbers():
    with pytest.raises(TypeError, match="VehicleParams.m must be a real number"):
        VehicleParams(m="heavy")
