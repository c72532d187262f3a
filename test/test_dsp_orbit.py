"""1X orbit by synchronous demodulation, ellipse geometry, orbit radius vs clearance."""

import math

import numpy as np
import pytest

from rotor_monitor.dsp.orbit import demodulate_1x, Ellipse1X, orbit_stats, probe_pkpk
from rotor_monitor.dsp.windows import make_window


def chirp_phase(n, f0, f1, fs=10000.0):
    """Rotor angle of a linear speed ramp f0 → f1 [Hz] (not a whole number of turns)."""
    t = np.arange(n) / fs
    dur = n / fs
    return 2 * math.pi * (f0 * t + 0.5 * (f1 - f0) * t ** 2 / dur)


@pytest.mark.parametrize('weights', [None, 'hann'])
def test_demodulation_recovers_forward_backward_and_offset(weights):
    """Recover c, a_f, a_b of z = c + a_f e^{iθ} + a_b e^{−iθ} exactly, θ from a speed ramp."""
    n = 3000
    th = chirp_phase(n, 40.0, 55.0)
    a_f, a_b, c = 40e-6 * np.exp(0.4j), 15e-6 * np.exp(-2.0j), 3e-6 - 1e-6j
    z = c + a_f * np.exp(1j * th) + a_b * np.exp(-1j * th)
    w = None if weights is None else make_window('hann', n)
    ell = demodulate_1x(z.real, z.imag, np.mod(th, 2 * math.pi), w)
    assert abs(ell.forward - a_f) < 1e-12 and abs(ell.backward - a_b) < 1e-12
    assert abs(ell.offset - c) < 1e-12


def test_demodulation_rejects_other_whirl_lines():
    """A strong non-synchronous backward line barely leaks into the Hann-weighted 1X fit."""
    n, fs = 4096, 10000.0
    th = chirp_phase(n, 40.0, 40.0, fs)
    t = np.arange(n) / fs
    a_f = 20e-6
    z = a_f * np.exp(1j * th) + 100e-6 * np.exp(-2j * math.pi * 95.0 * t)
    ell = demodulate_1x(z.real, z.imag, th, make_window('hann', n))
    assert ell.forward_radius == pytest.approx(a_f, rel=1e-3)
    assert ell.backward_radius < 1e-3 * a_f


@pytest.mark.parametrize('a,b,alpha', [(3.0, 1.0, 0.0), (3.0, 1.0, 0.7), (2.0, -0.5, 2.5),
                                       (1.0, 1.0, 1.2)])
def test_ellipse_geometry_against_a_drawn_ellipse(a, b, alpha):
    """Drawn ellipse a cos θ + i b sin θ rotated by α: radii (a ± b)/2, axes |a|, |b|, angle α."""
    th = np.linspace(0, 2 * math.pi, 720, endpoint=False)
    zp = a * np.cos(th) + 1j * b * np.sin(th)
    z = zp * np.exp(1j * alpha)
    ell = demodulate_1x(z.real, z.imag, th)
    assert ell.forward_radius == pytest.approx(abs(a + b) / 2, abs=1e-12)
    assert ell.backward_radius == pytest.approx(abs(a - b) / 2, abs=1e-12)
    assert ell.semi_major == pytest.approx(max(abs(a), abs(b)), abs=1e-12)
    assert ell.semi_minor == pytest.approx(min(abs(a), abs(b)), abs=1e-12)
    # Independent truth: direction of the farthest point of the drawn ellipse.
    if abs(abs(a) - abs(b)) > 1e-9:
        far = z[np.argmax(np.abs(z))]
        diff = (ell.inclination_rad - np.angle(far)) % math.pi  # axes are lines: period π
        assert min(diff, math.pi - diff) < 1e-2
        assert 0.0 <= ell.inclination_rad < math.pi
    expected = 'forward' if a * b > 0 else 'backward'
    assert ell.precession == ('line' if abs(a) == abs(b) and a * b < 0 else expected)
    xs, ys = ell.orbit(th)
    np.testing.assert_allclose(xs + 1j * ys, z, atol=1e-12)


