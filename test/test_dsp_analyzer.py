"""The per-window pipeline end to end: synthetic known answers, the simulator, bad input."""

import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
import numpy as np
import pytest

from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.dsp import AnalyzerConfig, ProbePair, WindowAnalyzer, WindowSpec
from rotor_monitor.dsp.synthetic import rubbing_orbit

FS = 10000.0
N = 4096
SCALE = MachineScale()


def analyzer(n=N, mu=0.2, probes=ProbePair()):
    """Build a default analyzer for the paper's base machine."""
    return WindowAnalyzer(AnalyzerConfig(window=WindowSpec(n), probes=probes,
                                         machine=RotorParams(mu=mu, gamma=0.05)))


def test_unbalance_whirl_inside_the_clearance():
    """A forward 1X circle of 0.1 mm: no contact, 1X line, forward ellipse, radius stats."""
    om = 0.35
    t = np.arange(N) / FS
    th = om * SCALE.omega2 * t
    a = 0.1e-3 * np.exp(0.7j)
    z = a * np.exp(1j * th)
    an = analyzer()
    px, py = an.config.probes.to_probes(z.real, z.imag)
    res = an.analyze(t, px, py, np.mod(th, 2 * math.pi))
    assert res.regime.regime == Regime.NO_CONTACT
    assert res.lines.speed_hz == pytest.approx(om * 100.0, rel=1e-9)
    assert res.lines.forward_1x == pytest.approx(abs(a), rel=1e-6)
    assert res.ellipse.precession == 'forward'
    assert abs(res.ellipse.forward - a) < 1e-6 * abs(a)  # phasor at the keyphasor mark
    assert res.lines.forward_hz == pytest.approx(om * 100.0, rel=1e-3)
    assert res.orbit.max_over_clearance == pytest.approx(0.1 / 0.21, rel=1e-6)
    assert not res.analytic.disagreement


@pytest.mark.parametrize('probes', [ProbePair.from_degrees(0, 90), ProbePair()])
def test_dry_whip_with_unbalance(probes):
    """Rolling backward whirl plus a small 1X: pure rolling, backward line at φ' f_n."""
    om, r = 0.4, 8.757
    orb = rubbing_orbit(N, FS, om, r, lambda p: np.zeros_like(p))
    t = orb.t
    th = om * SCALE.omega2 * t
    z = orb.x_m + 1j * orb.y_m + 5e-6 * np.exp(1j * th)  # small synchronous component
    rng = np.random.default_rng(0)
    an = analyzer(probes=probes)
    px, py = probes.to_probes(z.real, z.imag)
    px = px + rng.normal(0, 1e-6, N)
    py = py + rng.normal(0, 1e-6, N)
    res = an.analyze(t, px, py, orb.phase)
    assert res.regime.regime == Regime.PURE_ROLLING
    whirl = orb.dphi[0] * SCALE.natural_frequency_hz
    assert res.lines.backward_hz == pytest.approx(whirl, rel=1e-3)
    assert res.kinematics.whirl_hz == pytest.approx(whirl, rel=1e-3)
    assert res.lines.backward_amp == pytest.approx(r * SCALE.eccentricity_m, rel=5e-3)
    assert res.lines.forward_1x == pytest.approx(5e-6, rel=0.05)
    assert res.lines.backward_to_1x == pytest.approx(r * SCALE.eccentricity_m / 5e-6,
                                                     rel=0.06)
    assert res.analytic.rolling_observed and res.analytic.rolling_possible


def test_sample_time_checks():
    """Times that are not uniform at the configured rate are rejected with a reason."""
    an = analyzer(n=64)
    t = np.arange(64) / FS
    z = np.zeros(64)
    an.analyze(t, z, z, z)
    gap = t.copy()
    gap[30:] += 0.01
    with pytest.raises(ValueError, match='uniform'):
        an.analyze(gap, z, z, z)
    with pytest.raises(ValueError, match='uniform'):
        an.analyze(t * 2, z, z, z)
    with pytest.raises(ValueError, match='shape'):
        an.analyze(t, z[:-1], z, z)


def simulate_window(params, seed):
    """Simulate a 4096-sample window (after a transient), add probe noise and analyse it."""
    from rotor_monitor.core.simulate import Simulator
    h = SCALE.omega2 / FS
    sim = Simulator(params, start='backward')
    sim.run_until(300.0)
    tr = sim.advance(N, h)
    an = analyzer(mu=params.mu)
    e = SCALE.eccentricity_m
    px, py = an.config.probes.to_probes(e * tr.x, e * tr.y)
    rng = np.random.default_rng(seed)
    res = an.analyze(np.arange(N) / FS, px + rng.normal(0, 1e-6, N),
                     py + rng.normal(0, 1e-6, N), tr.theta)
    return tr, res


