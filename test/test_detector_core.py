# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
DetectorCore without a ROS graph: known signals in, regimes, levels and faults out.

Streams come from test/support/signals.py (exact dry whip, synchronous circles), packed
by hand from the wire format; the clock is a fake, so staleness and throttling are exact.
The core publishes plain data; the harness turns it into messages as the node does
(rotor_monitor.interface.messages.to_message), so the assertions read the wire format.
"""

from dataclasses import replace
import math
from typing import Any, List, Tuple

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.detector.core import DetectorCore
from rotor_monitor.detector.params import ConfigError, DetectorConfig
from rotor_monitor.interface.diagnostics import ERROR, OK, STALE, WARN
from rotor_monitor.interface.messages import (DiagnosticArray, DiagnosticStatus, JointState,
                                              PointCloud2, PointField, to_message)
from rotor_monitor.interface.spectrum import decode_spectrum
from rotor_monitor.viz import RerunLogger
from support.jit import signatures_before_and_after  # noqa: I100, I201 - the tests' helpers
from support.signals import E, FN, FS, pack, R0, rolling_orbit, stream, synchronous_orbit


class FakeClock:
    """Monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        """Start at an arbitrary time."""
        self.now = 100.0

    def __call__(self) -> float:
        """Return the current time [s]."""
        return self.now


class Harness:
    """A DetectorCore with captured outputs and a fake clock."""

    def __init__(self, rerun: Any = None, **params: Any) -> None:
        """Build the core (Rerun off and orbit setpoints out of reach unless given)."""
        params.setdefault('rerun_mode', 'off')
        # The regime rules are tested on their own; the orbit-size setpoints (whose default
        # Danger, 1.0, every contact reaches) are tested in test_orbit_setpoints_*.
        params.setdefault('orbit_alert_ratio', 99.0)
        params.setdefault('orbit_danger_ratio', 100.0)
        self.cfg = DetectorConfig(**params)
        self.clock = FakeClock()
        self.out: List[Tuple[str, Any]] = []
        self.logs: List[Tuple[int, str]] = []
        self.graph = ['/sim']  # the nodes that publish probes, as the ROS graph says
        self.core = DetectorCore(self.cfg, lambda t, m: self.out.append((t, to_message(m))),
                                 lambda lvl, txt: self.logs.append((lvl, txt)),
                                 rerun=rerun or RerunLogger('off'), clock=self.clock,
                                 publishers=lambda: self.graph)

    def feed(self, msgs, dt: float = 0.01) -> int:
        """Pass messages to the core, ``dt`` seconds apart; return the windows analysed."""
        n = 0
        for m in msgs:
            n += self.core.on_probes(m)
            self.clock.now += dt
        return n

    def published(self, topic: str) -> list:
        """Return the messages published on a topic, oldest first."""
        return [m for t, m in self.out if t == topic]

    def status(self) -> DiagnosticStatus:
        """Return the last published status."""
        return self.published('diagnostics')[-1].status[0]

    def values(self) -> dict:
        """Return the key/values of the last published status."""
        return {kv.key: kv.value for kv in self.status().values}


def level(status: DiagnosticStatus) -> int:
    """Convert the bytes level of a DiagnosticStatus to an int."""
    return int.from_bytes(status.level, 'little')


# ------------------------------------------------------------------------ known signals

@pytest.mark.parametrize('angles', [(45.0, 135.0), (0.0, 90.0), (-30.0, 60.0)])
def test_exact_dry_whip_is_pure_rolling_then_error(angles):
    """V_rel ≡ 0 backward whirl: pure rolling, whirl frequency exact, ERROR when sustained."""
    omega = 0.4
    orbit, whirl_hz, radius = rolling_orbit(omega)
    h = Harness(probe_x_angle_deg=angles[0], probe_y_angle_deg=angles[1],
                dry_whip_windows=3, diagnostics_period_s=0.0)
    n = h.feed(stream(orbit, omega, 2.4576, angles_deg=angles, noise_m=0.5e-6))
    assert n >= 8
    assert h.core.status.last.regime.value == 'pure_rolling'
    assert h.core.status.regime_counts == {'pure_rolling': n}
    v = h.values()
    st_ = h.status()
    assert level(st_) == ERROR and 'sustained dry whip' in st_.message
    assert float(v['whirl_frequency_hz']) == pytest.approx(whirl_hz, rel=0.01)
    assert v['whirl_direction'] == 'backward'
    assert float(v['tau_rel']) >= 0.97
    assert float(v['backward_line_hz']) == pytest.approx(whirl_hz, rel=0.01)
    assert float(v['speed_rpm']) == pytest.approx(omega * 60.0 * FN, rel=1e-3)
    oc = float(critical_speed(0.2, 0.04, 0.05, 0.05, R0, 21.0))
    assert float(v['omega_c']) == pytest.approx(oc, rel=1e-9)
    assert float(v['omega_over_omega_c']) == pytest.approx(omega / oc, rel=1e-3)
    assert v['rolling_possible'] == 'true' and v['rolling_observed'] == 'true'
    assert v['disagreement'] == 'false'
    assert float(v['orbit_radius_max_m']) == pytest.approx(E * radius, rel=0.01)
    # The first windows were WARN (pure rolling, not yet sustained), then ERROR.
    levels = [level(a.status[0]) for a in h.published('diagnostics')]
    assert WARN in levels and levels.index(ERROR) > levels.index(WARN)


