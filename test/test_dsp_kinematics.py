"""Kinematics from the probes: SG operators, noise estimate, V_rel, contact and sticking."""

import math

import numpy as np
import pytest

from rotor_monitor.core.params import MachineScale
from rotor_monitor.dsp.kinematics import KinematicsEstimator, SavitzkyGolay
from rotor_monitor.dsp.kinematics_samples import clean_runs, count_crossings
from rotor_monitor.dsp.noise import noise_sigma
from rotor_monitor.dsp.sticking import fold_sticking
from rotor_monitor.dsp.synthetic import rubbing_orbit

FS = 10000.0
N = 4096
SCALE = MachineScale()
NOISE = 1e-6


@pytest.mark.parametrize('m,p', [(7, 3), (15, 3), (21, 4), (5, 2)])
@pytest.mark.parametrize('deriv', [0, 1])
def test_savgol_matches_scipy_including_edges(m, p, deriv):
    """The precomputed operators equal scipy's savgol_filter(mode='interp')."""
    from scipy.signal import savgol_filter  # here: ament and google import orders differ
    rng = np.random.default_rng(m + p)
    a = rng.normal(size=(2, 300)).cumsum(axis=1)
    sg = SavitzkyGolay(m, p, delta=0.05)
    ref = savgol_filter(a, m, p, deriv=deriv, delta=0.05, mode='interp', axis=-1)
    np.testing.assert_allclose(sg.apply(a, deriv), ref, rtol=1e-10, atol=1e-10)


def test_savgol_derivative_of_a_cubic_is_exact():
    """An order-3 filter differentiates a cubic exactly, at the edges too."""
    t = np.linspace(0, 2, 101)
    y = 1 - 2 * t + 0.5 * t ** 2 + 0.25 * t ** 3
    sg = SavitzkyGolay(9, 3, delta=t[1] - t[0])
    np.testing.assert_allclose(sg.apply(y, 1), -2 + t + 0.75 * t ** 2, atol=1e-9)


@pytest.mark.parametrize('kw', [{'window_length': 4, 'polyorder': 2},
                                {'window_length': 7, 'polyorder': 6},
                                {'window_length': 7, 'polyorder': 3, 'delta': 0.0}])
def test_savgol_rejects_bad_settings(kw):
    """Even windows, too high orders and non-positive spacing are errors."""
    with pytest.raises(ValueError, match='Savitzky-Golay'):
        SavitzkyGolay(**kw)


def test_noise_sigma_ignores_the_smooth_orbit():
    """σ of white noise on a 100-samples-per-cycle sinusoid of amplitude 4000 σ."""
    rng = np.random.default_rng(0)
    t = np.arange(N)
    sigma = 0.005
    a = 20.0 * np.sin(2 * np.pi * t / 100) + rng.normal(0, sigma, N)
    assert noise_sigma(a) == pytest.approx(sigma, rel=0.06)
    two = noise_sigma(np.vstack([a, 2 * a]))
    assert two[1] == pytest.approx(2 * two[0], rel=0.05)


def test_clean_runs_and_crossings():
    """Short gaps are filled and short runs dropped; crossings skip stick runs."""
    m = np.array([1, 1, 0, 1, 1, 1, 0, 0, 0, 0, 1, 0], dtype=bool)
    np.testing.assert_array_equal(clean_runs(m, min_true=3, min_false=2),
                                  [1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0])
    v = np.array([1.0, 0.5, -0.5, -1.0, 0.0, 0.0, 0.0, 1.0, -1.0])
    stick = np.array([0, 0, 0, 0, 1, 1, 1, 0, 0], dtype=bool)
    valid = np.ones(9, dtype=bool)
    # + → − (crossing), − → stick → + (no crossing), + → − (crossing)
    assert count_crossings(v, 0.1, stick, valid) == 2


def noisy(orbit, rng, sigma=NOISE):
    """Add white noise to the shaft orbit of a synthetic rubbing orbit."""
    return (orbit.x_m + rng.normal(0, sigma, orbit.x_m.size),
            orbit.y_m + rng.normal(0, sigma, orbit.y_m.size))


def g_stick_slip(psi, amp):
    """Slip speed that departs quadratically at ψ = 0, arrives linearly at π, sticks on (π, 2π)."""
    q = np.mod(psi, 2 * np.pi)
    return np.where(q < np.pi, amp * q ** 2 * (np.pi - q) / 4.13, 0.0)


def test_pure_rolling_orbit_rebuilds_vrel_zero_and_whirl():
    """A rolling circle (φ' R = −Ω Rd) with 1 µm noise: V_rel ≈ 0, τ_rel = 1, whirl exact."""
    om, r = 0.4, 8.757
    orb = rubbing_orbit(N, FS, om, r, lambda p: np.zeros_like(p))
    est = KinematicsEstimator(FS, SCALE, r0=1.05, rd=21.0)
    k = est.estimate(*noisy(orb, np.random.default_rng(1)), orb.phase)
    assert k.contact_fraction == 1.0
    assert k.stick_method == 'folded' and k.stick_fraction == pytest.approx(1.0)
    assert k.omega_mean == pytest.approx(om, rel=1e-9)
    assert np.sqrt(np.mean(k.vrel ** 2)) == pytest.approx(k.vrel_sigma, rel=0.15)
    assert k.whirl_hz == pytest.approx(-om * 21.0 / r * SCALE.natural_frequency_hz, rel=1e-4)
    assert k.whirl_direction == 'backward'
    assert np.median(k.r) == pytest.approx(r, rel=1e-4)
    assert k.noise_sigma * SCALE.eccentricity_m == pytest.approx(NOISE, rel=0.08)


