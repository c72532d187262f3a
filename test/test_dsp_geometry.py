"""Probe geometry: readings ↔ shaft X/Y for orthogonal, ±45° and skewed probe pairs."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from rotor_monitor.dsp.geometry import ProbePair
from rotor_monitor.dsp.spectrum import full_spectrum
from rotor_monitor.dsp.synthetic import whirl_orbit


def test_orthogonal_probes_read_x_and_y_directly():
    """Probes at 0° and 90° read the shaft X and Y themselves."""
    pp = ProbePair.from_degrees(0.0, 90.0)
    dx, dy = pp.to_probes([1.0, 0.0, -2.0], [0.0, 1.0, 3.0])
    np.testing.assert_allclose(dx, [1.0, 0.0, -2.0], atol=1e-15)
    np.testing.assert_allclose(dy, [0.0, 1.0, 3.0], atol=1e-15)


def test_default_45_135_readings_of_known_positions():
    """A shaft at +x reads +cos45 on X and cos135 = −cos45 on Y; at +y both read +sin45."""
    pp = ProbePair()
    c = math.sqrt(0.5)
    dx, dy = pp.to_probes(np.array([1.0, 0.0]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(dx, [c, c], atol=1e-15)
    np.testing.assert_allclose(dy, [-c, c], atol=1e-15)
    x, y = pp.to_shaft(dx, dy)
    np.testing.assert_allclose(x, [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(y, [0.0, 1.0], atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.floats(-math.pi, math.pi), st.floats(0.2, math.pi - 0.2),
       st.lists(st.floats(-1e-3, 1e-3), min_size=1, max_size=20))
def test_round_trip_for_any_non_parallel_pair(ax, gap, xs):
    """to_shaft inverts to_probes for any pair of probe axes that are not parallel."""
    pp = ProbePair(ax, ax + gap)
    x = np.asarray(xs)
    y = x[::-1] * 0.7 + 1e-4
    back = pp.to_shaft(*pp.to_probes(x, y))
    np.testing.assert_allclose(back[0], x, atol=1e-12)
    np.testing.assert_allclose(back[1], y, atol=1e-12)


@pytest.mark.parametrize('angles', [(0.0, 90.0), (45.0, 135.0), (10.0, 70.0)])
def test_mountings_give_the_same_orbit_and_whirl_sign(angles):
    """A forward circle plus a backward line is rebuilt identically from any mounting."""
    fs, n = 10000.0, 4096
    f_fwd, f_bwd = fs * 100 / n, -fs * 200 / n  # on bins
    t, x, y = whirl_orbit(n, fs, [(50e-6, f_fwd), (20e-6j, f_bwd)])
    pp = ProbePair.from_degrees(*angles)
    xs, ys = pp.to_shaft(*pp.to_probes(x, y))
    np.testing.assert_allclose(xs, x, atol=1e-15)
    np.testing.assert_allclose(ys, y, atol=1e-15)
    spec = full_spectrum(xs, ys, fs)
    f_pos, a_pos = spec.peak(1.0, fs / 2)
    f_neg, a_neg = spec.peak(-fs / 2, -1.0)
    assert f_pos == pytest.approx(f_fwd, abs=1e-6) and a_pos == pytest.approx(50e-6, rel=1e-9)
    assert f_neg == pytest.approx(f_bwd, abs=1e-6) and a_neg == pytest.approx(20e-6, rel=1e-9)


def test_counterclockwise_motion_is_forward_with_default_probes():
    """Shaft moving +x → +y (counterclockwise about +z) puts the line at positive frequency."""
    fs, n = 10000.0, 1024
    t = np.arange(n) / fs
    f = fs * 16 / n
    pp = ProbePair()
    px, py = pp.to_probes(np.cos(2 * math.pi * f * t), np.sin(2 * math.pi * f * t))
    spec = full_spectrum(*pp.to_shaft(px, py), fs)
    assert spec.freqs_hz[np.argmax(spec.amplitude)] == pytest.approx(f)


@pytest.mark.parametrize('bad', [(0.0, 0.0), (0.3, 0.3 + math.pi), (0.0, 1e-4)])
def test_parallel_probes_are_rejected(bad):
    """Parallel (or anti-parallel) axes cannot fix X and Y: a clear ValueError."""
    with pytest.raises(ValueError, match='parallel'):
        ProbePair(*bad)


@pytest.mark.parametrize('bad', [math.nan, math.inf, 'a', None, True])
def test_non_finite_angles_are_rejected(bad):
    """Angles must be finite numbers."""
    with pytest.raises(ValueError, match='finite'):
        ProbePair(bad, 1.0)


def test_shape_mismatch_is_rejected():
    """Readings of different lengths are an error, not a broadcast."""
    with pytest.raises(ValueError, match='shape'):
        ProbePair().to_shaft(np.zeros(3), np.zeros(4))