def test_full_spectrum_topic_shows_the_backward_line():
    """full_spectrum: the dry-whip circle is a line at −|whirl| with its 0-pk radius."""
    omega = 0.4
    orbit, whirl_hz, radius = rolling_orbit(omega)
    h = Harness()
    h.feed(stream(orbit, omega, 1.2288))
    spectra = h.published('full_spectrum')
    assert spectra
    msg = spectra[-1]
    assert msg.header.frame_id == 'rotor_probe_plane' and msg.point_step == 16
    assert [f.name for f in msg.fields] == ['frequency', 'amplitude']
    f, a = decode_spectrum(msg)
    assert f.size == 4096 and np.all(np.diff(f) > 0)
    k = int(np.argmax(a))
    assert abs(f[k] - whirl_hz) <= FS / 4096
    # Hann scalloping: the tallest bin holds between 85 % and 100 % of the circle radius.
    assert 0.84 * E * radius <= a[k] <= 1.0001 * E * radius


def test_whirl_topic_gives_the_1x_ellipse():
    """A forward 1X circle a plus backward 1X circle b: radii a and b on topic whirl."""
    omega = 0.3
    h = Harness()
    h.feed(stream(synchronous_orbit(omega, 0.6, backward=0.2), omega, 1.2288))
    w = h.published('whirl')[-1]
    v = {kv.key: kv.value for kv in w.values}
    assert float(v['forward_1x_m']) == pytest.approx(0.6 * E, rel=1e-3)
    assert float(v['backward_1x_m']) == pytest.approx(0.2 * E, rel=1e-3)
    assert float(v['semi_major_1x_m']) == pytest.approx(0.8 * E, rel=1e-3)
    assert float(v['semi_minor_1x_m']) == pytest.approx(0.4 * E, rel=1e-3)
    assert v['precession_1x'] == 'forward'


def test_synchronous_orbit_inside_the_clearance_is_ok():
    """A forward 1X circle of R = 0.5 < R0: no contact, level OK."""
    omega = 0.3
    h = Harness()
    h.feed(stream(synchronous_orbit(omega, 0.5), omega, 1.2288, noise_m=1e-6))
    st_ = h.status()
    assert h.values()['regime'] == 'no_contact' and level(st_) == OK
    assert h.values()['whirl_direction'] == 'forward'


def test_forward_synchronous_rub_is_a_warning():
    """A forward 1X circle of R = 1.3 > R0 slips forward all the time: forward rub, WARN."""
    omega = 0.3
    h = Harness()
    h.feed(stream(synchronous_orbit(omega, 1.3), omega, 1.2288, noise_m=1e-6))
    assert h.values()['regime'] == 'forward_rub'
    assert level(h.status()) == WARN


@pytest.mark.parametrize('alert,danger,want,named', [
    (0.8, 1.0, ERROR, 'at or above Danger 1'),     # Danger at the clearance: R = 1.25 r0 is Danger
    (1.2, 1.5, WARN, 'at or above Alert 1.2'),     # Alert only: WARN, named
    (2.0, 3.0, WARN, None),                        # below both: the regime's own WARN
])
def test_orbit_setpoints_raise_the_level_alert_warn_danger_error(alert, danger, want, named):
    """Orbit max / clearance against Alert → WARN, Danger → ERROR (machinery practice)."""
    omega = 0.3
    h = Harness(orbit_alert_ratio=alert, orbit_danger_ratio=danger)
    h.feed(stream(synchronous_orbit(omega, 1.3), omega, 1.2288, noise_m=1e-6))
    v = h.values()
    ratio = float(v['orbit_max_over_clearance'])
    assert ratio == pytest.approx(1.3 / R0, rel=0.02)  # the orbit's known size: 1.25 r0
    assert float(v['orbit_alert_ratio']) == alert and float(v['orbit_danger_ratio']) == danger
    assert v['orbit_setpoint'] == ({ERROR: 'danger', WARN: 'alert'}[want] if named else 'ok')
    st_ = h.status()
    assert level(st_) == want
    if named:
        assert named in st_.message
    else:
        assert 'setpoint' not in st_.message and 'Alert' not in st_.message


def test_published_levels_with_faults_and_stale_are_the_recorded_status_series(tmp_path):
    """Every /diagnostics level, input-fault ERROR and STALE included, is in the recording."""
    pytest.importorskip('rerun')
    from support.recordings import rows  # noqa: I100, I201 - the tests' helpers

    path = tmp_path / 'status.rrd'
    lg = RerunLogger('save', path=str(path))
    h = Harness(rerun=lg, diagnostics_period_s=0.0)
    msgs = _good(2.4576)
    h.feed(msgs[:8])
    h.feed([_sample(1, math.nan)(msgs[8])])  # malformed: ERROR (input fault)
    h.feed(msgs[9:])
    h.clock.now += h.cfg.stale_timeout_s + h.cfg.fault_hold_s + 1.0
    h.core.tick()
    lg.close()
    published = [level(a.status[0]) for a in h.published('diagnostics')]
    assert ERROR in published and published[-1] == STALE
    names = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
    for lv in set(published):
        got = rows(path, f'/status/level/{names[lv]}', 'scalars')
        assert len(got) == published.count(lv), names[lv]
    texts = [v[0] if isinstance(v, list) else v for _, v in rows(path, '/events', 'text')]
    # The dry whip is ERROR before the fault, and the window restart the fault forces keeps
    # that verdict (a hole in the data is no evidence that the whip stopped): the level
    # stays ERROR, and the recording names the fault in its own event line.
    assert any(t.startswith('WARN -> ERROR: sustained dry whip') for t in texts)
    assert any(t.startswith('input fault malformed_non_finite: x[512] is nan') for t in texts)
    assert not any(t.startswith('ERROR -> WARN') for t in texts)
    # No verdict before the first window: STALE, not OK ("no contact"); then the stream's.
    assert texts[0] == 'START -> STALE: waiting for the first complete window'
    assert [t for t in texts if '-> STALE' in t][1:] == [
        'ERROR -> STALE: probe stream stale: no block for 8.0 s']


