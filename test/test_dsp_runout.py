"""Slow-roll runout capture and compensation, and the nanosecond time base."""

import math

import numpy as np
import pytest

from rotor_monitor.dsp import AnalyzerConfig, WindowAnalyzer, WindowSpec
from rotor_monitor.dsp.runout import SlowRollCompensator
from rotor_monitor.dsp.timebase import (check_uniform, NS_ROUNDING_S, offsets_from_ns,
                                        stamp_deviation_samples)

N = 1024


def slow_roll(n_windows, speed_hz=2.0, fs=1000.0, noise=0.0, seed=0):
    """Windows of a keyphasor at speed_hz with a known runout on each probe [m]."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_windows * N) / fs
    th = np.mod(2 * np.pi * speed_hz * t + 0.3, 2 * np.pi)
    px = 3e-6 * np.cos(th + 0.5) + 1e-6 * np.cos(2 * th - 1.0) + 50e-6
    py = 2e-6 * np.cos(th - 2.0) + 0.5e-6 * np.cos(3 * th + 0.2) - 20e-6
    px = px + rng.normal(0, noise, px.size)
    py = py + rng.normal(0, noise, py.size)
    return [(px[i * N:(i + 1) * N], py[i * N:(i + 1) * N], th[i * N:(i + 1) * N])
            for i in range(n_windows)]


def test_capture_recovers_the_waveform_per_probe():
    """The fitted phasors equal the injected runout; the mean (static position) is kept."""
    comp = SlowRollCompensator((1.0, 3.0), harmonics=3, revolutions=4.0)
    wins = slow_roll(3)
    assert not comp.capture(*wins[0], speed_hz=10.0)  # outside the band: ignored
    assert comp.revolutions == 0.0
    for w in wins:
        assert comp.capture(*w, speed_hz=2.0)
    # turns swept inside the windows: N − 1 steps each
    assert comp.active and comp.revolutions == pytest.approx(3 * (N - 1) / 1000.0 * 2.0,
                                                             rel=1e-9)
    (x1, y1), (x2, y2), (x3, y3) = comp.vector_m
    assert x1 == pytest.approx(3e-6 * np.exp(0.5j), abs=1e-12)
    assert x2 == pytest.approx(1e-6 * np.exp(-1.0j), abs=1e-12)
    assert y1 == pytest.approx(2e-6 * np.exp(-2.0j), abs=1e-12)
    assert y3 == pytest.approx(0.5e-6 * np.exp(0.2j), abs=1e-12)
    assert abs(x3) < 1e-12 and abs(y2) < 1e-12
    assert comp.status().offset_m == pytest.approx((50e-6, -20e-6), abs=1e-12)
    px, py, th = wins[0]
    cx, cy = comp.apply(px, py, th)
    np.testing.assert_allclose(cx, 50e-6, atol=1e-12)  # only the harmonics removed
    np.testing.assert_allclose(cy, -20e-6, atol=1e-12)


def test_too_few_revolutions_keep_it_inactive():
    """Until the required turns are in, nothing is subtracted."""
    comp = SlowRollCompensator((1.0, 3.0), harmonics=2, revolutions=50.0)
    px, py, th = slow_roll(1)[0]
    comp.capture(px, py, th, 2.0)
    assert not comp.active and comp.status().source == 'capturing'
    assert comp.apply(px, py, th)[0] is px


def test_save_load_and_vector_round_trip(tmp_path):
    """A captured vector survives save/load; an existing file is never overwritten."""
    comp = SlowRollCompensator((1.0, 3.0), harmonics=3, revolutions=2.0)
    for w in slow_roll(2, noise=1e-7):
        comp.capture(*w, speed_hz=2.0)
    path = str(tmp_path / 'runout.json')
    comp.save(path)
    with pytest.raises(ValueError, match='not overwriting'):
        comp.save(path)
    back = SlowRollCompensator.load(path)
    assert back.active and back.status().source == 'loaded'
    px, py, th = slow_roll(1, seed=4)[0]
    np.testing.assert_allclose(back.apply(px, py, th)[0], comp.apply(px, py, th)[0],
                               atol=1e-15)
    bad = tmp_path / 'bad.json'
    bad.write_text('{"vector_m": [[1, 2]]}')
    with pytest.raises(ValueError, match='cannot read the runout vector'):
        SlowRollCompensator.load(str(bad))
    direct = SlowRollCompensator.from_vector([(3e-6 * np.exp(0.5j), 0j)])
    rx, ry = direct.waveform(np.array([0.0, math.pi]))
    np.testing.assert_allclose(rx, 3e-6 * np.cos(np.array([0.5, math.pi + 0.5])), atol=1e-18)
    np.testing.assert_allclose(ry, 0.0, atol=1e-18)


@pytest.mark.parametrize('kw', [{'speed_band_hz': (3.0, 1.0)}, {'harmonics': 0},
                                {'revolutions': 0.0}])
def test_bad_settings_are_errors(kw):
    with pytest.raises(ValueError, match='slow-roll|runout'):
        SlowRollCompensator(**kw)


def test_analyzer_captures_in_its_slow_roll_band():
    """The analyzer captures slow-roll windows itself and reports the vector."""
    cfg = AnalyzerConfig(sample_rate_hz=1000.0, window=WindowSpec(N, 0.5),
                         slow_roll_min_hz=1.0, slow_roll_max_hz=3.0, runout_harmonics=3,
                         slow_roll_revolutions=4.0)
    an = WindowAnalyzer(cfg)
    states = [an.analyze(None, *w).runout for w in slow_roll(3)]
    assert [s.capturing for s in states] == [True, True, True]
    assert [s.active for s in states] == [False, True, True]
    assert abs(states[-1].vector_m[0][0] - 3e-6 * np.exp(0.5j)) < 1e-12


def test_nanosecond_time_base_helpers():
    """Offsets from epoch ns stamps are exact; the deviation of a stamp is exact at 1e7 Hz."""
    t0 = 1_750_000_000_000_000_000
    stamps = t0 + 100 * np.arange(1000, dtype=np.int64)
    off = offsets_from_ns(stamps)
    assert check_uniform(off, 1e7, 0.01, NS_ROUNDING_S) is None
    assert 'not uniform' in check_uniform(np.r_[off[:10], off[11:]], 1e7, 0.01)
    last = 999 * 1e-7
    assert stamp_deviation_samples(t0, last, t0 + 100_000, 1e7) == pytest.approx(0.0,
                                                                                 abs=1e-9)
    assert stamp_deviation_samples(t0, last, t0 + 100_300, 1e7) == pytest.approx(3.0,
                                                                                 abs=1e-9)
    assert stamp_deviation_samples(t0, last, t0 + 99_900, 1e7) == pytest.approx(-1.0,
                                                                                abs=1e-9)
    # Float64 epoch seconds cannot do this: their resolution is 2.4e-7 s.
    assert (t0 * 1e-9 + 1e-7) - t0 * 1e-9 != pytest.approx(1e-7, rel=0.01)
