"""The friction estimator against core runs and the closed forms."""

import math

import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed, rolling_radius
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.steady import classify
from rotor_monitor.friction import (FrictionConfig, FrictionEstimator, TauRelSurrogate,
                                    WindowObservation)
from rotor_monitor.friction.observations import critical_mu

BASE = RotorParams()
GAMMA = 0.05
SCALE = MachineScale()


@pytest.fixture(scope='module')
def surrogate():
    """One inline surrogate for the module: columns are shared between the tests."""
    return TauRelSurrogate(BASE, background=False)


def estimator(surrogate, **config):
    return FrictionEstimator(BASE, SCALE, FrictionConfig(gamma=GAMMA, **config), surrogate)


def window(i, omega, regime, tau, radius=math.nan, **kw):
    return WindowObservation(stamp_s=0.2 * i, duration_s=0.4, omega=omega, regime=regime,
                             tau_rel=tau, radius=radius, **kw)


def test_tau_rel_inversion_recovers_mu_of_a_core_run(surrogate):
    mu = 0.237
    est = estimator(surrogate)
    for i, om in enumerate((0.433, 0.433, 0.561)):   # off the bin centres
        r = classify(BASE.replace(mu=mu, gamma=GAMMA, omega=om))
        assert r.regime == 'stick_slip'
        e = est.update(window(i, om, r.regime, r.tau_rel, tau_sigma=0.002))
    assert e.mu == pytest.approx(mu, rel=0.01)
    assert e.mu_lo <= mu <= e.mu_hi and e.mu_upper_bounded and e.mu_lower_bounded
    # Ω_c, μ_lim and the margin follow from the same posterior.
    oc = float(critical_speed(mu, BASE.beta, BASE.zeta, GAMMA, BASE.r0, BASE.rd))
    assert e.omega_c_lo <= oc <= e.omega_c_hi
    assert e.mu_lim == pytest.approx(2 * BASE.zeta * math.sqrt(BASE.beta + 1) + GAMMA)
    assert e.speed_ratio == pytest.approx(0.561 / e.omega_c)
    assert e.rpm_to_omega_c == pytest.approx(SCALE.speed_rpm(e.omega_c - 0.561))
    assert e.p_whip_possible == pytest.approx(1.0, abs=1e-4)   # 0.561 is far above Ω_c ≈ 0.09
    assert 'dry whip possible from' in e.text
    assert est.check_typed(mu).flagged is False
    flag = est.check_typed(0.4)
    assert flag.flagged and 'far outside' in flag.text and flag.tail_probability < 1e-3


def test_rolling_window_gives_the_closed_form_lower_bound_only(surrogate):
    om = 0.15
    r = float(rolling_radius(om, BASE.beta, BASE.r0, BASE.rd))
    bound = float(critical_mu(om, BASE, GAMMA))
    # Before the core column is in, the closed form alone: a soft step at the bound
    # (1 % model tolerance: density 1e-3 of the peak 3.1 tolerances below it).
    early = FrictionEstimator(BASE, SCALE, FrictionConfig(gamma=GAMMA), background=True)
    e = early.update(window(0, om, 'pure_rolling', 1.0, radius=r))
    assert e.pending_columns == 1
    assert 0.965 * bound <= e.mu_min <= bound
    # With the core column: rolling at 0.15 needs about the same (unbalance is small).
    est = estimator(surrogate, reference_mu=0.3)
    e = est.update(window(0, om, 'pure_rolling', 1.0, radius=r))
    assert e.mu_min == pytest.approx(bound, rel=0.03)
    assert e.mu_lower_bounded and not e.mu_upper_bounded
    assert e.mu_max == 1.0                        # nothing bounds μ from above
    # Not constrained above: the text says where dry whip would start at the typed μ.
    n = SCALE.speed_rpm(float(critical_speed(0.3, BASE.beta, BASE.zeta, GAMMA, BASE.r0,
                                             BASE.rd)))
    assert e.text.endswith(f'dry whip possible above {n:.0f} rpm if mu >= 0.300')
    # A typed μ above the lower bound is plausible; one below it is flagged.
    assert not est.check_typed(0.6).flagged
    assert est.check_typed(0.1).flagged


