"""Regime naming with confidence, and the check against the analytic Ω_c / μ_lim."""

import math

import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.dsp.kinematics import Kinematics
from rotor_monitor.dsp.regime import analytic_check, classify, RegimeThresholds


def kin(contact=1.0, stick=0.0, crossings=0, mean_vrel=1.0, omega=0.4, thr=0.1,
        method='folded'):
    """Kinematics with the given window statistics (the per-sample arrays are not used)."""
    z = np.zeros(4)
    return Kinematics(tau=z, r=z, dphi=z, vrel=z, omega=z, contact=z.astype(bool),
                      stick=z.astype(bool), contact_fraction=contact, stick_fraction=stick,
                      crossings=crossings, mean_vrel=mean_vrel, omega_mean=omega,
                      whirl_speed=-0.9, whirl_hz=-90.0, whirl_direction='backward',
                      noise_sigma=0.005, vrel_sigma=0.02, stick_threshold=thr,
                      stick_method=method)


@pytest.mark.parametrize('stats,regime', [
    ({'contact': 0.0}, Regime.NO_CONTACT),
    ({'contact': 0.5}, Regime.INTERMITTENT_RUB),
    ({'stick': 1.0}, Regime.PURE_ROLLING),
    ({'stick': 0.6}, Regime.STICK_SLIP),
    ({'stick': 0.02}, Regime.STICK_SLIP),
    ({'crossings': 40, 'mean_vrel': 0.3}, Regime.CONTINUOUS_CROSSING),
    ({'mean_vrel': 2.0}, Regime.FORWARD_RUB),
    ({'mean_vrel': -2.0}, Regime.BACKWARD_SLIP),
])
def test_regime_names_follow_the_core_rule(stats, regime):
    """Clear statistics give the regime of rotor_monitor.core.regimes with confidence 1."""
    est = classify(kin(**stats))
    assert est.regime == regime
    assert est.confidence == pytest.approx(1.0)
    assert est.reason


def test_confidence_falls_to_zero_at_a_threshold():
    """Confidence is the normalised distance to the nearest decision threshold."""
    th = RegimeThresholds()
    on_edge = classify(kin(stick=th.rolling_min))
    assert on_edge.regime == Regime.PURE_ROLLING and on_edge.confidence == pytest.approx(0.0)
    half = classify(kin(stick=0.5 * (th.rolling_min + 1.0)))
    assert half.confidence == pytest.approx(0.5)
    near = classify(kin(contact=th.contact_full - 1e-4))
    assert near.regime == Regime.INTERMITTENT_RUB and near.confidence < 0.01
    weak = classify(kin(mean_vrel=0.15, thr=0.1))  # mean V_rel just above the band
    assert weak.regime == Regime.FORWARD_RUB and weak.confidence == pytest.approx(0.5)
    assert weak.deciding == 'mean_vrel'


def test_unsteady_windows_never_claim_high_confidence():
    """Per-sample (threshold) sticking decides a full-contact regime with capped confidence."""
    th = RegimeThresholds()
    for stats in ({'stick': 1.0}, {'stick': 0.6}, {'mean_vrel': 2.0}):
        est = classify(kin(method='threshold', **stats))
        assert est.confidence == pytest.approx(th.unsteady_confidence)
    # Contact-fraction decisions are not capped: the contact is measured sample by sample.
    assert classify(kin(contact=0.0, method='threshold')).confidence == pytest.approx(1.0)


def test_statement_names_the_detection_limit():
    """Rolling is stated with the slips it cannot exclude; other regimes by name."""
    from rotor_monitor.dsp.regime import regime_statement
    text = regime_statement(Regime.PURE_ROLLING, 2.4e-3, 0.003)
    assert text == 'pure rolling; slips below 2.4 mm/s (0.3 % of ω r_d) cannot be excluded'
    assert 'cannot be excluded' in regime_statement(Regime.STICK_SLIP, 1e-3, 0.001)
    assert regime_statement(Regime.FORWARD_RUB, 1e-3, 0.001) == 'forward rub'


