# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Tests of rotor_monitor.viz: recordings are written, complete and read back.

Self-contained and ROS-free, so that it runs against any rerun-sdk version the logger
supports, e.g. in a separate venv::

    python3.11 -m venv /tmp/rr0231
    /tmp/rr0231/bin/pip install 'rerun-sdk==0.23.1' 'pyarrow<20' 'numpy<2' scipy pytest
    cd <repo> && PYTHONPATH=. /tmp/rr0231/bin/python -m pytest test/test_viz_logger.py -q

Recordings are read back with rerun's own API (``rerun.dataframe`` up to 0.23,
``rerun.chunk.RrdReader`` from 0.24 on) and checked with ``rerun rrd verify``.
"""

import math
import os
from pathlib import Path
import shutil
import signal
import socket
import subprocess
import sys
import time
from typing import Dict, Optional, Set, Tuple
import warnings

import numpy as np
import pytest

rr = pytest.importorskip('rerun')

from rotor_monitor import viz  # noqa: E402 - after the importorskip
from rotor_monitor.viz import (ellipse_points, RerunLogger, rotated_path,  # noqa: E402
                               TIMELINE, validate_settings, viridis, WindowView)

EPOCH = 1.7e9  # s, a ROS wall-clock stamp
FS = 10000.0


# ---------------------------------------------------------------------------- reading back

def rerun_cli() -> str:
    """Return the rerun CLI that belongs to the running SDK."""
    exe = Path(sys.executable).with_name('rerun')
    return str(exe) if exe.is_file() else (shutil.which('rerun') or 'rerun')


def verify(path: Path) -> None:
    """Assert that ``rerun rrd verify`` accepts the file."""
    proc = subprocess.run([rerun_cli(), 'rrd', 'verify', str(path)], capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def read_recording(path: Path) -> Tuple[Set[str], Dict[str, Tuple[np.ndarray, np.ndarray]],
                                        Set[str]]:
    """
    Read a recording back with the SDK.

    Returns
    -------
    (entities, scalars, on_stamp)
        All entity paths; for each scalar entity its (stamp ns, value) arrays sorted by
        time (values of shape (n, k) for k scalars per row); the entities that hold data
        on the stamp timeline.

    """
    if hasattr(rr, 'dataframe') and hasattr(rr.dataframe, 'load_recording'):
        return _read_dataframe(path)
    return _read_chunks(path)


def _scalar_column(names) -> str:
    for n in names:
        if n.endswith(':Scalar') or n.endswith('Scalars:scalars') or n.endswith(':Scalars'):
            return n
    return ''


def _read_dataframe(path: Path):
    rec = rr.dataframe.load_recording(str(path))
    entities = {c.entity_path for c in rec.schema().component_columns()}
    scalars, on_stamp = {}, set()
    for ent in sorted(entities):
        with warnings.catch_warnings():  # static-only entities have no rows on stamp
            warnings.simplefilter('ignore')
            tbl = rec.view(index=TIMELINE, contents=ent).select().read_all()
        data_cols = [n for n in tbl.schema.names if n.startswith(ent + ':')]
        if tbl.num_rows == 0 or not data_cols:
            continue
        col = _scalar_column(data_cols)
        if col:
            stamps = tbl.column(TIMELINE).to_numpy()
            vals = tbl.column(col).to_pylist()
            keep = [i for i, v in enumerate(vals) if v]
            if keep:
                t = stamps[keep].astype('datetime64[ns]').astype(np.int64) \
                    if np.issubdtype(stamps.dtype, np.datetime64) else \
                    stamps[keep].astype('timedelta64[ns]').astype(np.int64)
                v = np.array([vals[i] if len(vals[i]) > 1 else vals[i][0] for i in keep],
                             dtype=float)
                scalars[ent] = (t, v)
                on_stamp.add(ent)
                continue
        if any(tbl.column(c).null_count < tbl.num_rows for c in data_cols):
            on_stamp.add(ent)
    return entities, scalars, on_stamp


def _read_chunks(path: Path):
    from rerun.chunk import RrdReader

    entities, on_stamp = set(), set()
    parts: Dict[str, list] = {}
    for ch in RrdReader(str(path)).stream():
        ent = ch.entity_path
        if ent.startswith('/__'):
            continue
        entities.add(ent)
        if ch.is_static or TIMELINE not in ch.timeline_names:
            continue
        on_stamp.add(ent)
        rb = ch.to_record_batch()
        col = _scalar_column(rb.schema.names)
        if col:
            stamps = rb.column(TIMELINE).to_numpy()
            if np.issubdtype(stamps.dtype, np.datetime64):
                t = stamps.astype('datetime64[ns]').astype(np.int64)
            else:
                t = stamps.astype('timedelta64[ns]').astype(np.int64)
            v = np.array([x if len(x) > 1 else x[0] for x in rb.column(col).to_pylist()],
                         dtype=float)
            parts.setdefault(ent, []).append((t, v))
    scalars = {}
    for ent, lst in parts.items():
        t = np.concatenate([a for a, _ in lst])
        v = np.concatenate([b for _, b in lst])
        order = np.argsort(t, kind='stable')
        scalars[ent] = (t[order], v[order])
    return entities, scalars, on_stamp


def blueprint_entities(path: Path) -> Optional[Set[str]]:
    """Return the entities of the file's blueprint store (None where the SDK cannot tell)."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        return None
    reader = RrdReader(str(path))
    if not hasattr(reader, 'blueprints'):
        return None
    stores = reader.blueprints()
    return {ch.entity_path for store in stores for ch in reader.stream(store=store)}


