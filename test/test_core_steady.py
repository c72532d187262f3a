"""Steady-state criterion, regimes and the simulated boundaries against the analytic ones."""

import numpy as np
import pytest

from rotor_monitor.core import analytic as an
from rotor_monitor.core.boundary import simulated_critical_speed, simulated_rolling_mu
from rotor_monitor.core.figures import rolling_mu_at
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.core.steady import classify, tau_rel_threshold


@pytest.mark.parametrize('omega, mu', [(0.2, 0.2), (0.8, 0.3)])
def test_paper_pure_rolling_cases_roll_for_the_whole_period(omega, mu):
    r = classify(RotorParams(omega=omega, mu=mu, gamma=0.05))
    assert r.converged
    assert r.regime == Regime.PURE_ROLLING.value
    assert r.tau_rel == 1.0
    assert r.contact_fraction == 1.0
    # Dry whip: backward whirl with the contact point rolling, φ' R ≈ −Ω Rd on average.
    assert r.whirl_frequency < 0
    assert r.r_min > 1.05


@pytest.mark.parametrize('omega, mu', [(0.4, 0.2), (0.9, 0.2)])
def test_paper_stick_slip_cases_and_their_tau_rel_is_converged(omega, mu):
    p = RotorParams(omega=omega, mu=mu, gamma=0.05)
    coarse = classify(p, tol=1e-7, rtol=1e-9)
    fine = classify(p, tol=1e-10, rtol=1e-12, atol=1e-14)
    assert fine.regime == coarse.regime == Regime.STICK_SLIP.value
    assert 0.0 < fine.tau_rel < 1.0
    assert abs(fine.tau_rel - coarse.tau_rel) < 1e-6
    assert fine.period_multiplicity == 1


def test_synchronous_forward_whirl_ends_the_criterion_without_a_relative_period():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    r = classify(p, start='forward')
    assert r.converged
    assert r.period is None
    assert r.regime == Regime.FORWARD_RUB.value
    assert r.whirl_frequency == pytest.approx(p.omega, abs=1e-6)  # the criterion's tol


def test_no_contact_matches_the_linear_unbalance_response():
    # γ = 0 keeps free whirl stable; the synchronous response |z| = Ω² / |β − Ω² + 2iζΩ|
    # stays inside the clearance.
    p = RotorParams(omega=0.1, mu=0.2, gamma=0.0)
    r = classify(p, start='forward', tol=1e-9)
    amp = p.omega ** 2 / abs(p.beta - p.omega ** 2 + 2j * p.zeta * p.omega)
    assert amp < p.r0
    assert r.regime == Regime.NO_CONTACT.value
    assert r.mean_radius == pytest.approx(amp, rel=1e-7)
    assert r.whirl_frequency == pytest.approx(p.omega, rel=1e-7)


def test_regime_rule_orders_its_checks():
    assert regime_from_stats(0.0, 0.0, 0, 1.0) == Regime.NO_CONTACT
    assert regime_from_stats(0.5, 0.2, 0, 1.0) == Regime.INTERMITTENT_RUB
    assert regime_from_stats(1.0, 1.0, 0, 0.0) == Regime.PURE_ROLLING
    assert regime_from_stats(1.0, 0.3, 2, 0.0) == Regime.STICK_SLIP
    assert regime_from_stats(1.0, 0.0, 2, 0.5) == Regime.CONTINUOUS_CROSSING
    assert regime_from_stats(1.0, 0.0, 0, 0.5) == Regime.FORWARD_RUB
    assert regime_from_stats(1.0, 0.0, 0, -0.5) == Regime.BACKWARD_SLIP


def test_a_velocity_threshold_overestimates_tau_rel_and_tends_to_the_exact_value():
    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    exact = classify(p, tol=1e-9, rtol=1e-11).tau_rel
    eps = np.array([1e-9, 1e-3, 1e-2, 5e-2])
    thr = tau_rel_threshold(p, eps, periods=20)
    assert np.all(np.diff(thr) > 0)
    # On Σs V_rel is exactly 0, off it |V_rel| > 0: the threshold measure → exact τ_rel.
    assert thr[0] == pytest.approx(exact, abs=2e-3)
    assert thr[-1] > exact + 0.05


@pytest.mark.parametrize('mu, gamma', [(0.2, 0.05), (0.3, 0.05), (0.3, 0.12), (0.25, 0.0)])
def test_bisection_in_speed_without_unbalance_lands_on_the_critical_speed(mu, gamma):
    p = RotorParams(mu=mu, gamma=gamma)
    oc = float(an.critical_speed(mu, p.beta, p.zeta, gamma, p.r0, p.rd))
    sim = simulated_critical_speed(p, 0.8 * oc, 1.2 * oc, tol=1e-7 * oc)
    assert sim == pytest.approx(oc, rel=2e-6)


@pytest.mark.parametrize('gamma', [0.0, 0.12])
def test_simulated_rolling_friction_limit_approaches_mu_lim_with_speed(gamma):
    lim = float(an.mu_lim(0.04, 0.05, gamma))
    vals = []
    for om in (1.0, 100.0):
        p = RotorParams(gamma=gamma, omega=om)
        m = simulated_rolling_mu(p, lim, 0.6, tol=1e-8)
        assert m == pytest.approx(rolling_mu_at(om, p), abs=1e-6)
        vals.append(m)
    assert lim < vals[1] < vals[0]
    assert vals[1] - lim < 1e-3


def test_phase_locked_intermittent_rub_ends_on_the_section_criterion():
    # Forward whirl that loses and regains contact every cycle, locked to the rotor: ψ
    # never advances by 2π, so only the Poincaré section of the maxima of R can end it.
    p = RotorParams(omega=0.6, mu=0.2, gamma=0.05)
    r = classify(p, start='forward')
    assert r.converged and r.criterion == 'section'
    assert r.regime == Regime.INTERMITTENT_RUB.value
    assert 0.0 < r.contact_fraction < 1.0
    assert r.r_min < p.r0 < r.r_max
    # Locked to the rotor: the mean whirl speed is the rotor speed.
    assert r.whirl_frequency == pytest.approx(p.omega, rel=1e-6)