@pytest.mark.parametrize('omega,mu,regime', [(0.2, 0.2, Regime.PURE_ROLLING),
                                             (0.4, 0.2, Regime.STICK_SLIP),
                                             (0.9, 0.16, Regime.STICK_SLIP)])
def test_against_the_exact_simulator(omega, mu, regime):
    """Figure cases of docs/model.md: regime, τ_rel within 0.05, whirl within 1 % of the truth."""
    tr, res = simulate_window(RotorParams(omega=omega, mu=mu, gamma=0.05), seed=7)
    truth_tau = float(np.mean(tr.mode == Mode.STICK))
    assert res.regime.regime == regime
    assert res.kinematics.stick_fraction == pytest.approx(truth_tau, abs=0.05)
    truth_whirl = float(np.mean(tr.dphi)) * SCALE.natural_frequency_hz
    assert res.kinematics.whirl_hz == pytest.approx(truth_whirl, rel=0.01)
    assert res.omega == pytest.approx(omega, rel=1e-9)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(px=hnp.arrays(np.float64, st.integers(0, 80), elements=anything),
       py=hnp.arrays(np.float64, st.integers(0, 80), elements=anything),
       ph=hnp.arrays(np.float64, st.integers(0, 80), elements=anything))
def test_arbitrary_arrays_never_crash_or_yield_a_regime_from_bad_data(px, py, ph):
    """Any arrays: either a ValueError, or a result; non-finite input is always an error."""
    an = _SMALL
    bad = not (px.shape == py.shape == ph.shape == (64,)) or not (
        np.isfinite(px).all() and np.isfinite(py).all() and np.isfinite(ph).all())
    try:
        res = an.analyze(None, px, py, ph)
    except ValueError as exc:
        assert str(exc)
        return
    assert not bad, 'invalid input produced a result'
    assert isinstance(res.regime.regime, Regime)
    assert 0.0 <= res.regime.confidence <= 1.0


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scale=st.sampled_from([0.0, 1e-12, 1e-6, 1e-3, 1.0, 1e6, 1e150, 1e300]),
       seed=st.integers(0, 2 ** 16))
def test_finite_data_of_any_magnitude(scale, seed):
    """Finite data from zero to huge: a result with finite statistics, or a ValueError."""
    rng = np.random.default_rng(seed)
    px, py = rng.normal(0, 1, (2, 64)) * scale
    ph = np.mod(np.arange(64) * 0.05 + rng.normal(0, 0.01, 64), 2 * math.pi)
    try:
        res = _SMALL.analyze(None, px, py, ph)
    except ValueError as exc:
        assert 'non-finite' in str(exc) or 'too large' in str(exc)
        return
    k = res.kinematics
    assert 0.0 <= k.contact_fraction <= 1.0 and 0.0 <= k.stick_fraction <= 1.0
    assert np.isfinite(k.vrel).all() and res.regime.regime in Regime


_SMALL = analyzer(n=64)


def test_orbit_stats_of_a_window_match_the_plain_radius_of_its_orbit():
    """The fused pipeline's orbit radius statistics equal those of its own x, y and R."""
    orb = rubbing_orbit(N, FS, 0.4, 8.5, lambda p: np.zeros_like(p))
    an = analyzer()
    rng = np.random.default_rng(3)
    px, py = an.config.probes.to_probes(orb.x_m + rng.normal(0, 1e-6, N),
                                        orb.y_m + rng.normal(0, 1e-6, N))
    res = an.analyze(orb.t, px, py, orb.phase)
    e = SCALE.eccentricity_m
    r_m = res.kinematics.r * e
    clearance = an.config.machine.r0 * e
    assert res.orbit.radius_min == pytest.approx(r_m.min(), rel=1e-12)
    assert res.orbit.radius_max == pytest.approx(r_m.max(), rel=1e-12)
    assert res.orbit.radius_mean == pytest.approx(r_m.mean(), rel=1e-12)
    assert res.orbit.clearance == pytest.approx(clearance, rel=1e-12)
    assert res.orbit.fraction_outside == np.mean(r_m >= clearance) == 1.0
    # ... and the orbit itself is the probes inverted (the known circle of radius 8.5 e).
    assert np.median(np.hypot(res.x_m, res.y_m)) == pytest.approx(8.5 * e, rel=1e-4)
    assert res.orbit.radius_mean == pytest.approx(8.5 * e, rel=1e-4)
