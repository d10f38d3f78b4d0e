"""Friction models against docs/model.md section 3 (reference values to 4 decimals)."""

import math
import pickle

import numpy as np
import pytest

from envs.friction import (
    FRICTION_MODELS,
    SEED_MODELS,
    SURFACE_MODELS,
    LuGreDynamic,
    StaticFrictionModel,
    make_friction_model,
    register_friction_model,
    resolve_friction_model,
)
from envs.friction.example_user_model import BurckhardtExample
from envs.friction.lugre import (
    lugre_dynamic_terms,
    pseudo_static_terms,
    pseudo_static_vr_terms,
)
from envs.friction.parameter_based import parameter_based_terms, parameter_based_vr_terms

SLIPS = [0.02, 0.1, 0.2, 0.5, 1.0]
PSEUDO_STATIC_TABLE = {  # docs/model.md 3.2, v = 20 m/s: mu at SLIPS, peak slip, peak mu
    1: ([0.3082, 0.9515, 1.1084, 0.9427, 0.6065], 0.2093, 1.1090),
    2: ([0.2745, 0.6061, 0.6141, 0.5329, 0.4132], 0.1465, 0.6216),
    4: ([0.2216, 0.3399, 0.3365, 0.3231, 0.3166], 0.1147, 0.3403),
}


@pytest.mark.parametrize("theta", [1, 2, 4])
def test_pseudo_static_reference_table(theta):
    model = make_friction_model("lugre_pseudo_static")
    values, s_peak, mu_peak = PSEUDO_STATIC_TABLE[theta]
    np.testing.assert_allclose(model.mu_steady(SLIPS, 20.0, theta), values, atol=5e-5)
    s, mu = model.peak(20.0, theta)
    assert s == pytest.approx(s_peak, abs=5e-5)
    assert mu == pytest.approx(mu_peak, abs=5e-5)


@pytest.mark.parametrize("v, s_peak, mu_peak", [(10.0, 0.26, 0.74), (40.0, 0.18, 1.84)])
def test_pseudo_static_peak_moves_with_speed(v, s_peak, mu_peak):
    s, mu = make_friction_model("lugre_pseudo_static").peak(v, 1.0)
    assert s == pytest.approx(s_peak, abs=5e-3)
    assert mu == pytest.approx(mu_peak, abs=5e-3)


@pytest.mark.parametrize("theta", [1.0, 2.5, 4.0])
@pytest.mark.parametrize("v, mu_peak_dry", [(0.0, 0.996), (20.0, 0.8154), (40.0, 0.668)])
def test_parameter_based_peak(theta, v, mu_peak_dry):
    s, mu = make_friction_model("parameter_based").peak(v, theta)
    assert s == pytest.approx(0.2125, abs=5e-5)
    assert mu == pytest.approx(mu_peak_dry / theta, abs=5e-4 / theta)


def test_parameter_based_locked_value():
    model = make_friction_model("parameter_based")
    assert model.mu_steady(1.0, 20.0, 1.0) == pytest.approx(0.7079, abs=5e-5)
    assert model.mu_steady(1.0, 20.0, 2.5) == pytest.approx(0.7079 / 2.5, abs=5e-5)


def test_dynamic_lugre_steady_state_has_no_slip_peak():
    model = make_friction_model("lugre_dynamic")
    assert model.mu_steady(0.02, 20.0, 1.0) == pytest.approx(0.477, abs=5e-4)
    assert model.mu_steady(1.0, 20.0, 1.0) == pytest.approx(0.6065, abs=5e-5)
    # a shallow dip near s = 0.1, then rising to the locked wheel
    curve = model.mu_steady(np.linspace(0.02, 1.0, 99), 20.0, 1.0)
    assert np.argmin(curve) in range(5, 15)
    s, mu = model.peak(20.0, 1.0)
    assert (s, mu) == (1.0, pytest.approx(0.6065, abs=5e-5))
    # closed form mu_ss = h(vr)/theta + sigma2*vr
    vr = 0.3 * 20.0
    h = 0.35 + 0.15 * math.exp(-math.sqrt(vr / 10.0))
    assert model.mu_steady(0.3, 20.0, 2.0) == pytest.approx(h / 2.0 + 0.011 * vr, rel=1e-12)