def test_coast_down_onset_inverts_eq19(surrogate):
    mu = 0.26
    oc = float(critical_speed(mu, BASE.beta, BASE.zeta, GAMMA, BASE.r0, BASE.rd))
    est = estimator(surrogate, edge_points=0)
    speeds = oc * np.array([1.10, 1.07, 1.04, 1.01, 0.98, 0.95])
    for i, om in enumerate(speeds):
        rolling = om > oc
        r = float(rolling_radius(om, BASE.beta, BASE.r0, BASE.rd))
        e = est.update(window(i, om, 'pure_rolling' if rolling else 'forward_rub',
                              1.0 if rolling else 0.0, radius=r,
                              omega_first=om * 1.01, omega_last=om * 0.99))
    assert e.onsets == 1
    onset = est.onsets[0]
    assert onset.omega_lo == pytest.approx(0.98 * 0.99 * oc)
    # Widened by the speed lost in lag_tau at the ramp rate of the last rolling window.
    last = 1.01 * oc
    lag = FrictionConfig().lag_tau * 0.02 * last / (0.4 * SCALE.omega2)
    assert onset.omega_hi == pytest.approx(1.01 * last + lag)
    lo, hi = onset.mu_bracket(BASE, GAMMA)
    assert lo < mu < hi
    # Inside the bracket, away from the soft edges, the posterior is flat: the median is
    # the μ of the bracket's middle in Ω_c, within the width of the soft edges.
    assert e.mu_lo <= mu <= e.mu_hi
    assert e.mu == pytest.approx(mu, rel=0.01)
    assert e.mu_lo >= 0.97 * lo and e.mu_hi <= 1.03 * hi


def test_a_single_backward_window_is_no_onset(surrogate):
    est = estimator(surrogate)
    est.update(window(0, 0.1, 'pure_rolling', 1.0, radius=5.0))
    e = est.update(window(1, 0.09, 'forward_rub', 0.0))
    assert e.onsets == 0
    # A gap between windows also breaks a backward run.
    for i in range(3):
        est.update(window(2 + i, 0.1, 'pure_rolling', 1.0, radius=5.0))
    assert est.update(window(20, 0.09, 'forward_rub', 0.0)).onsets == 0


def test_update_never_waits_for_the_core():
    est = FrictionEstimator(BASE, SCALE, FrictionConfig(gamma=GAMMA), background=True)
    r = classify(BASE.replace(mu=0.21, gamma=GAMMA, omega=0.5))
    e = est.update(window(0, 0.5, r.regime, r.tau_rel))
    assert e.pending_columns == 1 and not e.mu_upper_bounded
    assert est.wait(60.0)
    e = est.estimate()
    assert e.pending_columns == 0 and e.mu_upper_bounded
    assert e.mu_lo <= 0.21 <= e.mu_hi


def test_windows_without_backward_whirl_carry_no_information(surrogate):
    est = estimator(surrogate)
    prior = est.estimate()
    for i, regime in enumerate(('forward_rub', 'no_contact', 'intermittent_rub',
                                'undetermined')):
        e = est.update(window(i, 0.4, regime, 0.0))
    assert (e.mu, e.mu_lo, e.mu_hi) == (prior.mu, prior.mu_lo, prior.mu_hi)
    assert e.windows == 4 and e.backward_windows == 0
    assert e.text.startswith('mu not constrained yet: dry whip possible above')


def test_bad_input_is_refused_with_a_clear_message(surrogate):
    est = estimator(surrogate)
    with pytest.raises(TypeError, match='WindowObservation'):
        est.update({'omega': 0.3})
    with pytest.raises(ValueError, match='typed mu'):
        est.check_typed(math.nan)
    with pytest.raises(ValueError, match='mu_range'):
        FrictionConfig(mu_range=(0.5, 0.1))
    with pytest.raises(ValueError, match='gamma'):
        FrictionConfig(gamma=-0.1)


