"""Parameter validation and the closed-form results against independent computations."""

import math

import numpy as np
import pytest

from rotor_monitor.core import analytic as an
from rotor_monitor.core.params import MachineScale, RotorParams


@pytest.mark.parametrize('name, value, fragment', [
    ('mu', -0.1, 'mu (Coulomb friction coefficient) must be finite and in [0, inf)'),
    ('zeta', -1e-3, 'zeta (damping ratio'),
    ('beta', math.nan, 'beta'),
    ('gamma', math.inf, 'gamma'),
    ('r0', 0.0, 'r0 (clearance r0/e) must be finite and in (0, inf)'),
    ('rd', -2.0, 'rd (disk radius'),
    ('omega', -0.5, 'omega (rotor speed'),
    ('mu', 'high', 'must be a real number'),
])
def test_invalid_parameters_are_refused_with_name_and_range(name, value, fragment):
    with pytest.raises(ValueError) as err:
        RotorParams(**{name: value})
    assert fragment in str(err.value)
    assert name in str(err.value)


def test_clearance_must_be_smaller_than_disk_radius():
    with pytest.raises(ValueError, match='r0 .* must be smaller than rd'):
        RotorParams(r0=5.0, rd=4.0)


def test_replace_validates_and_rejects_unknown_names():
    p = RotorParams()
    assert p.replace(mu=0.3).mu == 0.3
    with pytest.raises(ValueError, match='mu'):
        p.replace(mu=-1)
    with pytest.raises(ValueError, match='unknown parameter'):
        p.replace(friction=0.3)


def test_machine_scale_round_trips_and_refuses_bad_values():
    s = MachineScale(natural_frequency_hz=100.0, eccentricity_m=2e-4)
    assert s.omega2 == pytest.approx(2 * math.pi * 100.0)
    assert s.to_seconds(s.to_tau(1.25)) == pytest.approx(1.25)
    assert s.omega_from_rpm(s.speed_rpm(0.4)) == pytest.approx(0.4)
    assert s.speed_rpm(1.0) == pytest.approx(6000.0)
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match='natural_frequency_hz'):
            MachineScale(natural_frequency_hz=bad)


def test_rolling_radius_solves_its_quadratic_and_broadcasts():
    om = np.linspace(0.0, 1.0, 11)
    for beta in (0.0, 0.04, 0.3):
        r = an.rolling_radius(om, beta, 1.05, 21.0)
        assert r.shape == om.shape
        np.testing.assert_allclose((beta + 1) * r ** 2 - 1.05 * r - om ** 2 * 21.0 ** 2, 0.0,
                                   atol=1e-10)
    np.testing.assert_allclose(an.rolling_whirl_speed(om[1:]) * an.rolling_radius(om[1:]),
                               -om[1:] * 21.0)


def test_mu_lim_values_of_the_paper():
    # docs/model.md: μ_lim = 2ζ sqrt(β+1) + γ gives 0.102 and 0.222 for γ = 0 and 0.12
    # (the paper's conclusion rounds them to 0.11 and 0.23).
    np.testing.assert_allclose(an.mu_lim(0.04, 0.05, np.array([0.0, 0.05, 0.12])),
                               [0.10198039, 0.15198039, 0.22198039], atol=1e-8)


def test_closed_form_critical_speed_is_the_positive_root_of_eq18():
    mu = np.linspace(0.16, 0.4, 25)
    for gamma in (0.0, 0.05, 0.12):
        m = mu[mu > an.mu_lim(0.04, 0.05, gamma) + 1e-3]
        oc = an.critical_speed(m, 0.04, 0.05, gamma, 1.05, 21.0)
        a, b, c = an.eq18_coefficients(m, 0.04, 0.05, gamma, 1.05, 21.0)
        roots = np.stack([np.roots([ai, bi, ci]) for ai, bi, ci in zip(a, b, c)])
        pos = np.array([r[(abs(r.imag) < 1e-12) & (r.real > 0)].real.max() for r in roots])
        np.testing.assert_allclose(oc, pos, rtol=1e-10)
        # At Ω_c friction exactly holds rolling: μ (R − R0) = 2ζ Ω Rd + γ R.
        r = an.rolling_radius(oc, 0.04, 1.05, 21.0)
        np.testing.assert_allclose(m * (r - 1.05), 2 * 0.05 * oc * 21.0 + gamma * r,
                                   rtol=1e-9)


def test_critical_speed_is_nan_below_mu_lim_and_diverges_at_it():
    lim = float(an.mu_lim(0.04, 0.05, 0.05))
    assert np.isnan(an.critical_speed(lim - 1e-3))
    assert np.isnan(an.critical_speed(0.0))
    assert an.critical_speed(lim + 1e-6) > 1e3
    assert an.critical_speed(lim + 1e-4) > an.critical_speed(lim + 1e-2)


def test_lie_derivatives_match_finite_differences_of_h_along_f1():
    p = RotorParams(omega=0.6, mu=0.25, gamma=0.07)
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(1.2, 15, 20), rng.uniform(-1, 1, 20),
                         rng.uniform(-3, 3, 20), rng.uniform(-2, 2, 20),
                         rng.uniform(0, 6, 20)])

    def h(s):
        return p.omega * p.rd + s[..., 0] * s[..., 3]

    eps = 1e-6
    f = an.f1(x, p)
    fd = (h(x + eps * f) - h(x - eps * f)) / (2 * eps)
    np.testing.assert_allclose(an.lf1h(x, p), fd, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(an.lf2h(x, p) - an.lf1h(x, p), 2 * p.mu * (x[:, 0] - p.r0))
    fd2 = (an.lf1h(x + eps * f, p) - an.lf1h(x - eps * f, p)) / (2 * eps)
    np.testing.assert_allclose(an.l2f1h(x, p), fd2, rtol=1e-6, atol=1e-7)


def test_rolling_holds_agrees_with_critical_speed():
    p = RotorParams(mu=0.3, gamma=0.05)
    oc = float(an.critical_speed(0.3))
    assert not an.rolling_holds(oc * 0.999, p)
    assert an.rolling_holds(oc * 1.001, p)
