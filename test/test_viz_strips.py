# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The strip charts' min/max decimation (rotor_monitor.viz.strips), against NumPy.

Truths: NumPy's argmin/argmax of every bucket (ties and NaN included), and the
decimation of the whole stream at once, which batches of any block sizes must reproduce.
"""

import math

import numpy as np
import pytest

from rotor_monitor.viz import columns
from rotor_monitor.viz.columns import ColumnQueue
from rotor_monitor.viz.panels.trends import TrendPanel
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.strips import COMPACT_ROWS, extreme_rows, min_max_decimate


def numpy_rows(v: np.ndarray, per: int) -> np.ndarray:
    """Rows of each full bucket's first minimum and maximum per column, NumPy's way."""
    out = []
    for s in range(0, (len(v) // per) * per, per):
        blk = v[s:s + per]
        idx = {s + int(np.argmin(blk[:, c])) for c in range(v.shape[1])}
        idx |= {s + int(np.argmax(blk[:, c])) for c in range(v.shape[1])}
        out.extend(sorted(idx))
    return np.array(out, dtype=np.int64)


@pytest.mark.parametrize('per', [3, 7, 21, 64])
@pytest.mark.parametrize('series', [1, 2, 3])
def test_extreme_rows_are_numpys_argmin_and_argmax(per: int, series: int) -> None:
    """Ties (small integers), NaN and the short tail: the rows NumPy's reductions pick."""
    rng = np.random.default_rng(per * 10 + series)
    v = rng.integers(-3, 4, size=(50 * per + per // 2, series)).astype(float)
    v[rng.random(v.shape) < 0.01] = math.nan
    np.testing.assert_array_equal(extreme_rows(v.T, per), numpy_rows(v, per))


def test_extreme_rows_of_too_few_samples_are_none() -> None:
    """Less than one bucket (or no bucket size): no rows, and no error."""
    assert extreme_rows(np.ones((2, 5)), 8).size == 0
    assert extreme_rows(np.ones((2, 5)), 0).size == 0


@pytest.mark.parametrize('keyphasor', ['once per turn', 'at even samples', 'at odd samples'])
def test_probe_batches_send_what_the_whole_stream_gives(monkeypatch, keyphasor: str) -> None:
    """
    Blocks of any size, over several batches: the rows of one decimation of the stream.

    A phase that wraps at every other sample (even or odd) puts wraps on the batches'
    joins too.
    """
    rng = np.random.default_rng(7)
    fs = 10000.0
    n = 3 * COMPACT_ROWS + 1234
    t = 1.7e9 + np.arange(n) / fs
    x = 1e-4 * np.sin(2 * math.pi * 41.0 * t) + 1e-6 * rng.normal(size=n)
    y = 1e-4 * np.cos(2 * math.pi * 41.0 * t) + 1e-6 * rng.normal(size=n)
    phase = np.mod(2 * math.pi * 41.0 * (t - t[0]) + 1.0, 2 * math.pi)
    if keyphasor != 'once per turn':
        phase = np.where(np.arange(n) % 2 == (keyphasor == 'at even samples'), 6.0, 0.0)
    panel = TrendPanel(VizSettings(mode='off', trace_stride=5))
    queue = ColumnQueue()
    cuts = np.sort(rng.choice(np.arange(1, n), size=60, replace=False))
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, n]):
        # Copies, as the logger hands them over; the caller's arrays stay untouched.
        panel.block(queue, t[a:b].copy(), x[a:b].copy(), y[a:b].copy(), phase[a:b].copy())
    panel.send(queue)
    sent = {}  # what the flush hands to the SDK: entity -> (stamps [ns], values)

    def send_scalars(rec, path, indexes, values):
        sent[path] = (indexes[0][2], values)

    monkeypatch.setattr(columns.sdk, 'send_scalars', send_scalars)
    queue.flush(None, columns.StampTimeline())
    got_t, got_v = sent['traces/probes']
    bucket = panel._bucket(t, panel.trace_bucket_s)
    want_t, want_v = min_max_decimate(t, np.column_stack([x, y]), bucket)
    assert 0.05 * n < len(want_t) < 0.2 * n  # it decimates
    np.testing.assert_array_equal(got_t, np.round(want_t * 1e9).astype(np.int64))
    np.testing.assert_array_equal(got_v, want_v * 1e6)
    # A keyphasor mark at every wrap of the phase, also where a block or a batch joins.
    wraps = np.flatnonzero(np.diff(phase) < -math.pi) + 1
    np.testing.assert_array_equal(sent['traces/keyphasor'][0],
                                  np.round(t[wraps] * 1e9).astype(np.int64))
    np.testing.assert_array_equal(sent['traces/keyphasor'][1], x[wraps] * 1e6)
    assert len(wraps) == pytest.approx(41.0 * n / fs if keyphasor == 'once per turn'
                                       else n / 2, abs=1)