@pytest.mark.parametrize('om,r,amp', [(0.4, 8.0, 0.15), (0.4, 8.0, 1.0), (0.2, 4.6, 0.1),
                                      (0.8, 16.0, 0.5)])
def test_stick_slip_fraction_within_0_05(om, r, amp):
    """Known stick intervals (V_rel = 0 on half a ψ turn): τ_rel to within 0.05."""
    orb = rubbing_orbit(N, FS, om, r, lambda p: g_stick_slip(p, amp))
    est = KinematicsEstimator(FS, SCALE)
    k = est.estimate(*noisy(orb, np.random.default_rng(3)), orb.phase)
    assert k.stick_method == 'folded'
    assert k.stick_fraction == pytest.approx(orb.tau_rel, abs=0.05)
    assert k.folded.sticks_per_turn == 1 and k.crossings == 0
    # Independent check of V_rel itself: the rebuilt slip speed follows the truth.
    assert np.sqrt(np.mean((k.vrel - orb.vrel) ** 2)) < 3 * k.vrel_sigma
    # The per-sample stick mask agrees with the truth on most samples.
    assert np.mean(k.stick == (orb.vrel == 0)) > 0.9


def test_continuous_crossing_has_crossings_and_no_sticking():
    """V_rel = cos ψ crosses zero twice per ψ turn and never sticks."""
    orb = rubbing_orbit(N, FS, 0.6, 12.0, lambda p: 1.0 * np.cos(p))
    k = KinematicsEstimator(FS, SCALE).estimate(*noisy(orb, np.random.default_rng(5)),
                                                orb.phase)
    assert k.stick_fraction < 0.005
    turns = (orb.psi[-1] - orb.psi[0]) / (2 * np.pi)
    assert k.crossings == pytest.approx(2 * turns, abs=2)


@pytest.mark.parametrize('offset,sign', [(2.0, 1), (-1.0, -1)])
def test_one_sided_slip(offset, sign):
    """V_rel of one sign throughout: no stick, no crossing, mean V_rel of that sign."""
    orb = rubbing_orbit(N, FS, 0.5, 10.0, lambda p: offset + 0.3 * np.cos(p))
    k = KinematicsEstimator(FS, SCALE).estimate(*noisy(orb, np.random.default_rng(6)),
                                                orb.phase)
    assert k.stick_fraction == 0.0 and k.crossings == 0
    assert k.mean_vrel == pytest.approx(offset, abs=0.02)
    assert np.sign(k.mean_vrel) == sign


def test_forward_synchronous_whirl_out_of_contact():
    """Unbalance whirl inside the clearance: no contact, forward at the rotor speed."""
    om = 0.3
    t = np.arange(N) / FS
    th = om * SCALE.omega2 * t
    e = SCALE.eccentricity_m
    x, y = 0.5 * e * np.cos(th - 0.4), 0.5 * e * np.sin(th - 0.4)
    k = KinematicsEstimator(FS, SCALE).estimate(x, y, np.mod(th, 2 * np.pi))
    assert k.contact_fraction == 0.0 and k.stick_fraction == 0.0
    assert k.whirl_direction == 'forward'
    assert k.whirl_hz == pytest.approx(om * SCALE.natural_frequency_hz, rel=1e-6)
    assert math.isnan(k.mean_vrel)


def test_intermittent_contact_fraction():
    """An off-centre circle crossing the clearance circle: contact fraction = truth."""
    om = 0.3
    t = np.arange(N) / FS
    th = om * SCALE.omega2 * t
    e = SCALE.eccentricity_m
    z = e * (0.3 + 1.0 * np.exp(1j * th))
    k = KinematicsEstimator(FS, SCALE, r0=1.05).estimate(z.real, z.imag, np.mod(th, 2 * np.pi))
    truth = np.mean(np.abs(z) / e >= 1.05)
    assert 0.1 < truth < 0.9
    assert k.contact_fraction == pytest.approx(truth, abs=0.002)
    assert k.stick_method == 'threshold'


def test_fold_reports_non_periodic_motion():
    """V_rel that is not a function of ψ gives a large residual ratio."""
    rng = np.random.default_rng(0)
    psi = np.linspace(0, 60 * 2 * np.pi, N)
    v = np.sin(0.37 * psi) * 0.5 + rng.normal(0, 0.01, N)
    fs_ = fold_sticking(v, psi, 0.01)
    assert fs_.residual_ratio > 10
    # Periodic (and smooth within a bin): only the noise remains.
    fp = fold_sticking(np.sin(psi) * 0.05 + rng.normal(0, 0.01, N), psi, 0.01)
    assert fp.residual_ratio == pytest.approx(1.0, abs=0.1)
    assert fold_sticking(v[:10], psi[:10], 0.01) is None  # empty bins