def test_nothing_is_recorded_before_the_first_stamp(tmp_path):
    """Statuses published before any block are not on the stamp timeline (not at 1970)."""
    pytest.importorskip('rerun')
    from support.recordings import rows  # noqa: I100, I201 - the tests' helpers

    path = tmp_path / 'early.rrd'
    lg = RerunLogger('save', path=str(path))
    h = Harness(rerun=lg, diagnostics_period_s=0.0)
    for _ in range(5):              # STALE 'no probe data received yet', published
        h.core.tick()
        h.clock.now += 0.1
    t0_ns = 1_700_000_000_000_000_000
    h.feed(_good(1.2288, t0_ns=t0_ns))
    lg.close()
    assert level(h.published('diagnostics')[0].status[0]) == STALE
    stamps = [t for p in ('/status/level/STALE', '/status/level/WARN', '/events')
              for t, _ in rows(path, p, 'scalars' if p != '/events' else 'text')]
    assert stamps and min(stamps) >= t0_ns


# ------------------------------------------------------------------------ bad input

def _good(seconds: float = 1.2288, t0_ns: int = 0, start: int = 0):
    orbit, _, _ = rolling_orbit(0.4)
    return stream(orbit, 0.4, seconds, t0_ns=t0_ns, start_sample=start)


def _mutate(**changes):
    def f(msg: PointCloud2) -> Any:
        for k, v in changes.items():
            setattr(msg, k, v)
        return msg
    return f


def _field(i: int, **changes):
    def f(msg: PointCloud2) -> PointCloud2:
        fl = list(msg.fields)
        old = fl[i]
        fl[i] = PointField(name=changes.get('name', old.name),
                           offset=changes.get('offset', old.offset),
                           datatype=changes.get('datatype', old.datatype),
                           count=changes.get('count', old.count))
        msg.fields = fl
        return msg
    return f


def _drop_field(msg: PointCloud2) -> PointCloud2:
    msg.fields = list(msg.fields)[:3]
    return msg


def _sample(col: int, value: float):
    def f(msg: PointCloud2) -> PointCloud2:
        data = np.frombuffer(bytes(msg.data), dtype='<f8').reshape(-1, 4).copy()
        data[len(data) // 2, col] = value
        msg.data = data.tobytes()
        return msg
    return f


def _huge(msg: PointCloud2) -> PointCloud2:
    n = 200000
    return pack(0, np.arange(n) / FS, np.zeros(n), np.zeros(n), np.zeros(n))


@pytest.mark.parametrize('kind, mutate', [
    ('malformed_type', lambda m: JointState()),
    ('malformed_type', lambda m: 'not a message'),
    ('malformed_fields', _drop_field),
    ('malformed_fields', _field(1, datatype=PointField.FLOAT32)),
    ('malformed_fields', _field(2, offset=12)),
    ('malformed_fields', _field(0, name='time')),
    ('malformed_point_step', _mutate(point_step=24)),
    ('malformed_endianness', _mutate(is_bigendian=True)),
    ('malformed_height', _mutate(height=2)),
    ('malformed_empty', _mutate(width=0)),
    ('malformed_row_step', _mutate(row_step=7)),
    ('malformed_size_mismatch', lambda m: _mutate(data=bytes(m.data)[:-8])(m)),
    ('malformed_too_large', _huge),
    ('malformed_non_finite', _sample(1, math.nan)),
    ('malformed_non_finite', _sample(2, math.inf)),
    ('malformed_non_finite', _sample(0, -math.inf)),
    ('malformed_t_offset', _sample(0, 0.0)),
    ('malformed_phase_range', _sample(3, 7.0)),
])
def test_malformed_messages_are_reported_once_and_analysis_resumes(kind, mutate):
    """Each malformed kind: ERROR naming it, one log line for a burst, then recovery."""
    h = Harness(diagnostics_period_s=0.0, fault_hold_s=1.0, log_throttle_s=10.0)
    good = _good(2.4576)
    h.feed(good[:12])
    windows_before = h.core.status.windows
    bad = [mutate(m) for m in _good(0.3072, start=12 * 1024)]
    for _ in range(3):
        for m in bad:
            assert h.core.on_probes(m) == 0  # never a window from invalid data
    assert h.core.status.windows == windows_before
    st_ = h.status()
    assert level(st_) == ERROR
    assert kind in st_.message
    assert any(kv.key == f'fault_{kind}' for kv in st_.values)
    lines = [t for lvl, t in h.logs if t.startswith(f'input fault {kind}:')]
    assert len(lines) == 1, lines  # 9 occurrences, one throttled log line
    # Good data again (a gap: the bad blocks replaced samples): the window restarts, the
    # regime comes back, and once the fault's hold time has passed the level drops.
    h.clock.now += 2.0
    h.feed(good[15:])
    assert h.core.status.windows > windows_before
    assert h.values()['regime'] == 'pure_rolling'
    assert kind not in h.status().message


def test_repeated_block_is_dropped_and_reported():
    """The same stamp twice: WARN stamp_repeated, the duplicate is not analysed."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(1.2288)
    h.feed(msgs[:6])
    blocks = h.core.blocks
    h.core.on_probes(msgs[5])
    assert h.core.blocks == blocks and h.core.dropped == 1
    st_ = h.status()
    assert level(st_) >= WARN and 'stamp_repeated' in st_.message
    h.feed(msgs[6:])
    assert h.core.resets == 1  # only the start-up resynchronisation


def test_gap_restarts_the_window_instead_of_stitching():
    """Dropped blocks: WARN stamp_gap; no analysed window spans the missing samples."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(3.6864)
    kept = msgs[:10] + msgs[13:]          # blocks 10..12 lost
    h.feed(kept)
    st_ = h.status()
    assert 'stamp_gap' in st_.message and level(st_) >= WARN
    detail = {kv.key: kv.value for kv in st_.values}['fault_stamp_gap']
    assert 'about 3 blocks' in detail
    gap_start = 10 * 1024 / FS          # first missing sample [s]
    gap_end = 13 * 1024 / FS            # first sample after the gap
    starts = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
              for m in h.published('full_spectrum')]
    assert starts
    for s in starts:
        end = s + 4095 / FS
        assert end < gap_start or s >= gap_end - 1e-9, (s, end)
    assert any(s >= gap_end - 1e-9 for s in starts)  # analysis resumed after the gap