def test_keyphasor_marks_every_wrap_across_flushes(monkeypatch) -> None:
    """Flushes (sends of everything held) at random blocks lose no wrap at their joins."""
    rng = np.random.default_rng(11)
    n = 80_001
    t = np.arange(n) / 10000.0
    x = np.sin(t)
    phase = np.where(np.arange(n) % 2 == 1, 6.0, 0.0)  # a wrap at every even sample
    panel = TrendPanel(VizSettings(mode='off', trace_stride=5))
    queue = ColumnQueue()
    cuts = np.sort(rng.choice(np.arange(1, n), size=40, replace=False))
    for k, (a, b) in enumerate(zip(np.r_[0, cuts], np.r_[cuts, n])):
        panel.block(queue, t[a:b].copy(), x[a:b].copy(), x[a:b].copy(), phase[a:b].copy())
        if k % 3 == 2:
            panel.send(queue)  # what a flush does
    panel.send(queue)
    sent = {}

    def send_scalars(rec, path, indexes, values):
        sent[path] = indexes[0][2]

    monkeypatch.setattr(columns.sdk, 'send_scalars', send_scalars)
    queue.flush(None, columns.StampTimeline())
    wraps = np.flatnonzero(np.diff(phase) < -math.pi) + 1
    np.testing.assert_array_equal(sent['traces/keyphasor'], np.round(t[wraps] * 1e9))


def test_kinematics_batches_send_what_the_whole_stream_gives(monkeypatch) -> None:
    """The windows' new V_rel samples over several batches; stick marks only where sticking."""
    from rotor_monitor.viz.view import WindowView

    fs, hop = 10000.0, 2048
    n = 2 * COMPACT_ROWS + 999
    t = np.arange(n) / fs
    vrel = np.sin(2 * math.pi * 3.0 * t) + 0.01 * np.random.default_rng(2).normal(size=n)
    stick = np.abs(vrel) < 0.05
    panel = TrendPanel(VizSettings(mode='off', trace_stride=5))
    queue = ColumnQueue()
    for a in range(0, n, hop):
        b = min(n, a + hop)
        view = WindowView(stamp=t[b - 1], orbit_x=np.zeros(1), orbit_y=np.zeros(1),
                          freqs_hz=np.zeros(1), amp_m=np.zeros(1), t_kin=t[a:b],
                          vrel_m_s=vrel[a:b], sticking=stick[a:b])
        panel.window(queue, view, None)
    panel.send(queue)
    sent = {}

    def send_scalars(rec, path, indexes, values):
        sent[path] = (indexes[0][2], values)

    monkeypatch.setattr(columns.sdk, 'send_scalars', send_scalars)
    queue.flush(None, columns.StampTimeline())
    want_t, want_v = min_max_decimate(t, vrel, panel._bucket(t, panel.kin_bucket_s))
    assert len(want_t) < 0.1 * n
    np.testing.assert_array_equal(sent['kinematics/vrel'][0], np.round(want_t * 1e9))
    np.testing.assert_array_equal(sent['kinematics/vrel'][1], want_v)
    marks = np.round(sent['kinematics/sticking'][0] * 1e-9 * fs).astype(int)
    assert stick[marks].all() and 0.01 * stick.sum() < len(marks) < 0.2 * stick.sum()