@pytest.mark.slow
def test_gamma_needs_the_onset_besides_stick_slip():
    """τ_rel pins about μ − 1.09 γ only; the onset's Ω_c(μ, γ) crosses that ridge."""
    mu, gamma = 0.25, 0.035
    cfg = FrictionConfig(gamma=None, gamma_range=(0.0, 0.1), n_gamma=11, n_mu=801)
    est = FrictionEstimator(BASE, SCALE, cfg, background=False)
    for i, om in enumerate((0.4, 0.6, 0.8, 1.0)):
        r = classify(BASE.replace(mu=mu, gamma=gamma, omega=om))
        e = est.update(window(i, om, r.regime, r.tau_rel, tau_sigma=0.003))
    assert e.gamma_lo <= 0.01 and e.gamma_hi >= 0.09      # γ not identified ...
    assert e.mu_hi - e.mu_lo > 0.08                       # ... so neither is μ
    oc = float(critical_speed(mu, BASE.beta, BASE.zeta, gamma, BASE.r0, BASE.rd))
    for j, f in enumerate((1.05, 1.03, 1.01, 0.99, 0.97)):
        om = f * oc
        r = float(rolling_radius(om, BASE.beta, BASE.r0, BASE.rd))
        e = est.update(window(10 + j, om, 'pure_rolling' if f > 1 else 'forward_rub',
                              1.0 if f > 1 else 0.0, radius=r))
    assert e.onsets == 1
    # Identified to the γ grid's resolution (0.01; γ = 0.035 lies between two nodes).
    assert e.gamma_lo <= gamma <= e.gamma_hi
    assert e.gamma_hi - e.gamma_lo <= 0.04
    assert e.mu_lo <= mu <= e.mu_hi
    assert e.mu == pytest.approx(mu, rel=0.05)


def test_a_bias_common_to_all_speeds_does_not_average_away(surrogate):
    mu, bias = 0.25, 0.02                       # the detector reads every τ_rel 0.02 high
    speeds = (0.45, 0.55, 0.65, 0.75, 0.85)
    exact = [classify(BASE.replace(mu=mu, gamma=GAMMA, omega=om)).tau_rel for om in speeds]
    results = {}
    for common in (0.0, 0.01):
        est = estimator(surrogate, tau_common_sigma=common, tau_sys_sigma=0.005)
        for i, (om, tau) in enumerate(zip(speeds, exact)):
            e = est.update(window(i, om, 'stick_slip', tau + bias, tau_sigma=0.01))
        results[common] = e
    # Treated as independent, five speeds shrink the interval until it misses the truth;
    # with the common bias marginalised it holds the truth.
    assert not results[0.0].mu_lo <= mu <= results[0.0].mu_hi
    assert results[0.01].mu_lo <= mu <= results[0.01].mu_hi
    assert results[0.01].mu_hi - results[0.01].mu_lo > results[0.0].mu_hi - results[0.0].mu_lo


def test_a_batch_gives_the_posterior_of_the_windows_one_by_one(surrogate):
    """add_many (the tracker's batches) = add per window: stick-slip, rolling, an onset."""
    mu = 0.26
    oc = float(critical_speed(mu, BASE.beta, BASE.zeta, GAMMA, BASE.r0, BASE.rd))
    obs = []
    for i, om in enumerate((0.433, 0.433, 0.5, 0.561)):
        r = classify(BASE.replace(mu=mu, gamma=GAMMA, omega=om))
        obs.append(window(i, om, r.regime, r.tau_rel, tau_sigma=0.002))
    for i, om in enumerate(oc * np.array([1.10, 1.04, 0.98, 0.95]), start=len(obs)):
        rolling = om > oc
        obs.append(window(i, om, 'pure_rolling' if rolling else 'forward_rub',
                          1.0 if rolling else 0.0,
                          radius=float(rolling_radius(om, BASE.beta, BASE.r0, BASE.rd)),
                          omega_first=om * 1.01, omega_last=om * 0.99))
    one, batch = estimator(surrogate), estimator(surrogate)
    for o in obs:
        one.add(o)
    batch.add_many(obs[:3])
    batch.add_many(obs[3:])
    assert batch.onsets == one.onsets and len(one.onsets) == 1
    np.testing.assert_allclose(batch.posterior(), one.posterior(), rtol=1e-9, atol=1e-300)
    a, b = batch.estimate().as_dict(), one.estimate().as_dict()
    assert a['mu_lo'] <= mu <= a['mu_hi']
    for key, value in b.items():
        assert a[key] == (pytest.approx(value, rel=1e-9) if isinstance(value, float)
                          else value), key