def test_invalid_statistics_are_undetermined():
    """No data, NaN or out-of-range statistics never yield a regime."""
    assert classify(None).regime == Regime.UNDETERMINED
    for bad in ({'contact': math.nan}, {'stick': 1.5}, {'omega': math.inf},
                {'contact': -0.1}):
        est = classify(kin(**bad))
        assert est.regime == Regime.UNDETERMINED and est.confidence == 0.0


def test_contact_with_a_stopped_rotor_is_undetermined():
    """Without rotation there is no slip-speed scale to judge sticking."""
    assert classify(kin(omega=0.0)).regime == Regime.UNDETERMINED
    assert classify(kin(contact=0.0, omega=0.0)).regime == Regime.NO_CONTACT


def test_thresholds_are_validated():
    """Inconsistent thresholds raise ValueError."""
    with pytest.raises(ValueError, match='thresholds'):
        RegimeThresholds(contact_min=0.5, contact_full=0.4)
    with pytest.raises(ValueError, match='thresholds'):
        RegimeThresholds(stick_min=0.99, rolling_min=0.9)


P = RotorParams(mu=0.2, gamma=0.05)
OMEGA_C = float(critical_speed(0.2, P.beta, P.zeta, P.gamma, P.r0, P.rd))


def test_rolling_above_omega_c_agrees():
    """Observed rolling above Ω_c: possible and observed, no disagreement."""
    chk = analytic_check(P, 2 * OMEGA_C, Regime.PURE_ROLLING)
    assert chk.omega_c == pytest.approx(OMEGA_C)
    assert chk.omega_ratio == pytest.approx(2.0)
    assert chk.mu_lim == pytest.approx(float(mu_lim(P.beta, P.zeta, P.gamma)))
    assert chk.rolling_possible and chk.rolling_observed and not chk.disagreement


def test_rolling_below_omega_c_disagrees():
    """Rolling where friction cannot hold it is flagged."""
    chk = analytic_check(P, 0.5 * OMEGA_C, Regime.PURE_ROLLING)
    assert not chk.rolling_possible and chk.disagreement


def test_stick_slip_above_omega_c_disagrees_but_no_contact_does_not():
    """Full-contact rub without rolling above Ω_c is flagged; a rotor out of contact is not."""
    assert analytic_check(P, 0.4, Regime.STICK_SLIP).disagreement
    assert not analytic_check(P, 0.4, Regime.NO_CONTACT).disagreement
    assert not analytic_check(P, 0.4, Regime.INTERMITTENT_RUB).disagreement


def test_friction_below_mu_lim_rules_rolling_out():
    """μ ≤ μ_lim: Ω_c is undefined (nan), Ω/Ω_c reported as 0, rolling impossible."""
    low = P.replace(mu=0.1)
    chk = analytic_check(low, 0.9, Regime.CONTINUOUS_CROSSING)
    assert math.isnan(chk.omega_c) and chk.omega_ratio == 0.0
    assert not chk.rolling_possible and not chk.disagreement
    assert 'μ_lim' in chk.note
    assert analytic_check(low, 0.9, Regime.PURE_ROLLING).disagreement


def test_missing_speed():
    """A non-finite speed gives no verdict."""
    chk = analytic_check(P, math.nan, Regime.PURE_ROLLING)
    assert not chk.rolling_possible and not chk.disagreement and math.isnan(chk.omega_ratio)


@pytest.mark.parametrize('omega', [0.0, 0.05, 0.13, 0.2, 0.9, 3.0])
@pytest.mark.parametrize('mu', [0.1, 0.16, 0.2, 0.3])
def test_scalar_rolling_condition_matches_the_core(omega, mu):
    """The per-window scalar rolling condition equals rotor_monitor.core.analytic's."""
    from rotor_monitor.core.analytic import rolling_holds
    from rotor_monitor.dsp.regime import _rolling_holds
    p = P.replace(mu=mu)
    assert _rolling_holds(omega, p) == bool(rolling_holds(omega, p))