def test_stamp_backwards_restarts_the_window():
    """A block older than the previous one: WARN stamp_backwards, then fresh windows."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(2.4576)
    h.feed(msgs[:12])
    again = _good(1.2288, t0_ns=0)     # the stream starts over at stamp 0 (replay)
    h.feed(again)
    st_ = h.status()
    assert 'stamp_backwards' in st_.message
    assert h.values()['regime'] == 'pure_rolling'
    assert h.core.resets == 2


def test_sample_rate_change_is_reported_and_analysed_at_the_new_rate():
    """Blocks at 5 kHz while 10 kHz is configured: WARN once, whirl still exact."""
    omega = 0.4
    orbit, whirl_hz, _ = rolling_orbit(omega)
    h = Harness(diagnostics_period_s=0.0, sample_rate_hz=10000.0)
    h.feed(stream(orbit, omega, 1.2288))
    slow = stream(orbit, omega, 2.4576, fs=5000.0, block=512, t0_ns=2_000_000_000)
    h.feed(slow)
    st_ = h.status()
    v = h.values()
    assert 'sample_rate_change' in st_.message
    assert float(v['sample_rate_hz']) == pytest.approx(5000.0)
    assert v['regime'] == 'pure_rolling'
    assert float(v['whirl_frequency_hz']) == pytest.approx(whirl_hz, rel=0.01)
    assert len([t for _, t in h.logs if t.startswith('input fault sample_rate_change')]) == 1


def test_non_uniform_sampling_inside_a_block_is_dropped():
    """t_offset steps that vary by more than 1 %: ERROR-free drop with a named WARN."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(1.2288)
    h.feed(msgs[:4])
    t = np.arange(1024) / FS
    t[500:] += 0.3 / FS
    bad = pack(msgs[4].header.stamp.sec * 10**9 + msgs[4].header.stamp.nanosec, t,
               np.zeros(1024), np.zeros(1024), np.zeros(1024))
    assert h.core.on_probes(bad) == 0
    assert 'nonuniform_sampling' in h.status().message


def test_stale_stream_then_resynchronises_without_restart():
    """No blocks for longer than stale_timeout_s: STALE; a new stream: regime again."""
    h = Harness(stale_timeout_s=1.0, diagnostics_period_s=0.2)
    h.feed(_good(1.2288))
    assert h.values()['regime'] == 'pure_rolling'
    h.clock.now += 1.5
    h.core.tick()
    st_ = h.status()
    assert level(st_) == STALE and 'stale' in st_.message
    assert h.values()['stream'] == 'stale' and h.values()['regime'] == ''
    # A restarted sim: stamps from 0 again, much earlier than the last ones.
    h.feed(_good(1.2288, t0_ns=0))
    st_ = h.status()
    assert level(st_) != STALE and h.values()['regime'] == 'pure_rolling'
    assert 'stamp_backwards' not in st_.message  # resynchronised, not a fault
    assert any('resumed' in t for _, t in h.logs)
    assert any('stale' in t for lvl, t in h.logs if lvl == WARN)


def test_before_any_data_the_status_is_stale():
    """A detector without a stream reports STALE (no probe data yet)."""
    h = Harness(diagnostics_period_s=0.1)
    h.core.tick()
    st_ = h.status()
    assert level(st_) == STALE and 'no probe data' in st_.message


def test_rotor_state_speed_and_faults():
    """rotor_state: the speed is reported; a message without the rotor joint is a WARN."""
    h = Harness(diagnostics_period_s=0.0)
    js = JointState(name=['rotor'], position=[1.0], velocity=[2.0 * math.pi * 40.0])
    h.core.on_rotor_state(js)
    h.feed(_good(1.2288))
    assert float(h.values()['rotor_state_speed_rpm']) == pytest.approx(2400.0)
    h.core.on_rotor_state(JointState(name=['a', 'b'], position=[1.0, 2.0], velocity=[]))
    h.core.on_rotor_state(JointState(name=['rotor'], position=[1.0], velocity=[math.nan]))
    h.core.on_rotor_state('garbage')
    h.feed(_good(0.1024, start=12 * 1024))
    assert 'rotor_state' in h.status().message
    assert len([t for _, t in h.logs if t.startswith('input fault rotor_state')]) == 1