def test_dynamic_lugre_kappa_closed_form_and_peak():
    # mu_ss = sigma0*vr/(theta*sigma0*|vr|/h + kappa*r*|omega|) + sigma2*vr
    vr, v, theta, kappa = 4.0, 20.0, 1.0, 5.0
    h = 0.35 + 0.15 * math.exp(-math.sqrt(vr / 10.0))
    expected = 100 * vr / (theta * 100 * vr / h + kappa * (v - vr)) + 0.011 * vr
    assert LuGreDynamic(kappa=kappa).mu_steady(vr / v, v, theta) == pytest.approx(expected)
    # with the seed's sigma2 the viscous term keeps the maximum at lock (20 m/s) ...
    assert LuGreDynamic(kappa=kappa).peak(20.0, 1.0)[0] == 1.0
    # ... without it, kappa > 0 gives an interior slip peak
    s, mu = LuGreDynamic(kappa=2.0, sigma2=0.0).peak(20.0, 1.0)
    assert s == pytest.approx(0.158, abs=1e-3)
    assert mu == pytest.approx(0.4162, abs=1e-4)


@pytest.mark.parametrize("name", SEED_MODELS + SURFACE_MODELS)
def test_odd_finite_and_zero_at_zero_slip(name):
    model = make_friction_model(name)
    s = np.array([0.0, 1e-12, 1e-6, 0.05, 0.5, 1.0, 1.5])
    for theta in (0.5, 1.0, 5.0):
        for v in (0.0, 0.5, 20.0, 60.0):
            mu = model.mu_steady(s, v, theta)
            assert np.all(np.isfinite(mu))
            np.testing.assert_array_equal(model.mu_steady(-s, v, theta), -mu)
            assert mu[0] == 0.0
            assert mu[-1] == mu[-2]  # saturated beyond the locked wheel


@pytest.mark.parametrize("name", ["lugre_pseudo_static", "parameter_based"])
def test_static_models_are_continuous_at_zero_and_one(name):
    model = make_friction_model(name)
    assert abs(model.mu_steady(1e-9, 20.0, 1.0)) < 1e-6
    assert model.mu_steady(1.0 - 1e-9, 20.0, 1.0) == pytest.approx(
        model.mu_steady(1.0, 20.0, 1.0), abs=1e-6
    )


@pytest.mark.parametrize("terms", [pseudo_static_terms, parameter_based_terms])
def test_static_slopes_match_finite_differences(terms):
    p = make_friction_model(
        "lugre_pseudo_static" if terms is pseudo_static_terms else "parameter_based"
    ).param_vector()
    for s in (1e-4, 0.01, 0.1, 0.3, 0.9, 0.999):
        for v in (1.0, 20.0):
            e = 1e-7
            fd = (terms(s + e, v, 1.3, p, False)[0] - terms(s - e, v, 1.3, p, False)[0]) / (2 * e)
            assert terms(s, v, 1.3, p, True)[1] == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_pseudo_static_vr_terms_equal_the_slip_form():
    """The core's form (from |vr|, derivative in vr) against the slip form (derivative
    in slip, divided by v), across slip, speed and road, lock and saturation included."""
    p = make_friction_model("lugre_pseudo_static").param_vector()
    for v in (0.6, 5.0, 40.0):
        for theta in (0.5, 1.0, 4.0):
            for s in (0.0, 1e-6, 0.03, 0.2, 0.7, 1.0 - 1e-7):
                mu, slope = pseudo_static_terms(s, v, theta, p, True)
                mu_vr, slope_vr = pseudo_static_vr_terms(s * v, v, theta, p, True)
                assert mu_vr == pytest.approx(mu, rel=1e-12, abs=1e-15)
                assert slope_vr == pytest.approx(slope / v, rel=1e-9, abs=1e-12)
            locked = pseudo_static_terms(1.0, v, theta, p, True)
            assert pseudo_static_vr_terms(v, v, theta, p, True) == pytest.approx(
                (locked[0], locked[1] / v), rel=1e-15
            )
            beyond = pseudo_static_vr_terms(1.5 * v, v, theta, p, True)
            assert beyond == (locked[0], 0.0)  # saturated at slip 1: flat


