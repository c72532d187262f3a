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


def test_a_whirl_that_locks_to_the_rotor_is_not_judged_on_its_backward_start_up():
    # Another machine: the backward start whirls backward until τ ≈ 57.5, then the whirl
    # locks to the rotor in an irregular intermittent forward rub (checked against an
    # independent Filippov integrator to τ = 20000).  The relative-angle periods of the
    # start-up must not be reported.
    p = RotorParams(beta=0.02, zeta=0.08, r0=1.02, rd=15.0, gamma=0.05, omega=1.0, mu=0.18)
    r = classify(p)
    assert r.converged, r.reason
    assert r.criterion == 'statistical'
    assert r.regime == Regime.INTERMITTENT_RUB.value
    assert r.whirl_frequency == pytest.approx(1.0, abs=1e-4)
    assert r.mean_radius == pytest.approx(1.018, abs=2e-3)
    assert 0.45 < r.contact_fraction < 0.58
    assert r.r_min < p.r0 < r.r_max < 1.1
    # The statistics are those of a stretch that starts long after the lock.
    assert r.stretch <= r.tau_end / 2 + 1e-9


def test_a_slowly_settling_transient_does_not_pass_as_steady():
    # Fig. 4: successive periods differ by < 1e-6 at τ ≈ 150 while τ_rel is still 2e-4
    # from its limit; the converged value is that of a tight run (and of a run to 20000 τ).
    p = RotorParams(omega=0.9, mu=0.16, gamma=0.05)
    tight = classify(p, tol=1e-10, rtol=1e-12, atol=1e-14)
    r = classify(p)
    assert tight.tau_rel == pytest.approx(0.026375205, rel=1e-8)
    assert r.tau_rel == pytest.approx(tight.tau_rel, rel=1e-6)
    assert r.mean_radius == pytest.approx(tight.mean_radius, rel=1e-6)
    assert r.criterion == 'relative_period' and r.regime == Regime.STICK_SLIP.value


def test_no_steady_state_within_the_budget_is_reported_with_its_reason():
    p = RotorParams(omega=0.9, mu=0.16, gamma=0.05)
    r = classify(p, tol=1e-13, max_time=300.0)
    assert not r.converged and r.criterion == 'none'
    assert r.reason.startswith('no steady state within max_time = 300')
    assert 'drift' in r.reason
    # Statistics of the last quarter of the run, not of the transient.
    assert r.tau_end == 300.0
    assert r.stretch == pytest.approx(75.0, abs=50.0)
    assert 0.0 < r.tau_rel < 0.05


MACHINES = [{}, {'beta': 0.02, 'zeta': 0.08, 'r0': 1.02, 'rd': 15.0},
            {'beta': 0.1, 'zeta': 0.03, 'r0': 2.0, 'rd': 30.0}]
GRID = [(m, om, mu, start) for m in range(3) for om in (0.15, 0.45, 0.75, 1.0)
        for mu, start in ((0.08, 'backward'), (0.2, 'forward'), (0.32, 'backward'),
                          (0.32, 'forward'))]


@pytest.mark.slow
def test_defaults_are_within_1e6_of_tight_runs_on_a_grid_of_machines_and_regimes():
    regimes = set()
    for m, om, mu, start in GRID:
        p = RotorParams(omega=om, mu=mu, gamma=0.05, **MACHINES[m])
        r = classify(p, start=start)
        tight = classify(p, start=start, tol=1e-10, rtol=1e-12, atol=1e-14)
        case = (m, om, mu, start, r.criterion, r.reason)
        assert r.regime == tight.regime, case
        if 'statistical' in (r.criterion, tight.criterion) or not r.converged:
            # Irregular motion: estimates of its statistics (or no steady statistics
            # within the budget, said so); never a periodic test passed by a transient.
            for res in (r, tight):
                assert res.criterion == 'statistical' or 'irregular motion' in res.reason
            assert r.mean_radius == pytest.approx(tight.mean_radius, rel=0.05), case
            continue
        assert tight.converged, case
        assert r.tau_rel == pytest.approx(tight.tau_rel, rel=1e-6, abs=0.0), case
        assert r.mean_radius == pytest.approx(tight.mean_radius, rel=1e-6), case
        regimes.add((r.regime, r.criterion))
    assert {reg for reg, _ in regimes} >= {
        Regime.PURE_ROLLING.value, Regime.STICK_SLIP.value, Regime.FORWARD_RUB.value,
        Regime.INTERMITTENT_RUB.value}
    assert {crit for _, crit in regimes} == {'relative_period', 'section', 'stationary'}