# ---------------------------------------------------------------------------- fixtures

def synthetic_window(t_end: float, n: int = 1024, whirl_hz: float = -180.0,
                     one_x_hz: float = 40.0) -> WindowView:
    """Build a backward-whirl window with a known full spectrum (two lines)."""
    t = t_end - (n - 1 - np.arange(n)) / FS
    z = (300e-6 * np.exp(2j * math.pi * whirl_hz * t)
         + 20e-6 * np.exp(2j * math.pi * one_x_hz * t))
    f = np.fft.fftshift(np.fft.fftfreq(n, 1.0 / FS))
    amp = np.abs(np.fft.fftshift(np.fft.fft(z))) / n
    stick = np.zeros(n, dtype=bool)
    stick[n // 4:n // 2] = True
    return WindowView(
        stamp=t_end, orbit_x=z.real, orbit_y=z.imag, freqs_hz=f, amp_m=amp,
        regime='stick_slip', level='WARN', fwd_1x=20e-6 + 0j, bwd_1x=5e-6j, t_kin=t,
        vrel_m_s=np.sin(2 * math.pi * 3.0 * t), sticking=stick, confidence=0.8,
        tau_rel=0.25, contact_fraction=1.0, whirl_hz=whirl_hz, one_x_hz=one_x_hz,
        bf_ratio=15.0, speed_rpm=2400.0, critical_rpm=771.0)


def log_run(logger: RerunLogger, t0: float, blocks: int,
            n: int = 1024) -> Tuple[np.ndarray, np.ndarray]:
    """Log ``blocks`` probe blocks and one window per block; return (t, [probe_x, y])."""
    ts, xs = [], []
    for k in range(blocks):
        t = t0 + (k * n + np.arange(n)) / FS
        x = 1e-4 * np.sin(2 * math.pi * 40.0 * t + 0.3)
        y = 1e-4 * np.cos(2 * math.pi * 40.0 * t)
        phase = np.mod(2 * math.pi * 40.0 * (t - t0), 2 * math.pi)
        logger.log_block(t, x, y, phase)
        logger.log_window(synthetic_window(float(t[-1])))
        ts.append(t)
        xs.append(np.column_stack([x, y]))
    return np.concatenate(ts), np.concatenate(xs)


# ---------------------------------------------------------------------------- tests

def test_saved_recording_is_complete_and_reads_back(tmp_path: Path) -> None:
    """Every panel's entity is there, on the stamp timeline; the traces read back exactly."""
    path = tmp_path / 'sub' / 'run.rrd'
    logger = RerunLogger('save', path=str(path), clearance_m=0.21e-3, cascade_every=2,
                         view_rate_hz=0.0)
    t, x = log_run(logger, EPOCH, blocks=6)
    logger.log_event(float(t[-1]), 'stamp_gap: 2 blocks missing', 'WARN')
    logger.close()
    assert not logger.enabled
    verify(path)
    entities, scalars, on_stamp = read_recording(path)
    for ent in ('/traces/probes', '/traces/keyphasor',
                '/orbit/unfiltered', '/orbit/ellipse_1x', '/orbit/keyphasor',
                '/cascade/image', '/kinematics/vrel', '/kinematics/sticking',
                '/regime/stats', '/regime/state', '/speed/rotor', '/speed/critical',
                '/whirl/freq', '/whirl/ratio', '/status/level/WARN', '/margin/ratio',
                '/clearance/trend', '/events'):
        assert ent in on_stamp, f'{ent} has no data on the stamp timeline'
    assert '/orbit/clearance' in entities
    assert '/spectrum/stems' in on_stamp
    # The X and Y traces: every sample, in µm, at its own stamp (not wall time).
    st, sv = scalars['/traces/probes']
    assert st.size == t.size
    np.testing.assert_array_equal(st, np.round(t * 1e9).astype(np.int64))
    np.testing.assert_allclose(sv, x * 1e6, rtol=1e-12, atol=1e-12)
    # Keyphasor marks exactly where the phase wraps: once per revolution of 40 Hz.
    kt, _ = scalars['/traces/keyphasor']
    revs = (t[-1] - t[0]) * 40.0
    assert abs(kt.size - revs) <= 1
    # Per-window values on the stamp of the window's last sample.
    wt, wv = scalars['/speed/critical']
    assert wt.size == 6 and np.all(wv == 771.0)
    assert abs(wt[-1] - round(t[-1] * 1e9)) <= 1


def test_traces_are_logged_as_columns_not_per_sample(tmp_path: Path, monkeypatch) -> None:
    """log_block makes a few send_columns calls and no per-sample log calls."""
    logger = RerunLogger('save', path=str(tmp_path / 'cols.rrd'))
    calls = {'log': 0, 'send_columns': 0}
    # The SDK's native calls, which its log/send_columns and the logger's own Arrow
    # path (sdk.FieldEncoder, sdk.ScalarSender) all end in.
    orig_log, orig_send = rr.bindings.log_arrow_msg, rr.bindings.send_arrow_chunk

    def count_log(*a, **k):
        calls['log'] += 1
        return orig_log(*a, **k)

    def count_send(*a, **k):
        calls['send_columns'] += 1
        return orig_send(*a, **k)

    monkeypatch.setattr(rr.bindings, 'log_arrow_msg', count_log)
    monkeypatch.setattr(rr.bindings, 'send_arrow_chunk', count_send)
    t = EPOCH + np.arange(4096) / FS
    logger.log_block(t, np.sin(t), np.cos(t), np.mod(2 * math.pi * 50.0 * t, 2 * math.pi))
    logger.close()
    assert calls['log'] == 0
    assert 2 <= calls['send_columns'] <= 3


def test_timeline_follows_stamps_as_duration_for_simulated_time(tmp_path: Path) -> None:
    """Stamps near 0 (simulated time) go on a duration timeline with their own values."""
    path = tmp_path / 'sim_time.rrd'
    logger = RerunLogger('save', path=str(path))
    t, x = log_run(logger, 0.5, blocks=2, n=256)
    logger.close()
    verify(path)
    _, scalars, _ = read_recording(path)
    st, sv = scalars['/traces/probes']
    np.testing.assert_array_equal(st, np.round(t * 1e9).astype(np.int64))
    np.testing.assert_allclose(sv, x * 1e6, rtol=1e-12)


def test_size_cap_rotates_files_and_keeps_the_newest(tmp_path: Path) -> None:
    """A tiny cap forces rotation; at most max_files remain, each one complete."""
    path = tmp_path / 'cap.rrd'
    logger = RerunLogger('save', path=str(path), clearance_m=0.21e-3, max_file_mb=0.25,
                         max_files=2, cascade_every=1, view_rate_hz=0.0)
    log_run(logger, EPOCH, blocks=48, n=1024)
    logger.close()
    assert len(logger.files) <= 2
    on_disk = sorted(tmp_path.glob('cap*.rrd'))
    assert [str(p) for p in on_disk] == sorted(logger.files)
    assert rotated_path(str(path), 1) != str(path)
    names = {p.name for p in on_disk}
    assert 'cap.rrd' not in names, 'the oldest file should have been deleted'
    for p in on_disk:
        verify(p)
        _, scalars, on_stamp = read_recording(p)
        assert '/traces/probes' in on_stamp
        assert '/speed/rotor' in scalars
    # A rotated file starts with its own copy of the static entities.
    entities, _, _ = read_recording(on_disk[-1])
    assert '/orbit/clearance' in entities


def test_a_second_run_on_the_same_path_overwrites_and_deletes_nothing(tmp_path: Path) -> None:
    """Run 2 records under a name of its own; its rotation never touches run 1's files."""
    import hashlib

    path = tmp_path / 'cap.rrd'

    def digests() -> Dict[str, str]:
        return {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                for p in tmp_path.glob('*.rrd')}

    first = RerunLogger('save', path=str(path), max_file_mb=0.25, max_files=2,
                        view_rate_hz=0.0)
    log_run(first, EPOCH, blocks=48, n=1024)
    first.close()
    assert first.path == str(path) and len(first.files) == 2  # it rotated (cap.rrd gone)
    before = digests()
    second = RerunLogger('save', path=str(path), max_file_mb=0.25, max_files=2,
                         view_rate_hz=0.0)
    assert second.path != str(path) and 'holds a previous run' in second.startup_warnings[0]
    log_run(second, EPOCH + 100.0, blocks=48, n=1024)
    second.close()
    stem = Path(second.path).stem
    assert stem.startswith('cap_') and stem.endswith('Z')  # cap_<UTC start>Z
    assert len(second.files) == 2 and all(Path(f).name.startswith(stem + '.')
                                          for f in second.files)  # rotated, own names
    after = digests()
    assert {k: after[k] for k in before} == before  # run 1's files: all there, unchanged
    assert set(after) == set(before) | {Path(f).name for f in second.files}
    for name in after:
        verify(tmp_path / name)
    # Each file holds the samples of its own run only.
    for f, t0 in [(first.files[-1], EPOCH), (second.files[-1], EPOCH + 100.0)]:
        st, _ = read_recording(Path(f))[1]['/traces/probes']
        assert t0 * 1e9 <= st.min() and st.max() < (t0 + 50.0) * 1e9


def _threads() -> int:
    return len(os.listdir('/proc/self/task'))


@pytest.mark.skipif(not os.path.isdir('/proc/self/task'), reason='needs Linux /proc')
def test_rotation_releases_every_closed_stream(tmp_path: Path) -> None:
    """Rotating many times leaves no SDK stream behind (each one held threads and memory)."""
    logger = RerunLogger('save', path=str(tmp_path / 'rot.rrd'), max_file_mb=0.1,
                         max_files=2, view_rate_hz=0.0)
    log_run(logger, EPOCH, blocks=16)  # the first rotations start the SDK's own threads
    first, threads = logger.sink.file_index, _threads()
    log_run(logger, EPOCH + 10.0, blocks=160)
    rotations = logger.sink.file_index - first
    logger.close()
    assert rotations >= 10
    # Each file left threads behind: its dropped stream (0.41, until a sweep of orphans)
    # and its blueprint stream (0.23.1 and 0.41).
    assert _threads() <= threads + 1, f'{_threads() - threads} threads more after ' \
                                      f'{rotations} rotations'
    bp_sizes = set()
    for f in logger.files:
        verify(Path(f))
        ents = blueprint_entities(Path(f))
        if ents is not None:  # every file carries the whole monitoring layout
            assert '/viewport' in ents
            bp_sizes.add(len(ents))
    assert len(bp_sizes) <= 1


def test_off_mode_writes_nothing(tmp_path: Path) -> None:
    """Mode 'off' is a no-op that never opens a sink."""
    logger = RerunLogger('off', path=str(tmp_path / 'never.rrd'))
    assert not logger.enabled
    log_run(logger, EPOCH, blocks=2, n=128)
    logger.log_event(EPOCH, 'ignored')
    logger.close()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('kwargs, name', [
    ({'mode': 'record'}, 'rerun_mode'),
    ({'mode': 'save', 'path': '  '}, 'rerun_path'),
    ({'mode': 'connect', 'address': ''}, 'rerun_address'),
    ({'mode': 'off', 'max_file_mb': -1.0}, 'rerun_max_file_mb'),
    ({'mode': 'off', 'max_file_mb': math.nan}, 'rerun_max_file_mb'),
    ({'mode': 'off', 'max_files': 0}, 'rerun_max_files'),
    ({'mode': 'off', 'spectrum_max_hz': 0.0}, 'rerun_spectrum_max_hz'),
    ({'mode': 'off', 'cascade_rows': 1}, 'rerun_cascade_rows'),
    ({'mode': 'off', 'cascade_every': 0}, 'rerun_cascade_every'),
    ({'mode': 'off', 'trace_stride': 0}, 'rerun_trace_stride'),
])
def test_invalid_settings_are_refused_by_name(kwargs: dict, name: str) -> None:
    """Each bad setting raises ValueError that names the parameter."""
    with pytest.raises(ValueError, match=name):
        validate_settings(**kwargs)
    with pytest.raises(ValueError, match=name):
        RerunLogger(**kwargs)


def test_blueprint_lays_out_the_monitoring_panels() -> None:
    """The blueprint has a view for each panel an engineer expects, at the right origin."""
    import rerun.blueprint as rrb

    bp = RerunLogger('off', clearance_m=0.21e-3).blueprint()
    views = []

    def walk(container) -> None:
        for item in container.contents:
            if isinstance(item, rrb.Container):
                walk(item)
            else:
                views.append((type(item).__name__, str(item.origin)))

    walk(bp.root_container)
    kinds = {origin: kind for kind, origin in views}
    assert kinds['/traces'] == 'TimeSeriesView'
    assert kinds['/orbit'] == 'Spatial2DView'
    assert kinds['/spectrum'] == 'Spatial2DView'
    assert kinds['/cascade'] == 'Spatial2DView'
    assert kinds['/kinematics'] == 'TimeSeriesView'
    assert kinds['/regime/stats'] == 'TimeSeriesView'
    assert kinds['/regime/state'] in ('StateTimelineView', 'TextLogView')
    assert kinds['/speed'] == 'TimeSeriesView'
    assert kinds['/events'] == 'TextLogView'


def test_ellipse_points_match_the_forward_backward_decomposition() -> None:
    """A forward circle a and backward circle b make an ellipse a+b by |a−b| (analytic)."""
    a, b = 3.0, 1.0
    pts = ellipse_points(a, b, n=721)
    r = np.hypot(pts[:, 0], pts[:, 1])
    assert r.max() == pytest.approx(a + b, rel=1e-9)
    assert r.min() == pytest.approx(a - b, rel=1e-5)
    assert np.allclose(pts[0], pts[-1])
    # Major axis along the mean phase of the two phasors: rotate b by 2α → axis at α.
    alpha = 0.4
    pts = ellipse_points(a * np.exp(1j * alpha), b * np.exp(1j * alpha), n=3601)
    k = np.argmax(np.hypot(pts[:, 0], pts[:, 1]))
    assert math.atan2(pts[k, 1], pts[k, 0]) % math.pi == pytest.approx(alpha, abs=2e-3)


def test_viridis_endpoints_and_monotone_lightness() -> None:
    """0 maps to viridis' dark purple, 1 to its yellow; NaN and out-of-range are clipped."""
    rgb = viridis(np.array([0.0, 1.0, -5.0, 7.0, math.nan]))
    assert rgb.dtype == np.uint8
    assert tuple(rgb[0]) == (68, 1, 84)
    assert tuple(rgb[1]) == (253, 231, 37)
    assert tuple(rgb[2]) == tuple(rgb[0]) and tuple(rgb[3]) == tuple(rgb[1])
    assert tuple(rgb[4]) == tuple(rgb[0])
    light = viridis(np.linspace(0, 1, 50)).astype(float).sum(axis=1)
    assert light[-1] > light[0]


def test_version_tuple_parses_release_and_dev_versions() -> None:
    """Version strings compare as numbers, not text (0.9 < 0.23 < 0.41)."""
    vt = viz.version_tuple
    assert vt('0.23.1') == (0, 23, 1)
    assert vt('0.41.0') > vt('0.23.1') > vt('0.9.5')
    assert vt('2.1.0rc1') == (2, 1, 0)
    assert vt('1') == (1, 0, 0)


def free_port() -> int:
    """Return a TCP port that is free on loopback now."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def wait_for_port(port: int, timeout: float = 20.0) -> bool:
    """Wait until something accepts TCP connections on loopback ``port``."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as sock:
            sock.settimeout(0.5)
            if sock.connect_ex(('127.0.0.1', port)) == 0:
                return True
        time.sleep(0.1)
    return False


class SavingServer:
    """A rerun gRPC server (the CLI) that saves what it receives to ``out``."""

    def __init__(self, port: int, out: Path) -> None:
        """Start it and wait until it listens."""
        # Its own process group: the rerun launcher may run the viewer binary as a child.
        self.proc = subprocess.Popen([rerun_cli(), '--port', str(port), '--save', str(out)],
                                     stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True)
        assert wait_for_port(port), 'the rerun gRPC server did not start'

    def stop(self) -> None:
        """Let it write what it received, then stop it."""
        time.sleep(1.0)
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def assert_received(out: Path, t: np.ndarray, x: np.ndarray) -> None:
    """Check that the server's file holds the orbit and exactly these probe samples."""
    # The file is the server's (it gets no footer when the CLI is interrupted), so it is
    # read back rather than verified: what matters is that the data arrived.
    _, scalars, on_stamp = read_recording(out)
    assert '/orbit/unfiltered' in on_stamp
    st, sv = scalars['/traces/probes']
    np.testing.assert_array_equal(st, np.round(t * 1e9).astype(np.int64))
    np.testing.assert_allclose(sv, x * 1e6, rtol=1e-12)


@pytest.mark.slow
def test_connect_mode_streams_to_a_running_viewer_server(tmp_path: Path) -> None:
    """'connect' sends everything to a viewer's gRPC server (here one that saves it)."""
    port = free_port()
    out = tmp_path / 'received.rrd'
    server = SavingServer(port, out)
    try:
        logger = RerunLogger('connect', address=f'rerun+http://127.0.0.1:{port}/proxy',
                             clearance_m=0.21e-3)
        assert logger.startup_warnings == [] and logger.viewer_problem() is None
        t, x = log_run(logger, EPOCH, blocks=3, n=512)
        logger.close()
    finally:
        server.stop()
    assert_received(out, t, x)


@pytest.mark.slow
def test_connect_mode_without_a_viewer_warns_keeps_the_data_and_closes_at_once(
        tmp_path: Path) -> None:
    """No viewer: a warning; one that starts later gets everything; close never hangs."""
    port = free_port()
    address = f'rerun+http://127.0.0.1:{port}/proxy'
    logger = RerunLogger('connect', address=address, clearance_m=0.21e-3)
    assert len(logger.startup_warnings) == 1 and address in logger.startup_warnings[0]
    assert address in logger.viewer_problem()
    t1, x1 = log_run(logger, EPOCH, blocks=2, n=512)
    out = tmp_path / 'late.rrd'
    server = SavingServer(port, out)
    try:
        deadline = time.monotonic() + 30.0
        while logger.viewer_problem() is not None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert logger.viewer_problem() is None, 'the viewer was not found'
        t2, x2 = log_run(logger, EPOCH + 1.0, blocks=2, n=512)
        logger.close()
    finally:
        server.stop()
    assert_received(out, np.concatenate([t1, t2]), np.concatenate([x1, x2]))
    # A logger whose viewer never comes closes without the SDK's retries (6 s and a
    # RuntimeError from the final flush before this fix).
    lonely = RerunLogger('connect', address=f'rerun+http://127.0.0.1:{free_port()}/proxy')
    log_run(lonely, EPOCH, blocks=1, n=256)
    t0 = time.monotonic()
    lonely.close()
    assert time.monotonic() - t0 < 30.0  # a hang guard, not a speed figure


@pytest.mark.slow
def test_serve_mode_hosts_the_web_viewer(tmp_path: Path) -> None:
    """'serve' starts a web viewer (HTTP) and a gRPC server on the requested ports."""
    web, grpc = free_port(), free_port()
    logger = RerunLogger('serve', web_port=web, grpc_port=grpc)
    try:
        assert wait_for_port(grpc), 'no gRPC server'
        assert wait_for_port(web), 'no web viewer'
        log_run(logger, EPOCH, blocks=1, n=256)
        with socket.create_connection(('127.0.0.1', web), timeout=5) as sock:
            sock.sendall(b'GET / HTTP/1.0\r\nHost: localhost\r\n\r\n')
            reply = sock.recv(64)
        assert reply.startswith(b'HTTP/1.')
    finally:
        logger.close()