def test_parameter_based_vr_terms_equal_the_slip_form():
    p = make_friction_model("parameter_based").param_vector()
    for v in (0.6, 5.0, 40.0):
        for theta in (0.5, 1.0, 4.0):
            for s in (0.0, 1e-6, 0.03, 0.2125, 0.7, 1.0 - 1e-7, 1.0):
                mu, slope = parameter_based_terms(s, v, theta, p, True)
                mu_vr, slope_vr = parameter_based_vr_terms(s * v, v, theta, p, True)
                assert mu_vr == pytest.approx(mu, rel=1e-12, abs=1e-15)
                assert slope_vr == pytest.approx(slope / v, rel=1e-9, abs=1e-12)
            beyond = parameter_based_vr_terms(1.5 * v, v, theta, p, True)
            assert beyond == (pytest.approx(parameter_based_terms(1.0, v, theta, p, False)[0]), 0.0)


@pytest.mark.parametrize(
    "vr, vd", [(3.0, 0.25), (3.0, math.inf), (0.2, 0.25), (-0.15, 0.25), (0.4, 1.0)]
)
def test_dynamic_partials_match_finite_differences(vr, vd):
    """Including dsigma1/dvr*dz/dt near vd, where the damping decays."""
    p = LuGreDynamic(kappa=2.0, vd=vd).param_vector()
    v, z, theta = 20.0, 0.002, 1.5
    base = lugre_dynamic_terms(vr, v, z, theta, p, True)
    e = 1e-7
    up_vr = lugre_dynamic_terms(vr + e, v, z, theta, p, False)
    dn_vr = lugre_dynamic_terms(vr - e, v, z, theta, p, False)
    up_z = lugre_dynamic_terms(vr, v, z + e * 1e-3, theta, p, False)
    dn_z = lugre_dynamic_terms(vr, v, z - e * 1e-3, theta, p, False)
    assert base[2] == pytest.approx((up_vr[0] - dn_vr[0]) / (2 * e), rel=1e-5)
    assert base[4] == pytest.approx((up_vr[1] - dn_vr[1]) / (2 * e), rel=1e-5)
    assert base[3] == pytest.approx((up_z[0] - dn_z[0]) / (2e-10), rel=1e-5)
    assert base[5] == pytest.approx((up_z[1] - dn_z[1]) / (2e-10), rel=1e-5)


def test_dynamic_damping_decays_with_sliding_speed():
    """mu = sigma0*z + sigma1*exp(-(vr/vd)^2)*dz/dt + sigma2*vr (docs/model.md 10); vd = inf
    is the seed's constant sigma1; the steady state does not depend on vd."""
    vr, v, z, theta = 0.3, 20.0, 0.004, 2.0
    h = 0.35 + 0.15 * math.exp(-math.sqrt(vr / 10.0))
    zdot = vr - theta * 100.0 * vr / h * z
    for vd, damping in [(0.25, 0.7 * math.exp(-((0.3 / 0.25) ** 2))), (math.inf, 0.7)]:
        p = LuGreDynamic(vd=vd).param_vector()
        mu, zd, *_ = lugre_dynamic_terms(vr, v, z, theta, p, False)
        assert zd == pytest.approx(zdot, rel=1e-12)
        assert mu == pytest.approx(100.0 * z + damping * zdot + 0.011 * vr, rel=1e-12)
    assert LuGreDynamic().params.vd == 0.25
    slips = np.linspace(0.0, 1.0, 11)
    np.testing.assert_array_equal(
        LuGreDynamic().mu_steady(slips, 20.0, 1.0),
        LuGreDynamic(vd=math.inf).mu_steady(slips, 20.0, 1.0),
    )