@pytest.mark.parametrize('kw,match', [
    ({'x_m': np.zeros(3), 'y_m': np.zeros(3), 'phase': np.zeros(3)}, 'at least'),
    ({'x_m': np.zeros(64), 'y_m': np.zeros(63), 'phase': np.zeros(64)}, 'equal length'),
    ({'x_m': np.full(64, np.nan), 'y_m': np.zeros(64), 'phase': np.zeros(64)}, 'NaN'),
    ({'x_m': np.full(64, 1e305), 'y_m': np.full(64, 1e305), 'phase': np.zeros(64)}, 'non-finite'),
])
def test_estimator_input_errors(kw, match):
    """Malformed or overflowing input raises ValueError with a clear message."""
    with pytest.raises(ValueError, match=match):
        KinematicsEstimator(FS, SCALE).estimate(**kw)


def test_shaft_at_rest_is_valid_data():
    """An all-zero orbit with a stopped rotor is no contact, not an error."""
    k = KinematicsEstimator(FS, SCALE).estimate(np.zeros(64), np.zeros(64), np.zeros(64))
    assert k.contact_fraction == 0.0 and k.whirl_direction == 'none'
    assert np.all(np.isfinite(k.vrel))


def test_circular_runs():
    """Runs wrap around the end of the profile; all-True is a single run."""
    from rotor_monitor.dsp.folded_profile import _runs_circular
    assert _runs_circular([True, False, False, True, True]) == [(3, 6)]
    assert _runs_circular([False, True, True, False]) == [(1, 3)]
    assert _runs_circular([True, True]) == [(0, 2)]
    assert _runs_circular([False, False]) == []


def test_unwrap_matches_numpy():
    """The fast unwrap equals numpy.unwrap on wrapped random walks of either sign."""
    from rotor_monitor.dsp.kinematics_samples import unwrap
    rng = np.random.default_rng(9)
    for drift in (0.3, -0.3, 0.0):
        p = np.cumsum(drift + rng.normal(0, 0.5, 2000))
        w = np.angle(np.exp(1j * p))
        np.testing.assert_allclose(unwrap(w), np.unwrap(w), atol=1e-9)


@pytest.mark.parametrize('fs,k_expected', [(2000.0, 1), (10000.0, 1), (40000.0, 2)])
def test_slope_fit_span_follows_the_samples_per_natural_period(fs, k_expected):
    """The half-span k follows the window's ψ rate (docs/dsp.md: 1 at 20-100 spp, 2 at 400)."""
    om, r = 0.4, 8.757
    orb = rubbing_orbit(N, fs, om, r, lambda p: np.zeros_like(p))
    est = KinematicsEstimator(fs, SCALE, r0=1.05, rd=21.0)
    k = est.estimate(orb.x_m, orb.y_m, orb.phase)
    psi_rate = om * (1.0 + 21.0 / r)  # rolling: ψ' = Ω − φ' = Ω (1 + Rd / R)
    assert k.half_span == est.half_span(psi_rate) == k_expected
    fixed = KinematicsEstimator(fs, SCALE, r0=1.05, rd=21.0, sg_window=9)
    assert fixed.estimate(orb.x_m, orb.y_m, orb.phase).half_span == fixed.half_span(1.0) == 4


@pytest.mark.parametrize('scale', [1e-6, 1.0, 1e6])
def test_angle_steps_are_atan2_of_consecutive_samples(scale):
    """The vectorised atan2 of the whirl angle's steps against numpy's, in every octant."""
    from rotor_monitor.dsp.angle_steps import _angle_steps

    rng = np.random.default_rng(7)
    xy = rng.normal(size=(2, 20001)) * scale
    # Steps of exactly ±π/4, ±π/2, ±3π/4 and π (octant edges) and a backward rotation.
    edges = np.exp(1j * np.cumsum([0.0, 0.25, 0.25, -0.75, 0.5, 1.0, -1.0]) * np.pi) * scale
    xy[:, :7] = edges.real, edges.imag
    out = np.empty(xy.shape[1] - 1)
    _angle_steps(np.ascontiguousarray(xy), out)
    x, y = xy
    want = np.arctan2(x[:-1] * y[1:] - y[:-1] * x[1:], x[:-1] * x[1:] + y[:-1] * y[1:])
    # ±π are the same step: compare on the circle.
    diff = np.angle(np.exp(1j * (out - want)))
    assert np.max(np.abs(diff)) < 1e-10
    assert np.all(np.abs(out) <= np.pi)


def test_angle_step_from_or_to_the_origin_is_zero():
    """A sample at the origin has no angle: its steps are 0 (no NaN into the sums)."""
    from rotor_monitor.dsp.angle_steps import _angle_steps

    xy = np.array([[1.0, 0.0, -1.0], [0.5, 0.0, 2.0]])
    out = np.full(2, np.nan)
    _angle_steps(xy, out)
    assert out.tolist() == [0.0, 0.0]
