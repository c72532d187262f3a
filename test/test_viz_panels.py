# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The monitoring screen of rotor_monitor.viz (issue 12), read back from recordings.

ROS-free; runs with rerun-sdk 0.23.1 and 0.46 (scripts/test).  Truths: the probe geometry
(d = x cos a + y sin a), brute-force bucket extremes, and the values the test logged.
"""

import io
import math
from pathlib import Path
from typing import Dict

import numpy as np
import pytest

rr = pytest.importorskip('rerun')

from rotor_monitor.viz import (FrictionView, probe_1x, RerunLogger,  # noqa: E402
                               RPM_TIMELINE, TIMELINE, VizSettings, WindowView)
from rotor_monitor.viz.strips import min_max_decimate  # noqa: E402
from support.recordings import rows  # noqa: E402, I100, I201 - the tests' helpers

EPOCH = 1.7e9


# ---------------------------------------------------------------------------- reading back

def timelines_of(path: Path, entity: str) -> set:
    """Return the timelines that hold data of ``entity`` (None: the SDK cannot tell)."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        return None
    names = set()
    for ch in RrdReader(str(path)).stream():
        if ch.entity_path == entity and not ch.is_static:
            names |= set(ch.timeline_names)
    return names


def view(stamp: float, level: str = 'WARN', regime: str = 'stick_slip', rpm: float = 2400.0,
         reason: str = '', fwd: complex = 300e-6, bwd: complex = 50e-6j,
         ratio: float = 1.3) -> WindowView:
    """Build a window with a known orbit (1X ellipse), spectrum and status."""
    n = 512
    t = stamp - (n - 1 - np.arange(n)) / 1e4
    th = 2 * math.pi * rpm / 60.0 * t
    z = fwd * np.exp(1j * th) + bwd * np.exp(-1j * th)
    f = np.linspace(-600.0, 600.0, 241)
    amp = 1e-7 + 300e-6 * np.exp(-((f - rpm / 60.0) / 3.0) ** 2)
    return WindowView(
        stamp=stamp, orbit_x=z.real, orbit_y=z.imag, freqs_hz=f, amp_m=amp, regime=regime,
        level=level, fwd_1x=fwd, bwd_1x=bwd, speed_rpm=rpm, critical_rpm=771.0,
        reason=reason or regime, omega_ratio=rpm / 771.0, rolling_possible=True,
        disagreement=False, max_over_clearance=ratio, probe_pkpk_m=(6e-4, 5e-4),
        backward_line=(-180.0, 120e-6), forward_line=(rpm / 60.0, 310e-6))


# ---------------------------------------------------------------------------- geometry

@pytest.mark.parametrize('angle_deg', [45.0, 135.0, 0.0, 90.0, 200.0, 321.0])
def test_probe_1x_matches_the_projected_orbit(angle_deg: float) -> None:
    """A probe at angle a reads x cos a + y sin a: amplitude and lag of its 1X cosine."""
    rng = np.random.default_rng(int(angle_deg))
    fwd = complex(*rng.normal(size=2)) * 1e-4
    bwd = complex(*rng.normal(size=2)) * 4e-5
    a = math.radians(angle_deg)
    th = np.linspace(0.0, 2 * math.pi, 360 * 40, endpoint=False)
    z = fwd * np.exp(1j * th) + bwd * np.exp(-1j * th)
    d = z.real * math.cos(a) + z.imag * math.sin(a)
    amp, lag = probe_1x(fwd, bwd, a)
    assert amp == pytest.approx(np.max(np.abs(d)), rel=1e-6)
    peak_deg = math.degrees(th[int(np.argmax(d))])
    assert (lag - peak_deg + 180.0) % 360.0 - 180.0 == pytest.approx(0.0, abs=0.02)