def test_default_damping_keeps_a_forward_loaded_sliding_tyre_braking():
    """mu = sigma0*z*(1 - sigma1(vr)*a/sigma0) + (sigma1(vr) + sigma2)*vr >= 0 for every
    z >= 0 and vr >= 0 while sigma1(vr)*vr*theta/h <= 1: with vd = 0.25 m/s up to theta
    6.4. The seed's constant sigma1 goes negative there (theta jumping up under a
    sliding wheel leaves z above its new steady state)."""
    vr = np.linspace(0.0, 5.0, 501)
    z = np.linspace(0.0, 0.01, 41)  # up to mu_s/(theta*sigma0) at theta 0.5
    for vd, ok in ((0.25, True), (math.inf, False)):
        p = LuGreDynamic(vd=vd).param_vector()
        lowest = min(
            lugre_dynamic_terms(x, 20.0, zz, theta, p, False)[0]
            for x in vr
            for zz in z
            for theta in (0.5, 1.0, 2.5, 5.0, 6.4)
        )
        assert (lowest >= 0.0) == ok, (vd, lowest)


def test_dynamic_state_settles_to_steady_state_at_fixed_slip():
    """dz/dt = vr - a*z at fixed vr, integrated by explicit Euler at 1 us over 0.1 s
    (relaxation times h/(theta*sigma0*|vr|) of 2.3 ms and less here), ends on mu_ss."""
    model = make_friction_model("lugre_dynamic")
    p = model.param_vector()
    for slip, theta in [(0.1, 1.0), (0.2, 2.5), (1.0, 4.0)]:
        v = 20.0
        vr = slip * v
        z, dt = 0.0, 1e-6
        for _ in range(100_000):
            mu, zdot, *_ = lugre_dynamic_terms(vr, v, z, theta, p, False)
            z += dt * zdot
        assert mu == pytest.approx(model.mu_steady(slip, v, theta), abs=1e-6)
        assert zdot == pytest.approx(0.0, abs=1e-9)


def test_registry_and_errors():
    assert SEED_MODELS == ("lugre_dynamic", "lugre_pseudo_static", "parameter_based")
    assert SURFACE_MODELS == ("burckhardt", "magic_formula")
    assert set(FRICTION_MODELS) >= set(SEED_MODELS + SURFACE_MODELS)
    with pytest.raises(ValueError, match=r"unknown friction model 'magic'.*lugre_dynamic"):
        make_friction_model("magic")
    with pytest.raises(TypeError, match=r"unknown parameter\(s\) \['sigma9'\]"):
        make_friction_model("lugre_dynamic", sigma9=1.0)
    with pytest.raises(ValueError, match=r"LuGrePseudoStaticParams.L must be > 0, got -1"):
        make_friction_model("lugre_pseudo_static", L=-1)
    with pytest.raises(ValueError, match=r"LuGreDynamicParams.kappa must be >= 0"):
        make_friction_model("lugre_dynamic", kappa=-1)
    for bad in (0.0, -1.0):
        with pytest.raises(ValueError, match=r"LuGreDynamicParams.vd must be > 0"):
            make_friction_model("lugre_dynamic", vd=bad)
    for bad in (float("nan"), -math.inf):
        with pytest.raises(ValueError, match=r"LuGreDynamicParams.vd must be finite"):
            make_friction_model("lugre_dynamic", vd=bad)
    with pytest.raises(ValueError, match=r"LuGreDynamicParams.kappa must be finite"):
        make_friction_model("lugre_dynamic", kappa=math.inf)  # only vd may be infinite
    assert make_friction_model("lugre_dynamic", vd=math.inf).params.vd == math.inf
    with pytest.raises(ValueError, match=r"ParameterBasedParams.p1 must be finite"):
        make_friction_model("parameter_based", p1=float("nan"))
    with pytest.raises(TypeError, match="friction_model must be a name"):
        resolve_friction_model(3)
    model = make_friction_model("parameter_based", p1=20.0)
    assert model.params.p1 == 20.0
    assert resolve_friction_model(model) is model


def test_overridden_parameters_change_the_curve():
    base = make_friction_model("lugre_pseudo_static")
    wet_contact = make_friction_model("lugre_pseudo_static", L=0.2, mu_s=0.6)
    assert wet_contact.mu_steady(0.1, 20, 1) != base.mu_steady(0.1, 20, 1)


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(slip=float("nan")), "slip must be finite"),
        (dict(v=-1.0), "v must be >= 0"),
        (dict(theta=0.0), "theta must be > 0"),
    ],
)
def test_mu_steady_rejects_bad_input(bad, match):
    args = dict(slip=0.1, v=20.0, theta=1.0) | bad
    with pytest.raises(ValueError, match=match):
        make_friction_model("parameter_based").mu_steady(**args)