def test_diagnostic_array_carries_bytes_levels_and_machine():
    """/diagnostics: one status, hardware_id = machine_name, level bytes from the constants."""
    h = Harness(machine_name='pump_7', diagnostics_period_s=0.0)
    h.feed(_good(0.6144))
    arr = h.published('diagnostics')[-1]
    assert isinstance(arr, DiagnosticArray) and len(arr.status) == 1
    s = arr.status[0]
    assert s.hardware_id == 'pump_7' and s.name == 'detector: pump_7'
    assert isinstance(s.level, bytes)
    assert s.level in (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
                       DiagnosticStatus.STALE)
    keys = {kv.key for kv in s.values}
    for k in ('regime', 'confidence', 'tau_rel', 'whirl_frequency_hz',
              'backward_forward_ratio', 'omega_over_omega_c', 'rolling_possible',
              'rolling_observed', 'disagreement', 'speed_rpm'):
        assert k in keys


# ------------------------------------------------------------------------ properties

_FIELDS = st.lists(st.builds(
    PointField, name=st.sampled_from(['t_offset', 'x', 'y', 'phase', 'z', '']),
    offset=st.integers(0, 40), datatype=st.integers(0, 9), count=st.integers(0, 2)),
    max_size=5)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=4096), width=st.integers(0, 300),
       height=st.integers(0, 2), point_step=st.sampled_from([0, 8, 24, 32, 33]),
       fields=st.one_of(st.none(), _FIELDS), big=st.booleans())
def test_arbitrary_messages_never_crash_nor_make_a_regime(data, width, height, point_step,
                                                          fields, big):
    """Random bytes and framing: no exception, no hang, no regime from invalid data."""
    h = Harness(diagnostics_period_s=0.0)
    msg = pack(0, np.arange(4) / FS, np.zeros(4), np.zeros(4), np.zeros(4))
    msg.data = data
    msg.width, msg.height, msg.point_step = width, height, point_step
    msg.row_step = width * point_step
    msg.is_bigendian = big
    if fields is not None:
        msg.fields = fields
    for _ in range(3):
        h.core.on_probes(msg)
    assert h.core.status.last is None
    assert not h.published('full_spectrum')


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64),
                       min_size=3, max_size=3),
       scale=st.sampled_from([0.0, 1e-300, 1e-6, 1.0, 1e150, 1e300]))
def test_arbitrary_sample_values_never_crash(values, scale):
    """Well-framed blocks of extreme or invalid values: a verdict or a named fault only."""
    h = Harness(diagnostics_period_s=0.0)
    n = 1024
    rng = np.random.default_rng(0)
    peak = 0.0  # the largest |reading| fed
    for k in range(5):
        x = scale * rng.standard_normal(n)
        y = scale * rng.standard_normal(n)
        x[::97] = values[0]
        y[::89] = values[1]
        peak = max(peak, float(np.max(np.abs(np.concatenate([x, y])))))
        phase = np.mod(np.arange(n) * 0.02 + values[2] if math.isfinite(values[2]) else
                       np.arange(n) * 0.02, 2 * math.pi)
        h.core.on_probes(pack(k * n * 100000, np.arange(n) / FS, x, y, phase))
    bad_input = not all(math.isfinite(v) for v in values[:2])
    if bad_input:
        assert h.core.status.last is None
        assert 'malformed_non_finite' in h.core.faults.records
    else:
        # Either every window got a regime, or the DSP refused them with a named reason,
        # or the readings are beyond the probes' linear range (no window takes them).
        faults = h.core.faults.records
        assert h.core.status.windows > 0 or 'analysis_error' in faults or \
            'probe_clipped' in faults
        lim = 0.5 * h.cfg.probe_linear_range_m
        if 'probe_clipped' in faults:
            assert peak >= lim * (1 - 1e-9)
        else:
            assert not peak >= lim


def test_a_bug_inside_the_analysis_is_reported_and_the_detector_goes_on():
    """An unexpected exception in one window is a named fault, not the node's death."""
    omega = 0.4
    orbit, _, _ = rolling_orbit(omega)
    h = Harness(diagnostics_period_s=0.0)
    real = h.core.analyzer.analyze
    calls = {'n': 0}

    def flaky(*args, **kwargs):
        calls['n'] += 1
        if calls['n'] == 2:
            raise IndexError('index 64 is out of bounds for axis 0 with size 64')
        return real(*args, **kwargs)

    h.core.analyzer.analyze = flaky
    n = h.feed(stream(orbit, omega, 2.4576, noise_m=0.5e-6))
    assert calls['n'] >= 4 and n >= 3
    assert 'analysis_error' in h.core.faults.records
    assert any('IndexError' in text for _, text in h.logs)
    assert h.core.status.last.regime.value == 'pure_rolling'