def test_line_orbit_has_no_precession():
    """Equal forward and backward radii: a straight line through the centre."""
    assert Ellipse1X(1e-5, 1e-5j).precession == 'line'
    assert Ellipse1X(1e-5, 1e-5j).semi_minor == pytest.approx(0.0, abs=1e-20)


def test_outline_is_closed():
    """The drawing outline starts and ends at the same point."""
    x, y = Ellipse1X(2.0, 0.5j, 1 + 1j).outline(37)
    assert x.size == 37 and x[0] == pytest.approx(x[-1]) and y[0] == pytest.approx(y[-1])


def test_too_little_rotation_gives_nan_not_a_guess():
    """With the rotor (almost) stopped forward and backward cannot be separated."""
    ell = demodulate_1x(np.ones(100), np.zeros(100), np.full(100, 0.3))
    assert math.isnan(ell.forward_radius) and ell.precession == 'line'


@pytest.mark.parametrize('kw,match', [
    ({'x': np.zeros(5), 'y': np.zeros(4), 'phase': np.zeros(5)}, 'equal length'),
    ({'x': np.zeros(0), 'y': np.zeros(0), 'phase': np.zeros(0)}, 'no samples'),
    ({'x': np.array([np.nan, 0.0]), 'y': np.zeros(2), 'phase': np.zeros(2)}, 'NaN'),
    ({'x': np.zeros(2), 'y': np.zeros(2), 'phase': np.array([0.0, np.inf])}, 'NaN'),
    ({'x': np.zeros(2), 'y': np.zeros(2), 'phase': np.zeros(2), 'weights': np.array([1.0, -1])},
     'weights'),
])
def test_demodulation_input_errors(kw, match):
    """Malformed input raises a ValueError that names the problem."""
    with pytest.raises(ValueError, match=match):
        demodulate_1x(**kw)


def test_orbit_stats_against_the_clearance():
    """Radius statistics of a circle partly outside the clearance circle."""
    th = np.linspace(0, 2 * math.pi, 1000, endpoint=False)
    z = 0.1e-3 + 0.15e-3 * np.exp(1j * th)  # radius 0.05 … 0.25 mm
    st = orbit_stats(z.real, z.imag, 0.21e-3)
    assert st.radius_max == pytest.approx(0.25e-3, rel=1e-5)
    assert st.radius_min == pytest.approx(0.05e-3, rel=1e-4)
    assert st.max_over_clearance == pytest.approx(0.25 / 0.21, rel=1e-5)
    assert st.fraction_outside == pytest.approx(np.mean(np.abs(z) >= 0.21e-3))
    with pytest.raises(ValueError, match='clearance'):
        orbit_stats(z.real, z.imag, 0.0)
    with pytest.raises(ValueError, match='NaN or inf'):
        orbit_stats(np.array([np.inf]), np.array([0.0]), 1.0)


@pytest.mark.parametrize('angles_deg', [(45.0, 135.0), (0.0, 90.0), (135.0, 45.0), (30.0, 80.0)])
def test_probe_pkpk_of_an_ellipse_is_its_width_along_each_probe(angles_deg):
    """An ellipse's extent along direction u is 2·sqrt(a² (u·e1)² + b² (u·e2)²)."""
    a, b, incl = 3.0, 1.2, math.radians(25.0)
    th = np.linspace(0.0, 2 * math.pi, 20001)
    x = a * np.cos(th) * math.cos(incl) - b * np.sin(th) * math.sin(incl) + 0.4
    y = a * np.cos(th) * math.sin(incl) + b * np.sin(th) * math.cos(incl) - 0.2
    got = probe_pkpk(x, y, tuple(math.radians(d) for d in angles_deg))
    for g, d in zip(got, angles_deg):
        rel = math.radians(d) - incl
        want = 2.0 * math.hypot(a * math.cos(rel), b * math.sin(rel))
        assert g == pytest.approx(want, rel=1e-6)