def test_models_pickle_and_compare():
    model = make_friction_model("lugre_dynamic", kappa=1.0)
    clone = pickle.loads(pickle.dumps(model))
    assert clone == model and hash(clone) == hash(model)
    assert clone.mu_steady(0.1, 20, 1) == model.mu_steady(0.1, 20, 1)


def test_burckhardt_user_model_example():
    model = BurckhardtExample()
    assert model.name == "burckhardt_example"
    # closed form at s = 0.2, v = 20: (c1*(1 - exp(-c2*s)) - c3*s)*exp(-c4*v)/theta
    expected = (1.2801 * (1 - math.exp(-23.99 * 0.2)) - 0.52 * 0.2) * math.exp(-0.4) / 2.0
    assert model.mu_steady(0.2, 20.0, 2.0) == pytest.approx(expected, rel=1e-12)
    assert model.mu_steady(-0.2, 20.0, 2.0) == pytest.approx(-expected, rel=1e-12)
    s, mu = model.peak(20.0, 1.0)
    assert 0.1 < s < 0.25 and mu > model.mu_steady(1.0, 20.0, 1.0)


def test_register_a_user_model():
    """Registered by name, then taken out again: the other tests (and the README's list
    of models, tests/test_docs.py) see the built-ins only, in whatever order they run."""

    @register_friction_model
    class Linear(StaticFrictionModel):
        name = "test_linear"
        params_type = BurckhardtExample.params_type

        @staticmethod
        def curve(slip, v, theta, p):
            return p[0] * slip / theta

    try:
        assert make_friction_model("test_linear").mu_steady(0.5, 10.0, 2.0) == pytest.approx(
            1.2801 * 0.25
        )
        with pytest.raises(ValueError, match="already taken"):
            register_friction_model(type("Other", (Linear,), {}))
    finally:
        del FRICTION_MODELS["test_linear"]


def test_peak_within_a_slip_limit():
    """``peak(v, theta, max_slip)``: below the curve's peak (0.2093, docs/model.md 3.2) the limit
    itself is the best slip; above it the peak is unchanged; dynamic LuGre, which peaks at
    lock, gives its value at the limit."""
    model = make_friction_model("lugre_pseudo_static")
    s, mu = model.peak(20.0, 1.0, max_slip=0.1)
    assert s == 0.1 and mu == pytest.approx(0.9515, abs=5e-5)
    assert model.peak(20.0, 1.0, max_slip=0.5) == pytest.approx(model.peak(20.0, 1.0))
    dynamic = make_friction_model("lugre_dynamic")
    s, mu = dynamic.peak(20.0, 1.0, max_slip=0.5)
    assert s == 0.5 and mu == pytest.approx(float(dynamic.mu_steady(0.5, 20.0, 1.0)))
    for bad in (0.0, 1.5, math.nan):
        with pytest.raises(ValueError, match="max_slip"):
            model.peak(20.0, 1.0, max_slip=bad)


@pytest.mark.parametrize("name, surface", [
    ("lugre_dynamic", None), ("lugre_pseudo_static", None), ("parameter_based", None),
    ("burckhardt", "dry_cobblestone"), ("burckhardt", "ice"), ("magic_formula", "wet"),
    ("magic_formula", "ice"),
])
@pytest.mark.parametrize("max_slip", [1.0, 0.3])
def test_peaks_are_the_peak_at_every_speed_to_the_bit(name, surface, max_slip):
    model = make_friction_model(name, **({} if surface is None else {"surface": surface}))
    v = np.linspace(0.5, 45.0, 23)
    slip, mu = model.peaks(v, 2.5, max_slip)
    expected = np.array([model.peak(x, 2.5, max_slip) for x in v]).T
    np.testing.assert_array_equal(slip, expected[0])
    np.testing.assert_array_equal(mu, expected[1])
    assert np.all(slip <= max_slip) and np.all(mu > 0)