@pytest.mark.parametrize('fs', [FS, 163840.0])
def test_epoch_stamps_at_a_high_rate_give_exact_windows(fs):
    """
    Epoch nanosecond stamps: windows analysed, not refused as non-uniform sampling.

    Float64 epoch seconds (~1.75e9 s) resolve only ~0.2 µs, about the sample step at
    163.84 kHz; the core's time base is the integer stamp plus each block's offsets.
    """
    omega = 0.4
    t0_ns = 1_750_000_000_123_456_789
    orbit, whirl_hz, _ = rolling_orbit(omega)
    h = Harness(sample_rate_hz=fs, window_length=16384, max_block_size=4096,
                diagnostics_period_s=0.0)
    n = h.feed(stream(orbit, omega, 16384 * 3 / fs, block=4096, fs=fs, t0_ns=t0_ns,
                      noise_m=0.5e-6))
    assert n >= 4 and h.core.faults.total() == 0
    v = h.values()
    assert v['regime'] == 'pure_rolling'
    assert float(v['whirl_frequency_hz']) == pytest.approx(whirl_hz, rel=0.01)
    # The whirl topic's window stamp is the exact integer stamp of a window's first sample.
    stamps = [int({kv.key: kv.value for kv in m.values}['window_stamp_ns'])
              for m in h.published('whirl')]
    hop = 16384 // 2
    assert stamps[:3] == [t0_ns + round(k * hop * 1e9 / fs) for k in range(3)]


def test_window_reports_its_detection_limit_and_runout_state():
    """Every window names the slips it cannot exclude; no runout vector by default."""
    omega = 0.4
    orbit, _, _ = rolling_orbit(omega)
    h = Harness(diagnostics_period_s=0.0)
    h.feed(stream(orbit, omega, 2.4576, noise_m=2e-6))
    v = h.values()
    limit = float(v['detection_limit_m_s'])
    assert 0.0 < limit < 0.05 * omega * FN * 2 * math.pi * 21.0 * E
    assert float(v['detection_limit_rel']) == pytest.approx(
        limit / (omega * FN * 2 * math.pi * 21.0 * E), rel=1e-6)
    assert 'cannot be excluded' in v['regime_statement']
    assert 'cannot be excluded' in h.status().message
    assert v['runout_compensation'] == 'off'


# ------------------------------------------------------------- deployment faults (issue 13)

def _dry_whip_error(h: Harness, seconds: float = 2.4576):
    """Feed exact dry whip until the status is ERROR; return the messages fed."""
    msgs = _good(seconds)
    h.feed(msgs)
    assert level(h.status()) == ERROR and 'sustained dry whip' in h.status().message
    return msgs


def test_diagnostics_keep_their_period_while_stale():
    """STALE, before data and after the stream stopped: one status per period, not per tick."""
    h = Harness(diagnostics_period_s=0.5, stale_timeout_s=1.0)
    for _ in range(100):             # 10 s of 0.1 s timer ticks before any block
        h.core.tick()
        h.clock.now += 0.1
    before = h.published('diagnostics')
    assert all(level(a.status[0]) == STALE for a in before)
    assert len(before) == 20         # every 0.5 s (the first at once)
    h.feed(_good(1.2288))
    n = len(h.published('diagnostics'))
    for _ in range(100):             # the stream stopped: STALE after 1 s, then 9 s more
        h.core.tick()
        h.clock.now += 0.1
    after = h.published('diagnostics')[n:]
    assert level(after[-1].status[0]) == STALE
    assert 19 <= len(after) <= 21    # the level change to STALE is published at once


def test_a_standing_error_is_not_lowered_by_a_gap():
    """Dry whip at ERROR, then blocks lost: still ERROR, both reasons in the message."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _dry_whip_error(h, 3.6864)
    h.feed(_good(0.1024, start=(len(msgs) + 3) * 1024))   # 3 blocks lost: a gap
    st_ = h.status()
    assert level(st_) == ERROR
    assert 'sustained dry whip' in st_.message and 'before the window restart' in st_.message
    assert 'stamp_gap' in st_.message
    assert h.values()['blocks_lost'] == '3'      # estimated from the stamp gap
    # The next windows continue the count of pure-rolling windows: ERROR throughout.
    h.feed(_good(1.2288, start=(len(msgs) + 4) * 1024))
    levels = [level(a.status[0]) for a in h.published('diagnostics')]
    assert levels[levels.index(ERROR):] == [ERROR] * (len(levels) - levels.index(ERROR))
    assert 'before the window restart' not in h.status().message


def test_a_parameter_change_keeps_the_verdict_until_the_next_window():
    """Dry whip at ERROR, then a run-time change of mu: ERROR held (never OK), then anew."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _dry_whip_error(h, 3.6864)
    h.core.reconfigure(replace(h.cfg, mu=0.25))
    h.core.tick()
    st_ = h.status()
    assert level(st_) == ERROR and 'sustained dry whip' in st_.message
    assert 'before the parameter change' in st_.message
    published = len(h.published('diagnostics'))
    h.feed(_good(1.2288, start=len(msgs) * 1024))
    levels = [level(a.status[0]) for a in h.published('diagnostics')[published:]]
    assert OK not in levels and levels[-1] == ERROR
    assert 'before the parameter change' not in h.status().message


def test_before_the_first_window_there_is_no_verdict():
    """Blocks arrive, the first window is not complete yet: STALE, not OK (no contact)."""
    h = Harness(diagnostics_period_s=0.0)
    assert h.feed(_good(0.2048)) == 0
    st_ = h.status()
    assert level(st_) == STALE and st_.message == 'waiting for the first complete window'


