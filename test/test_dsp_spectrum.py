"""Full spectrum: sign convention, 0-pk / pk-pk scaling, noise floor, lines, cascade."""

import math

import numpy as np
import pytest

from rotor_monitor.dsp.spectrum import (full_spectrum, FullSpectrumAnalyzer,
                                        FullSpectrumCascade)
from rotor_monitor.dsp.synthetic import whirl_orbit
from rotor_monitor.dsp.windows import WINDOW_NAMES

FS = 10000.0
N = 4096
BIN = FS / N


@pytest.mark.parametrize('window', WINDOW_NAMES)
@pytest.mark.parametrize('sign', [+1, -1])
def test_circle_on_a_bin_has_its_radius_at_plus_or_minus_f(window, sign):
    """A forward (backward) circle of radius A shows one line A at +f (−f), any window."""
    f = sign * 80 * BIN
    a = 37e-6
    _, x, y = whirl_orbit(N, FS, [(a * np.exp(0.3j), f)])
    spec = full_spectrum(x, y, FS, window)
    k = int(np.argmax(spec.amplitude))
    assert spec.freqs_hz[k] == pytest.approx(f)
    assert spec.amplitude[k] == pytest.approx(a, rel=1e-12)
    assert spec.amplitude_pk_pk[k] == pytest.approx(2 * a, rel=1e-12)
    mirror = int(np.argmin(np.abs(spec.freqs_hz + f)))
    assert spec.amplitude[mirror] < 1e-12 * a


def test_two_lines_at_plus_minus_f_ellipse_convention():
    """Lines A at +f and B at −f for z = A e^{iωt} + B e^{−iωt}; A + B is the semi-major axis."""
    f = 61 * BIN
    a, b = 30e-6, 12e-6
    _, x, y = whirl_orbit(N, FS, [(a, f), (b * 1j, -f)])
    spec = full_spectrum(x, y, FS)
    fp, ap = spec.peak(1.0, FS / 2)
    fn, an = spec.peak(-FS / 2, -1.0)
    assert (fp, fn) == (pytest.approx(f), pytest.approx(-f))
    assert (ap, an) == (pytest.approx(a, rel=1e-9), pytest.approx(b, rel=1e-9))
    # Independent truth: the orbit's largest radius is the semi-major axis A + B.
    assert np.hypot(x, y).max() == pytest.approx(a + b, rel=1e-6)
    # pk-pk convention: forward + backward lines = pk-pk major axis of the orbit.
    k_p = int(np.argmin(np.abs(spec.freqs_hz - f)))
    k_n = int(np.argmin(np.abs(spec.freqs_hz + f)))
    assert spec.amplitude_pk_pk[k_p] + spec.amplitude_pk_pk[k_n] == pytest.approx(
        2 * np.hypot(x, y).max(), rel=1e-6)


@pytest.mark.parametrize('offset_bins', [0.0, 0.25, 0.5, -0.37])
def test_off_bin_line_frequency_and_corrected_amplitude(offset_bins):
    """
    Locate a line between bins and measure its height.

    The peak is within 2 % of a bin, the scalloping-corrected amplitude within 0.5 %, and
    line() evaluates the exact phasor.
    """
    f = -(200.0 + offset_bins) * BIN
    a = 10e-6 * np.exp(1.1j)
    _, x, y = whirl_orbit(N, FS, [(a, f), (3e-6, 50.0)])
    an = FullSpectrumAnalyzer(N, FS, 'hann')
    spec = an.compute(x, y)
    fp, amp = an.peak(spec, -FS / 2, -60.0)
    assert fp == pytest.approx(f, abs=0.02 * BIN)
    assert amp == pytest.approx(abs(a), rel=5e-3)
    ph = an.line(x, y, f)
    assert abs(ph - a) < 1e-3 * abs(a)


