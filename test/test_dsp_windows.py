"""Window functions, window specs and the streaming sliding-window buffer."""

import numpy as np
import pytest

from rotor_monitor.dsp.windows import (frame, make_window, SlidingWindows, WINDOW_NAMES,
                                       WindowSpec)


@pytest.mark.parametrize('name', WINDOW_NAMES)
def test_windows_are_periodic_and_peak_at_the_centre(name):
    """DFT-even windows: symmetric about N/2, maximum at the centre (rect: flat)."""
    w = make_window(name, 64)
    assert w.shape == (64,)
    np.testing.assert_allclose(w[1:], w[1:][::-1], atol=1e-12)
    assert w[32] == pytest.approx(w.max())


@pytest.mark.parametrize('name', WINDOW_NAMES)
@pytest.mark.parametrize('length', [1, 2, 17, 1024, 4096])
def test_windows_equal_scipy_get_window(name, length):
    """The written-out cosine sums are scipy.signal.get_window's periodic windows."""
    from scipy import signal
    ref = signal.get_window('boxcar' if name == 'rect' else name, length, fftbins=True)
    np.testing.assert_allclose(make_window(name, length), ref, rtol=0, atol=2e-15)


def test_detector_start_does_not_import_scipy_signal():
    """scipy.signal (~0.7 s to import) stays out of the analysis path."""
    import subprocess
    import sys
    code = ('import sys; from rotor_monitor.detector.core import DetectorCore; '
            'from rotor_monitor.dsp import WindowAnalyzer; '
            'print("scipy.signal" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out[-1] == 'False'


def test_hann_values():
    """The periodic Hann window is 0.5 − 0.5 cos(2πk/N)."""
    k = np.arange(16)
    np.testing.assert_allclose(make_window('hann', 16), 0.5 - 0.5 * np.cos(2 * np.pi * k / 16),
                               atol=1e-15)


@pytest.mark.parametrize('args,match', [(('kaiser', 8), 'unknown window'),
                                        (('hann', 0), 'length'), (('hann', 2.0), 'length')])
def test_make_window_errors(args, match):
    """Unknown names and bad lengths raise ValueError."""
    with pytest.raises(ValueError, match=match):
        make_window(*args)


@pytest.mark.parametrize('kw,match', [({'length': 8}, 'length'), ({'overlap': 1.0}, 'overlap'),
                                      ({'overlap': -0.1}, 'overlap'),
                                      ({'window': 'gauss'}, 'unknown window')])
def test_window_spec_validation(kw, match):
    """Reject bad window settings with a message naming the setting."""
    with pytest.raises(ValueError, match=match):
        WindowSpec(**kw)


def test_hop():
    """Hop = length × (1 − overlap), at least 1."""
    assert WindowSpec(4096, 0.5).hop == 2048
    assert WindowSpec(4096, 0.75).hop == 1024
    assert WindowSpec(16, 0.99).hop == 1


@pytest.mark.parametrize('overlap', [0.0, 0.5, 0.75])
def test_streaming_equals_offline_framing(overlap):
    """Blocks of random sizes give exactly the windows of frame() on the whole record."""
    rng = np.random.default_rng(2)
    fs = 1000.0
    n = 3000
    t = np.arange(n) / fs
    sig = rng.normal(size=(3, n))
    spec = WindowSpec(256, overlap)
    sw = SlidingWindows(spec, fs)
    out = []
    i = 0
    while i < n:
        m = int(rng.integers(1, 300))
        out += sw.push(t[i:i + m], sig[0, i:i + m], sig[1, i:i + m], sig[2, i:i + m])
        i += m
    ref = frame(sig[0], spec)
    assert len(out) == ref.shape[0]
    for w, r, r_t in zip(out, ref, frame(t, spec)):
        np.testing.assert_array_equal(w.probe_x, r)
        np.testing.assert_array_equal(w.t, r_t)
    assert sw.pending < spec.length


def test_a_gap_restarts_the_windowing():
    """A jump in time discards the buffered samples so that no window spans it."""
    fs = 100.0
    sw = SlidingWindows(WindowSpec(16, 0.0), fs)
    t = np.arange(10) / fs
    assert sw.push(t, t, t, t) == []
    t2 = 1.0 + np.arange(20) / fs
    wins = sw.push(t2, t2, t2, t2)
    assert sw.gaps == 1
    assert len(wins) == 1 and wins[0].t[0] == pytest.approx(1.0)
    back = np.arange(5) / fs  # time going backwards is a gap as well
    sw.push(back, back, back, back)
    assert sw.gaps == 2 and sw.pending == 5


def test_push_rejects_ragged_blocks():
    """Columns of different lengths are an error."""
    sw = SlidingWindows(WindowSpec(16), 100.0)
    with pytest.raises(ValueError, match='equal'):
        sw.push(np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(3))