def test_a_verdict_change_at_the_same_level_is_logged():
    """An orbit over Danger holds ERROR; pure rolling that lasts into a dry whip is logged."""
    h = Harness(diagnostics_period_s=0.0, orbit_alert_ratio=0.5, orbit_danger_ratio=0.9,
                dry_whip_windows=3)
    h.feed(_good(2.4576))
    texts = [t for lv, t in h.logs if lv == ERROR]
    assert texts[0].startswith('status STALE -> ERROR: pure rolling')
    assert any(t.startswith('status ERROR: sustained dry whip') for t in texts)
    assert sum('sustained dry whip' in t for t in texts) == 1  # once, not every window


@pytest.mark.parametrize('detector_angles, warned', [
    ((45.0, 135.0), False), ((45.0, -45.0), True), ((135.0, 45.0), True)])
def test_a_mirrored_probe_pair_is_flagged_by_the_backward_1x(detector_angles, warned):
    """Unbalance whirls forward at 1X: seen backward for 5 windows, the layout is flagged."""
    omega = 0.3
    h = Harness(probe_x_angle_deg=detector_angles[0], probe_y_angle_deg=detector_angles[1],
                diagnostics_period_s=0.0)
    n = h.feed(stream(synchronous_orbit(omega, 0.6), omega, 2.4576, angles_deg=(45.0, 135.0),
                      noise_m=1e-6))
    assert n >= 8
    st_ = h.status()
    assert ('probe pair mirrored' in st_.message) == warned
    assert (level(st_) == WARN) == warned      # inside the clearance: OK unless flagged
    assert (int(h.values()['backward_1x_windows']) == n) == warned


def test_lost_blocks_are_counted_from_the_publisher_sequence():
    """With rclpy's message info, the count is the sequence numbers that never came."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(2.4576)
    kept = [k for k in range(len(msgs)) if k not in (5, 6, 7, 8, 15)]
    for k in kept:
        h.core.on_probes(msgs[k], {'publication_sequence_number': 100 + k})
        h.clock.now += 0.01
    assert h.values()['blocks_lost'] == '5'
    assert 'stamp_gap' in h.core.faults.records


def test_a_restarted_stream_after_stale_counts_no_loss():
    """A sim restart (sequence from 1 again, STALE in between) loses nothing."""
    h = Harness(diagnostics_period_s=0.0, stale_timeout_s=1.0)
    for k, m in enumerate(_good(1.2288)):
        h.core.on_probes(m, {'publication_sequence_number': k + 1})
    h.clock.now += 2.0
    h.core.tick()
    for k, m in enumerate(_good(1.2288, t0_ns=5_000_000_000)):
        h.core.on_probes(m, {'publication_sequence_number': k + 1})
    assert h.values()['blocks_lost'] == '0' and h.values()['regime'] == 'pure_rolling'


def test_two_publishers_are_a_fault_and_the_followed_stream_goes_on():
    """A second driver on probes: multiple_publishers; ERROR stays; its blocks dropped."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _dry_whip_error(h)
    h.graph = ['/sim', '/sim2']
    h.core.tick()
    st_ = h.status()
    assert level(st_) == ERROR and 'multiple_publishers' in st_.message
    assert '2 publishers on probes (/sim, /sim2)' in st_.message
    assert h.values()['probe_publishers'] == '2'
    # Both streams interleaved: the second one's stamps are 0.35 s off the first one's.
    first = _good(2.4576, start=len(msgs) * 1024)
    other = _good(2.4576, t0_ns=350_000_000, start=len(msgs) * 1024)
    windows, dropped = h.core.status.windows, h.core.dropped
    for a, b in zip(first, other):
        h.feed([a, b])
    assert h.core.dropped - dropped == len(other)
    assert h.core.status.windows - windows >= 4     # the followed stream is analysed
    assert h.core.resets == 1                       # no restart from the interleaving
    st_ = h.status()
    assert level(st_) == ERROR and 'sustained dry whip' in st_.message
    assert 'multiple_publishers' in st_.message and 'dropped' in st_.message
    assert all(level(a.status[0]) == ERROR for a in h.published('diagnostics')[-20:])
    assert h.values()['blocks_lost'] == '0'


def test_interleaved_sequence_numbers_of_two_publishers_are_no_loss():
    """Two publishers' numbers interleave (1000, 50, 1001, 51, ...): nothing is lost."""
    h = Harness(diagnostics_period_s=0.0)
    first, other = _good(1.2288), _good(1.2288, t0_ns=350_000_000)
    h.graph = ['/sim', '/sim2']
    h.core.tick()
    for k, (a, b) in enumerate(zip(first[:6], other[:6])):
        h.core.on_probes(a, {'publication_sequence_number': 1000 + k})
        h.core.on_probes(b, {'publication_sequence_number': 50 + k})
    h.graph = ['/sim']               # the second one left
    h.core.tick()
    for k, a in enumerate(first[6:]):
        h.core.on_probes(a, {'publication_sequence_number': 1006 + k})
    assert h.values()['blocks_lost'] == '0'
    assert h.core.dropped == 6 and h.values()['regime'] == 'pure_rolling'


def test_a_block_in_another_frame_is_refused():
    """header.frame_id other than rotor_probe_plane: ERROR malformed_frame_id, dropped."""
    h = Harness(diagnostics_period_s=0.0)
    msgs = _good(1.2288)
    h.feed(msgs[:4])
    base = pack(4 * 1024 * 100_000, np.arange(1024) / FS, np.zeros(1024), np.zeros(1024),
                np.zeros(1024), frame_id='base_link')
    assert h.core.on_probes(base) == 0 and h.core.dropped == 1
    st_ = h.status()
    assert level(st_) == ERROR and 'malformed_frame_id' in st_.message
    assert "'base_link'" in st_.message and "'rotor_probe_plane'" in st_.message