def test_min_max_decimation_keeps_every_bucket_extreme() -> None:
    """Each bucket's minimum and maximum survive (both columns), in time order."""
    rng = np.random.default_rng(3)
    t = np.arange(10_003) / 1e4
    v = np.column_stack([rng.normal(size=t.size), np.sin(40 * t) + rng.normal(size=t.size)])
    td, vd = min_max_decimate(t, v, 12 / 1e4)
    assert np.all(np.diff(td) > 0)
    assert len(td) < 0.4 * len(t)
    kept = set(np.round(td * 1e4).astype(int))
    for k in range(0, (t.size // 12) * 12, 12):
        for c in range(2):
            blk = v[k:k + 12, c]
            assert k + int(np.argmin(blk)) in kept and k + int(np.argmax(blk)) in kept
    assert {t.size - 1, t.size - 2, t.size - 3} <= kept  # the short tail is kept whole


def test_change_filter_logs_visible_moves_texts_and_after_a_reset() -> None:
    """A view entity is logged again once it moved a tenth of a pixel or its text changed."""
    from rotor_monitor.viz.changes import ChangeFilter, tolerance

    tol = tolerance(1600.0)  # a panel 1600 units wide on the 1600-px screen: 0.1 unit
    assert tol == pytest.approx(0.1)
    f = ChangeFilter()
    pts = np.array([[0.0, 1.0], [2.0, 3.0]])
    assert f.changed('a', pts, tol, ['x'])
    assert not f.changed('a', pts + 0.09, tol, ['x'])  # less than 0.1 px from the logged
    assert not f.changed('a', pts - 0.09, tol, ['x'])  # still measured against the logged
    assert f.changed('a', pts + 0.1, tol, ['x'])
    assert f.changed('a', pts + 0.1, tol, ['y'])  # the text changed
    assert f.changed('a', pts[:1] + 0.1, tol, ['y'])  # fewer points
    assert f.changed('a', np.full((1, 2), np.nan), tol, ['y'])  # NaN is a change
    assert f.changed('b', pts, tol)  # entities are independent
    f.reset()
    assert f.changed('b', pts, tol)  # a new file: everything is logged again


def record_steady_then_moved(path: Path) -> Path:
    """Record four identical windows (0.2 s apart), then one whose 1X is 10 % larger."""
    lg = RerunLogger('save', path=str(path), view_rate_hz=0.0, clearance_m=2e-4)
    for k in range(4):
        lg.log_window(view(EPOCH + 0.2 * (k + 1)))
    lg.log_window(view(EPOCH + 1.0, fwd=330e-6))
    lg.close()
    return path


def test_steady_views_are_logged_once_and_moves_again(tmp_path: Path) -> None:
    """Identical windows log the 1X ellipse, stems and lines once; a moved 1X again."""
    path = record_steady_then_moved(tmp_path / 'steady.rrd')
    stamps = [round(t / 1e9 - EPOCH, 3) for t, _ in rows(path, '/orbit/ellipse_1x', '')]
    assert stamps == [0.2, 1.0]
    assert len(rows(path, '/orbit/unfiltered', '')) == 5  # the trace: every view
    assert len(rows(path, '/spectrum/line_labels', 'labels')) == 1  # the same lines
    # The mean of a 2.05-revolution window follows the 1X: at rest, then moved with it.
    assert [round(t / 1e9 - EPOCH, 3) for t, _ in rows(path, '/shaft/position', 'positions')] \
        == [0.2, 1.0]


def test_steady_bode_and_polar_are_logged_once_and_moves_again(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """At a steady speed and 1X the Bode and polar entities are logged once; a moved 1X again."""
    from rotor_monitor.viz.panels import machinery
    monkeypatch.setattr(machinery, 'PLOT_PERIOD_S', 0.0)  # every window may log them
    path = record_steady_then_moved(tmp_path / 'bode.rrd')
    # The amplitude grew, the phase lag did not: its points stay put.
    for entity, component, want in (('/bode/amplitude', '', [0.2, 1.0]),
                                    ('/bode/phase', '', [0.2]),
                                    ('/polar/curves', '', [0.2, 1.0]),
                                    ('/polar/now', '', [0.2, 1.0]),
                                    ('/polar/readings', 'labels', [0.2, 1.0])):
        stamps = [round(t / 1e9 - EPOCH, 3) for t, _ in rows(path, entity, component)]
        assert stamps == want, (entity, stamps)


@pytest.mark.parametrize('archetype, fields', [
    ('LineStrips2D', {'strips': 'list'}), ('LineStrips2D', {'strips': 'stack'}),
    ('LineStrips2D', {'strips': 'one'}), ('LineStrips2D', {'strips': 'one_pairs'}),
    ('Points2D', {'positions': 'points', 'labels': 'texts'}),
    ('Points2D', {'positions': 'points', 'colors': 'rgb'}),
    ('Points2D', {'positions': 'none'}),
    ('EncodedImage', {'blob': 'bytes', 'media_type': 'jpeg'}),
])
def test_field_encoder_builds_the_sdks_own_arrays(archetype: str, fields: Dict) -> None:
    """The vectorised Arrow arrays equal the SDK's for the same data (its own conversion)."""
    from rotor_monitor.viz import sdk

    rng = np.random.default_rng(7)
    make = {
        'list': lambda: [rng.normal(size=(n, 2)) * 1e3 for n in (1, 7, 300, 2)],
        'stack': lambda: rng.normal(size=(410, 2, 2)),
        'one': lambda: [rng.normal(size=(1024, 2)) * 1e3],  # an orbit: the one-strip path
        'one_pairs': lambda: [[tuple(p) for p in rng.normal(size=(240, 2))]],  # a trail
        'points': lambda: rng.normal(size=(5, 2)),
        'none': lambda: np.zeros((0, 2)),
        'texts': lambda: ['-180.0 Hz: 240 µm pk-pk', '', 'Ω_c 771 rpm', 'x', 'y'],
        'rgb': lambda: rng.integers(0, 256, size=(5, 3)).astype(np.uint8),
        'bytes': lambda: bytes(rng.integers(0, 256, size=999).astype(np.uint8)),
        'jpeg': lambda: 'image/jpeg',
    }
    data = {f: make[kind]() for f, kind in fields.items()}
    enc = sdk.FieldEncoder(archetype, tuple(sorted(data)))
    assert enc.ok, 'the fast path is off for this SDK: every view would take the slow one'
    mine = enc._arrays(data)
    theirs = {b.component_descriptor(): b.as_arrow_array() for b in
              getattr(rr, archetype).from_fields(**data).as_component_batches()}
    for desc, arr in mine.items():
        assert theirs[desc].equals(arr), desc


@pytest.mark.parametrize('width', [1, 3])
def test_scalar_sender_builds_the_sdks_own_columns(width: int) -> None:
    """The series' columns and time columns equal the SDK's send_columns arguments."""
    from rotor_monitor.viz import sdk

    rng = np.random.default_rng(width)
    values = rng.normal(size=(17, width)) * 1e4
    values = values[:, 0] if width == 1 else values
    sender = sdk.ScalarSender()
    assert sender.ok, 'the fast path is off for this SDK: every flush would take the slow one'
    mine = sender._columns(values)
    for col in rr.Scalars.columns(scalars=values):
        assert col.as_arrow_array().equals(mine[col.component_descriptor()])
    ns = np.sort(rng.integers(0, 2 ** 62, size=17))
    for kind, dtype in sdk.TIME_KINDS.items():
        import pyarrow as pa
        theirs = rr.TimeColumn('stamp', **{kind: ns.astype(dtype)}).as_arrow_array()
        assert theirs.equals(pa.array(ns, type=sender._time_types[kind]))


def recording_contents(path: Path) -> Dict:
    """Return every column of a recording: {(entity, column): [(stamp ns or None, value)]}."""
    out: Dict = {}
    try:
        from rerun.chunk import RrdReader
    except ImportError:  # rerun-sdk 0.23: the dataframe API
        import warnings
        rec = rr.dataframe.load_recording(str(path))
        # One entity at a time: a view of them all at once takes minutes in 0.23.
        for ent in sorted({c.entity_path for c in rec.schema().component_columns()}):
            with warnings.catch_warnings():
                warnings.simplefilter('ignore')
                tbl = rec.view(index=TIMELINE, contents=ent).select().read_all()
            t = tbl.column(TIMELINE).to_numpy().astype('int64')
            for name in tbl.schema.names:
                if ':' in name:
                    out[name] = [(int(ti), v) for ti, v in
                                 zip(t, tbl.column(name).to_pylist())]
        return out
    for ch in RrdReader(str(path)).stream():
        if str(ch.entity_path).startswith('/__'):
            continue  # the recording's properties (its start time: the wall clock)
        rb = ch.to_record_batch()
        t = ([None] * rb.num_rows if ch.is_static or TIMELINE not in ch.timeline_names
             else rb.column(TIMELINE).to_numpy().astype('int64').tolist())
        for name in rb.schema.names:
            if ':' in name:
                out.setdefault((ch.entity_path, name), []).extend(
                    (ti, v) for ti, v in zip(t, rb.column(name).to_pylist()) if v is not None)
    return {k: sorted(v, key=lambda r: (r[0] is not None, r[0] or 0, repr(r[1])))
            for k, v in out.items()}


def test_a_recording_through_the_encoders_reads_back_as_through_the_sdk(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every view, series and image logged by the fast paths equals the SDK's own path."""
    from rotor_monitor.viz import sdk

    def record(path: Path) -> Dict:
        lg = RerunLogger(settings=VizSettings(mode='save', path=str(path), clearance_m=2e-4,
                                              view_rate_hz=0.0, recording_id='same'))
        for k, rpm in enumerate(np.linspace(900.0, 2700.0, 9)):
            lg.machinery._last_log = -math.inf  # every window's Bode and polar plots
            stamp = EPOCH + 0.2 * (k + 1)
            t = stamp - np.arange(2048)[::-1] / 1e4
            lg.log_block(t, 1e-4 * np.sin(50 * t), 1e-4 * np.cos(50 * t),
                         np.mod(2 * math.pi * rpm / 60.0 * t, 2 * math.pi))
            lg.log_window(view(stamp, rpm=float(rpm), fwd=(300 - 20 * k) * 1e-6))
        lg.close()
        return recording_contents(path)

    fast = record(tmp_path / 'fast.rrd')
    assert sdk._ENCODERS and all(e.ok for e in sdk._ENCODERS.values()) and sdk._SENDER[0].ok
    monkeypatch.setattr(sdk, '_ENCODERS', {})
    monkeypatch.setattr(sdk, '_SENDER', [])
    monkeypatch.setattr(sdk.FieldEncoder, 'log', lambda self, rec, path, fields: False)
    monkeypatch.setattr(sdk.ScalarSender, '_learn', lambda self: None)  # ok stays False
    slow = record(tmp_path / 'slow.rrd')
    assert not sdk._SENDER[0].ok
    assert set(fast) == set(slow)
    for key in ('/orbit/unfiltered', '/shaft/trail', '/cascade/image', '/spectrum/stems',
                '/traces/probes', '/bode/amplitude'):
        assert any(key in str(k) for k in fast), f'{key} was not recorded'
    for key in fast:
        assert fast[key] == slow[key], key


# ---------------------------------------------------------------------------- recordings

def test_status_level_series_and_one_event_per_level_change(tmp_path: Path) -> None:
    """OK → WARN → ERROR: three level points series, one event line per change."""
    path = tmp_path / 'status.rrd'
    lg = RerunLogger('save', path=str(path), view_rate_hz=0.0)
    seq = [('OK', 'no_contact'), ('WARN', 'stick_slip'), ('WARN', 'pure_rolling'),
           ('ERROR', 'pure_rolling'), ('ERROR', 'pure_rolling')]
    for k, (level, regime) in enumerate(seq):
        stamp = EPOCH + 0.2 * (k + 1)
        lg.log_window(view(stamp, level, regime, reason=f'why {k}'))
        if k in (1, 2):  # the detector reports regime changes itself, same stamp
            lg.log_event(stamp, f'{level}: detector says {regime}', level)
    lg.log_event(EPOCH + 2.0, 'probe stream stale: no block for 2.1 s', 'STALE')
    lg.close()
    got = {lv: rows(path, f'/status/level/{lv}', 'scalars') for lv in
           ('OK', 'WARN', 'ERROR', 'STALE')}
    assert [v for _, v in got['OK']] == [[0.0]]
    assert [v for _, v in got['WARN']] == [[1.0], [1.0]]
    assert [v for _, v in got['ERROR']] == [[2.0], [2.0]]
    assert [v for _, v in got['STALE']] == [[3.0]]
    texts = [v[0] if isinstance(v, list) else v for _, v in rows(path, '/events', 'text')]
    # START -> OK, OK -> WARN (merged with the detector's line), the regime change at
    # the same level (the detector's line), WARN -> ERROR (the window's reason), STALE.
    assert texts == ['START -> OK: why 0', 'OK -> WARN: detector says stick_slip',
                     'WARN: detector says pure_rolling', 'WARN -> ERROR: why 3',
                     'ERROR -> STALE: probe stream stale: no block for 2.1 s']


def test_standard_plots_setpoints_and_rpm_rows_are_recorded(tmp_path: Path) -> None:
    """Bode, polar, setpoints, per-probe trends, rpm timeline, cascade rows in rpm."""
    path = tmp_path / 'plots.rrd'
    s = VizSettings(mode='save', path=str(path), clearance_m=0.21e-3, view_rate_hz=0.0,
                    alert_ratio=0.7, danger_ratio=1.1, cascade_rows=16)
    lg = RerunLogger(settings=s)
    speeds = np.linspace(600.0, 3000.0, 12)
    for k, rpm in enumerate(speeds):
        lg.machinery._last_log = -math.inf  # every window's plots, not once a second
        lg.log_window(view(EPOCH + 0.2 * (k + 1), rpm=float(rpm)))
    lg.close()
    # Orbit size / clearance with the Alert and Danger setpoints, every window.
    trend = rows(path, '/clearance/trend', 'scalars')
    assert [v for _, v in trend] == [[1.3, 0.7, 1.1]] * 12
    # Direct pk-pk per probe as given; 1X per probe from the ellipse, pk-pk = 2 × 0-pk.
    amp = rows(path, '/probes/amplitude', 'scalars')[0][1]
    assert amp[:2] == [pytest.approx(600.0), pytest.approx(500.0)]
    for i, angle in enumerate((math.pi / 4, 3 * math.pi / 4)):
        assert amp[2 + i] == pytest.approx(2e6 * probe_1x(300e-6, 50e-6j, angle)[0])
    for ent in ('/bode/amplitude', '/bode/phase', '/polar/curves', '/polar/now',
                '/shaft/position', '/spectrum/stems'):
        assert rows(path, ent, '') or rows(path, ent, 'positions'), f'{ent} is empty'
    # The window-corrected lines are the labels, in pk-pk (2 × the 0-pk amplitude).
    labels = rows(path, '/spectrum/line_labels', 'labels')[-1][1]
    assert labels == ['-180.0 Hz: 240 µm pk-pk', '+50.0 Hz: 620 µm pk-pk']
    # Cascade rows are labelled with the speeds of their windows, newest at the bottom.
    row_labels = rows(path, '/cascade/rows', 'labels')[-1][1]
    assert row_labels[0] == '3000 rpm'
    assert all(lab.endswith(' rpm') and float(lab.split()[0]) in np.round(speeds)
               for lab in row_labels)
    # The image has one pixel row per spectrum (the viewer stretches it), the labels
    # sit on the stretched rows.
    from PIL import Image
    blob = rows(path, '/cascade/image', 'blob')[-1][1]
    jpeg = Image.open(io.BytesIO(bytes(np.asarray(blob, dtype=np.uint8).ravel())))
    assert lg.cascade.stretch > 1 and jpeg.size == (lg.cascade._freqs.size, s.cascade_rows)
    label_y = [p[1] for p in rows(path, '/cascade/rows', 'positions')[-1][1]]
    assert 0.0 < min(label_y) and max(label_y) < s.cascade_rows * lg.cascade.stretch
    # The per-window trends are on the rpm timeline as well (where the SDK can tell).
    tl = timelines_of(path, '/margin/ratio')
    if tl is not None:
        assert {TIMELINE, RPM_TIMELINE} <= tl


def test_friction_estimate_and_margin_series(tmp_path: Path) -> None:
    """μ with its interval, the estimate's Ω/Ω_c and Ω_c read back as logged."""
    path = tmp_path / 'friction.rrd'
    lg = RerunLogger('save', path=str(path), view_rate_hz=0.0)
    lg.log_window(view(EPOCH + 0.2))   # no estimate yet: nothing logged for it
    fr = [FrictionView(mu=0.25 + 0.01 * k, mu_lo=0.24, mu_hi=0.27 + k * 0.001, typed_mu=0.5,
                       speed_ratio=1.5 - 0.1 * k, speed_ratio_lo=1.4, speed_ratio_hi=1.6,
                       omega_c_rpm=430.0, omega_c_lo_rpm=414.0,
                       omega_c_hi_rpm=math.inf if k == 2 else 443.0,
                       rpm_to_omega_c=-215.0 + k) for k in range(3)]
    for k, f in enumerate(fr):
        v = view(EPOCH + 0.4 + 0.2 * k)
        v.friction = f
        lg.log_window(v)
    lg.close()
    mu = rows(path, '/friction/mu', 'scalars')
    assert [v for _, v in mu] == [[pytest.approx(f.mu), 0.24, pytest.approx(f.mu_hi), 0.5]
                                  for f in fr]
    margin = rows(path, '/margin/estimate', 'scalars')
    assert [v for _, v in margin] == [[pytest.approx(f.speed_ratio), 1.4, 1.6] for f in fr]
    oc = rows(path, '/speed/critical_estimate', 'scalars')
    assert [v[:2] for _, v in oc] == [[430.0, 414.0]] * 3
    assert [v[3] for _, v in oc] == [f.rpm_to_omega_c for f in fr]
    # Ω_c = inf (no dry whip at any speed) is no point: NaN, never a huge number.
    assert oc[1][1][2] == 443.0 and (oc[2][1][2] is None or math.isnan(oc[2][1][2]))


def test_zero_to_peak_convention_halves_the_displays(tmp_path: Path) -> None:
    """amplitude='0-pk' labels the lines with their whirl-circle radius."""
    path = tmp_path / 'zpk.rrd'
    lg = RerunLogger('save', path=str(path), view_rate_hz=0.0, amplitude='0-pk')
    lg.log_window(view(EPOCH + 1.0))
    lg.close()
    assert rows(path, '/spectrum/line_labels', 'labels')[-1][1] == [
        '-180.0 Hz: 120 µm 0-pk', '+40.0 Hz: 310 µm 0-pk']


@pytest.mark.parametrize('kwargs, name', [
    ({'bind': 'example.com'}, 'rerun_bind'),
    ({'amplitude': 'rms'}, 'rerun_amplitude'),
    ({'alert_ratio': 1.2, 'danger_ratio': 1.0}, 'rerun_danger_ratio'),
    ({'web_port': 70000}, 'rerun_web_port'),
    ({'trace_seconds': 0.0}, 'rerun_trace_seconds'),
])
def test_new_settings_are_refused_by_name(kwargs: Dict, name: str) -> None:
    """Each bad setting raises ValueError naming its parameter."""
    with pytest.raises(ValueError, match=name):
        VizSettings(mode='off', **kwargs)