def test_white_noise_floor_and_psd_normalisation():
    """White noise σ on x and y: mean |line|² = 2σ²Σw²/(Σw)², PSD integrates to 2σ²."""
    rng = np.random.default_rng(4)
    sigma = 1e-6
    an = FullSpectrumAnalyzer(N, FS, 'hann')
    w = an.window
    expected = 2 * sigma ** 2 * np.sum(w ** 2) / np.sum(w) ** 2
    power = []
    integral = []
    for _ in range(20):
        x, y = rng.normal(0, sigma, N), rng.normal(0, sigma, N)
        spec = an.compute(x, y)
        power.append(np.mean(spec.amplitude ** 2))
        integral.append(spec.psd().sum() * spec.bin_hz)
    assert np.mean(power) == pytest.approx(expected, rel=0.03)
    assert np.mean(integral) == pytest.approx(2 * sigma ** 2, rel=0.03)
    assert an.enbw_bins == pytest.approx(1.5, rel=1e-3)  # Hann ENBW


def test_frequency_axis_is_ascending_and_two_sided():
    """Bins run from −fs/2 to just below +fs/2 in steps of fs/N."""
    spec = full_spectrum(np.zeros(N), np.zeros(N), FS)
    f = spec.freqs_hz
    assert f[0] == pytest.approx(-FS / 2) and f[-1] == pytest.approx(FS / 2 - BIN)
    np.testing.assert_allclose(np.diff(f), BIN)


@pytest.mark.parametrize('bad', [np.nan, np.inf, -np.inf])
def test_non_finite_samples_raise(bad):
    """Reject NaN or inf in the orbit with a clear error."""
    x = np.zeros(64)
    x[5] = bad
    with pytest.raises(ValueError, match='NaN or inf'):
        full_spectrum(x, np.zeros(64), FS)


def test_wrong_length_raises():
    """The analyzer is built for one window length."""
    with pytest.raises(ValueError, match='shape'):
        FullSpectrumAnalyzer(64, FS).compute(np.zeros(63), np.zeros(63))


def test_cascade_accumulates_rows_and_keeps_the_newest():
    """The cascade keeps max_rows spectra (oldest dropped), restricted to |f| ≤ max_freq."""
    an = FullSpectrumAnalyzer(256, FS)
    casc = FullSpectrumCascade(max_rows=3, max_freq_hz=1000.0)
    for k in range(5):
        f = (10 + k) * FS / 256
        _, x, y = whirl_orbit(256, FS, [(1e-6 * (k + 1), -f)])
        casc.add(float(k), 50.0 + k, an.compute(x, y))
    assert len(casc) == 3
    np.testing.assert_allclose(casc.stamps_s, [2.0, 3.0, 4.0])
    np.testing.assert_allclose(casc.speeds_hz, [52.0, 53.0, 54.0])
    assert np.abs(casc.freqs_hz).max() <= 1000.0
    amps = casc.amplitudes
    assert amps.shape == (3, casc.freqs_hz.size)
    for row, k in zip(amps, (2, 3, 4)):
        f = -(10 + k) * FS / 256
        assert casc.freqs_hz[np.argmax(row)] == pytest.approx(f)
        assert row.max() == pytest.approx(1e-6 * (k + 1), rel=1e-5)


def test_cascade_rejects_a_different_frequency_axis():
    """Mixing window lengths in one cascade is an error until clear()."""
    casc = FullSpectrumCascade()
    casc.add(0.0, 1.0, full_spectrum(np.zeros(64), np.zeros(64), FS))
    with pytest.raises(ValueError, match='bins differ'):
        casc.add(1.0, 1.0, full_spectrum(np.zeros(128), np.zeros(128), FS))
    casc.clear()
    casc.add(1.0, 1.0, full_spectrum(np.zeros(128), np.zeros(128), FS))
    assert len(casc) == 1


@pytest.mark.parametrize('kw', [{'max_rows': 0}, {'max_rows': 2.5},
                                {'max_freq_hz': -1.0}, {'max_freq_hz': math.nan}])
def test_cascade_validates_its_settings(kw):
    """Bad cascade settings raise ValueError naming the setting."""
    with pytest.raises(ValueError, match=list(kw)[0]):
        FullSpectrumCascade(**kw)