def test_fault_texts_write_numbers_plainly():
    """A NaN sample is named as 'nan', never as a NumPy repr."""
    h = Harness(diagnostics_period_s=0.0)
    x = np.zeros(1024)
    x[7] = np.nan
    h.core.on_probes(pack(0, np.arange(1024) / FS, x, np.zeros(1024), np.zeros(1024)))
    st_ = h.status()
    assert 'x[7] is nan' in st_.message and 'np.' not in st_.message
    assert not any('np.' in kv.value for kv in st_.values)


def test_while_compiling_the_status_says_starting_at_its_period():
    """Before it listens, the detector reports 'starting: compiling analysis code' (STALE)."""
    h = Harness(diagnostics_period_s=0.5)
    h.core.starting_since = h.clock.now
    for _ in range(30):              # 3 s of ticks
        h.core.tick()
        h.clock.now += 0.1
    arrays = h.published('diagnostics')
    assert len(arrays) == 6
    for a in arrays:
        assert level(a.status[0]) == STALE
        assert a.status[0].message.startswith('starting: compiling analysis code')
    h.core.started()
    assert 'no probe data received yet' in h.status().message


def test_an_unusable_recording_path_names_rerun_path(tmp_path):
    """rerun_path under a regular file: ConfigError for rerun_path, not rerun_mode."""
    blocker = tmp_path / 'file'
    blocker.write_text('')
    cfg = DetectorConfig(rerun_mode='save', rerun_path=str(blocker / 'rec.rrd'))
    with pytest.raises(ConfigError, match='^rerun_path: cannot start Rerun'):
        DetectorCore(cfg, lambda t, m: None, lambda lvl, txt: None)


@pytest.mark.slow
def test_warm_up_compiles_everything_the_analysis_needs():
    """After DetectorCore.warm_up, windows of the sim's regimes compile nothing more."""
    before, after = signatures_before_and_after("""
        from rotor_monitor.detector.core import DetectorCore
        from rotor_monitor.detector.params import DetectorConfig
        from rotor_monitor.interface.probe_stream import ProbeBlock
        from rotor_monitor.viz import RerunLogger
        from rotor_monitor.sim.core import SimCore
        from rotor_monitor.sim.params import SimConfig
        # The sim's streams first (its own compile is not the detector's business).
        streams = []
        for params in ({}, {'speed_rpm': 4800.0, 'mu': 0.3}, {'speed_rpm': 3000.0,
                       'initial_whirl': 'forward'}, {'speed_rpm': 600.0, 'mu': 0.05}):
            sim, blocks = SimCore(SimConfig(**params, rate_factor=0.0)), []
            for _ in range(8):
                b = sim.next_block()
                rows = b.rows.copy()
                t = b.stamp_ns * 1e-9 + rows[:, 0]
                blocks.append(ProbeBlock(b.stamp_ns, rows[:, 0], t, rows[:, 1], rows[:, 2],
                                         rows[:, 3]))
            streams.append(blocks)
        core = DetectorCore(DetectorConfig(rerun_mode='off'), lambda t, m: None,
                            lambda lvl, txt: None, rerun=RerunLogger('off'))
        core.warm_up()
    """, """
        regimes = set()
        for blocks in streams:
            core.checker.reset()
            for blk in blocks:
                core.take_block(blk, 0.0)
            regimes.add(core.status.last.regime.value)
        assert len(regimes) >= 3, regimes
    """)
    theirs = ('rotor_monitor.sim.', 'rotor_monitor.core.')
    before = {k: v for k, v in before.items() if not k.startswith(theirs)}
    after = {k: v for k, v in after.items() if k in before}
    compiled = {name for name, sigs in before.items() if sigs}
    assert len(compiled) >= 3 and all(n.startswith('rotor_monitor.dsp.') for n in compiled)
    assert after == before


@pytest.mark.slow
def test_warm_up_compiles_what_the_rerun_logger_needs(tmp_path):
    """With Rerun saving, the strip charts' batches after warm_up compile nothing more."""
    before, after = signatures_before_and_after(f"""
        import numpy as np
        from rotor_monitor.detector.core import DetectorCore
        from rotor_monitor.detector.params import DetectorConfig
        cfg = DetectorConfig(rerun_mode='save', rerun_path={str(tmp_path / 'w.rrd')!r},
                             friction_estimation=False)
        core = DetectorCore(cfg, lambda t, m: None, lambda lvl, txt: None)
        core.warm_up()
    """, """
        t = np.arange(1 << 17) / 1e4
        core.rerun.log_block(t, np.sin(t), np.cos(t), np.mod(t, 6.0))
        core.rerun.flush_columns()
        core.close()
    """)
    name = 'rotor_monitor.viz.strips._extreme_rows'
    assert before[name] and after[name] == before[name]


def test_a_long_analysis_is_no_stale_stream():
    """A window that holds the executor for longer than stale_timeout_s: no false STALE."""
    h = Harness(diagnostics_period_s=0.0, stale_timeout_s=2.0)
    real = h.core.analyzer.analyze

    def slow(*args, **kwargs):
        h.clock.now += 30.0          # e.g. a compile on the first window
        return real(*args, **kwargs)

    h.core.analyzer.analyze = slow
    h.feed(_good(0.4096))            # one window
    h.core.tick()
    assert level(h.status()) != STALE and h.values()['stream'] == 'ok'
    assert not any('stale' in text for _, text in h.logs)
