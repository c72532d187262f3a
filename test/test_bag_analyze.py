"""
``rotor-monitor analyze``: recorded bags give the detector's answers and the sim's truth.

* round trip: ``record-sim`` then ``analyze`` against the sim's exact ground truth, on
  the default machine and on another one (f_n, rate, probes, noise, runout);
* the report equals what the detector core computes from the very messages the sim
  built (no bag in between), row for row;
* a bag written by an independent writer (``mcap_ros2.writer`` with its own schema text,
  zstd chunks, one .mcap file without metadata.yaml) with exactly known signals: a
  forward 1X circle of known amplitude and phase, and exact pure rolling;
* the friction columns: the detector's estimate for each window, read back from CSV and
  Parquet, against the status the core publishes and the sim's true mu.
"""

import csv
import json
import math
from pathlib import Path

from mcap_ros2.writer import Writer as McapRos2Writer
import numpy as np
import pytest

from rotor_monitor.bag.analyze import BagAnalysis
from rotor_monitor.bag.cli import ReportFile
from rotor_monitor.bag.reader import BagMessage, MessageStream, open_bag
from rotor_monitor.bag.report_row import COLUMN_TYPES, COLUMNS, probe_1x, row_values
from rotor_monitor.bag.sim_recording import record_sim, SimBlocks
from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.cli import main
from rotor_monitor.demo.recording import recording_contents
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.sim.params import SimConfig
from support.signals import (  # noqa: I100, I201 - the tests' helpers
    E, FN, rolling_orbit, stream, synchronous_orbit)

#: How a CSV field reads back, by the column's type ('' is an undefined value).
PARSE = {'str': str, 'float': float, 'int': lambda v: int(v) if v else None,
         'bool': lambda v: {'True': True, 'False': False}[v] if v else None}


def read_rows(path):
    """Rows of a CSV report, each column as its type."""
    with open(path, newline='') as f:
        return [{k: PARSE[COLUMN_TYPES[k]](v) for k, v in r.items()}
                for r in csv.DictReader(f)]


def timed(name):
    """
    Whether a column depends on the wall clock: the friction estimate's.

    The estimator runs in its own thread and a row holds its latest estimate then (as
    /diagnostics does live), so two runs differ in how far it had got;
    test_friction_columns_are_the_detectors_estimate fixes that moment.
    """
    return name.startswith('friction_')


def analyze(bag, tmp_path, *args, name='report.csv'):
    """Run the CLI in process; return the report's path."""
    out = tmp_path / name
    code = main(['analyze', str(bag), '-o', str(out), '--json', *args])
    assert code == 0
    return out


def run_json(capsys, bag, tmp_path, *args, name='report.csv'):
    """Run analyze with --json; return (summary, rows of a CSV report or its path)."""
    out = analyze(bag, tmp_path, *args, name=name)
    summary = json.loads(capsys.readouterr().out)
    return summary, (read_rows(out) if out.suffix == '.csv' else out)


def test_round_trip_dry_whip_matches_the_sims_truth(tmp_path, capsys):
    """Fig. 3 machine (4800 rpm, mu 0.3): pure rolling, backward whirl, ERROR, as the truth."""
    bag = tmp_path / 'whip'
    assert main(['record-sim', str(bag), '--duration', '6', '-q', '--start-ns', '0',
                 '-p', 'speed_rpm=4800.0', '-p', 'mu=0.3']) == 0
    capsys.readouterr()
    # The Danger setpoint out of reach: this checks the regime rule (ERROR once the pure
    # rolling is sustained), not the orbit-size trip.
    summary, rows = run_json(capsys, bag, tmp_path, '-p', 'mu=0.3', '-p',
                             'orbit_danger_ratio=100', '--rerun', str(tmp_path / 'whip.rrd'))
    assert summary['faults'] == {} and summary['blocks'] == 30
    truth = summary['truth_segments']
    assert [s['regime'] for s in truth] == ['pure_rolling']
    assert [s['regime'] for s in summary['segments']] == ['pure_rolling']
    assert summary['agreement'] == 1.0
    assert len(rows) == summary['windows'] == 29  # hop 2048 of windows of 4096
    truth_whirl = SimBlocks(SimConfig(speed_rpm=4800.0, mu=0.3)).step()
    whirl_hz = float({kv.key: kv.value for kv in truth_whirl.messages[2][1].values}
                     ['whirl_hz'])
    for k, r in enumerate(rows):
        assert r['speed_rpm'] == pytest.approx(4800.0, rel=1e-6)
        assert r['whirl_direction'] == 'backward' and r['tau_rel'] == 1.0
        assert r['whirl_frequency_hz'] == pytest.approx(whirl_hz, rel=0.02)
        assert r['level'] == ('ERROR' if k >= 2 else 'WARN')
        assert r['backward_forward_ratio'] > 10
    assert 'sustained dry whip' in rows[-1]['status']
    # The recording carries the live detector's views.
    contents = recording_contents(tmp_path / 'whip.rrd')
    for entity in ('/orbit/unfiltered', '/traces/probes', '/regime/stats',
                   '/speed/rotor', '/kinematics/vrel'):
        assert any(e.endswith(entity.lstrip('/')) for e in contents), (entity, contents)


@pytest.mark.parametrize('machine', [
    {},  # the paper's Fig. 6 case, stick-slip at 2400 rpm
    {'natural_frequency_hz': 60.0, 'sample_rate_hz': 6000.0, 'probe_x_angle_deg': 0.0,
     'probe_y_angle_deg': 90.0, 'noise_m_rms': 3e-6, 'runout_m': 2e-6, 'block_size': 1500},
])
def test_round_trip_stick_slip_on_two_machines(tmp_path, capsys, machine):
    """Stick-slip: regime and tau_rel per window against the truth of the same instants."""
    sim_params = [f'{k}={v}' for k, v in machine.items()]
    det_params = [f'{k}={v}' for k, v in machine.items()
                  if k not in ('noise_m_rms', 'runout_m', 'block_size')]
    bag = tmp_path / 'ss'
    args = ['record-sim', str(bag), '--duration', '12', '-q', '--start-ns', '0']
    for p in sim_params:
        args += ['-p', p]
    assert main(args) == 0
    capsys.readouterr()
    dargs = ['--no-rerun']
    for p in det_params:
        dargs += ['-p', p]
    summary, rows = run_json(capsys, bag, tmp_path, *dargs)
    assert summary['faults'] == {}
    assert [s['regime'] for s in summary['truth_segments']] == ['stick_slip']
    assert summary['agreement'] >= 0.9
    # The truth's exact sticking fraction over the last period (tau_rel of the sim).
    cfg = SimConfig(**machine)
    src = SimBlocks(cfg)
    for _ in src.blocks(12.0):
        pass
    exact = src.sim.tau_rel_last_period
    late = [r for r in rows if r['t_s'] > 4.0]
    assert late and all(r['regime'] == 'stick_slip' for r in late)
    assert np.median([r['tau_rel'] for r in late]) == pytest.approx(exact, abs=0.05)
    rpm = cfg.speed_rpm
    assert all(r['speed_rpm'] == pytest.approx(rpm, rel=1e-6) for r in rows)


def test_the_report_equals_the_core_fed_the_sims_own_messages(tmp_path, capsys):
    """Reading the bag changes nothing: same rows as the core fed the rclpy messages."""
    cfg = SimConfig(profile='ramp', ramp_start_rpm=2400.0, ramp_end_rpm=4000.0,
                    ramp_rate_rpm_per_s=300.0, mu=0.3)
    bag = tmp_path / 'ramp'
    record_sim(cfg, str(bag), 8.0)
    _, rows = run_json(capsys, bag, tmp_path, '-p', 'mu=0.3', '--no-rerun')
    direct = []
    analysis = BagAnalysis(DetectorConfig(mu=0.3, rerun_mode='off'), direct.append)
    src = SimBlocks(cfg)
    for block in src.blocks(8.0):
        sent = src.stamp_ns(src.sample_index)
        for topic, msg in block.messages:
            analysis.feed(BagMessage(topic, 0, sent, sent, msg, None, 0))
    assert len(direct) == len(rows) > 30
    for r, d in zip(rows, direct):
        for name, value in zip(COLUMNS, row_values(d)):
            if timed(name):
                continue
            if isinstance(value, float):
                assert r[name] == value or (math.isnan(r[name]) and math.isnan(value)), name
            else:
                assert r[name] == value, name


# ------------------------------------------------------------ an independent writer

#: Definitions written by hand for this test: no comments, another dependency order.
POINTCLOUD2_DEF = """std_msgs/Header header
uint32 height
uint32 width
sensor_msgs/PointField[] fields
bool is_bigendian
uint32 point_step
uint32 row_step
uint8[] data
bool is_dense
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8=1
uint8 UINT8=2
uint8 INT16=3
uint8 UINT16=4
uint8 INT32=5
uint8 UINT32=6
uint8 FLOAT32=7
uint8 FLOAT64=8
string name
uint32 offset
uint8 datatype
uint32 count
"""
JOINTSTATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


def as_dict(msg):
    """Return a probe block as a plain dict, as an independent producer would hold it."""
    return {'header': {'stamp': {'sec': msg.header.stamp.sec,
                                 'nanosec': msg.header.stamp.nanosec},
                       'frame_id': msg.header.frame_id},
            'height': msg.height, 'width': msg.width,
            'fields': [{'name': f.name, 'offset': f.offset, 'datatype': f.datatype,
                        'count': f.count} for f in msg.fields],
            'is_bigendian': msg.is_bigendian, 'point_step': msg.point_step,
            'row_step': msg.row_step, 'data': bytes(msg.data), 'is_dense': msg.is_dense}


def write_independent(path, blocks, speed_rad_s, probes_topic='/probes'):
    """Write blocks and rotor states with mcap_ros2's own writer (zstd chunks)."""
    with open(path, 'wb') as f:
        w = McapRos2Writer(f)
        pc = w.register_msgdef('sensor_msgs/msg/PointCloud2', POINTCLOUD2_DEF)
        js = w.register_msgdef('sensor_msgs/msg/JointState', JOINTSTATE_DEF)
        for msg in blocks:
            t = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            w.write_message(probes_topic, pc, as_dict(msg), log_time=t + 10**8)
            w.write_message('/rotor_state', js, {
                'header': {'stamp': {'sec': msg.header.stamp.sec,
                                     'nanosec': msg.header.stamp.nanosec},
                           'frame_id': 'rotor_probe_plane'},
                'name': ['rotor'], 'position': [0.0], 'velocity': [speed_rad_s],
                'effort': []}, log_time=t + 10**8)
        w.finish()


def test_an_independent_writers_forward_1x_circle(tmp_path, capsys):
    """No contact, forward 1X circle R = 0.5 e at 0.5 rad: amplitude and phase per probe."""
    omega, radius = 0.3, 0.5
    blocks = stream(synchronous_orbit(omega, radius), omega, 4.096, block=2048,
                    t0_ns=1_000_000_000)
    path = tmp_path / 'other.mcap'
    write_independent(path, blocks, omega * 2 * math.pi * FN)
    summary, rows = run_json(capsys, path, tmp_path, '--no-rerun')
    assert summary['faults'] == {} and summary['blocks'] == len(blocks)
    assert len(rows) == summary['windows'] > 5
    fwd = E * radius * complex(math.cos(0.5), math.sin(0.5))  # z = F e^{iθ}, θ(0) = 0
    for r in rows:
        assert r['regime'] == 'no_contact' and r['level'] == 'OK'
        assert r['speed_rpm'] == pytest.approx(omega * FN * 60.0, rel=1e-9)
        assert r['whirl_direction'] == 'forward'
        assert r['forward_1x_m'] == pytest.approx(E * radius, rel=1e-6)
        assert r['backward_1x_m'] < 1e-6 * E
        assert r['forward_1x_phase_deg'] == pytest.approx(math.degrees(0.5), abs=1e-4)
        for probe, angle in (('x', 45.0), ('y', 135.0)):
            # d = Re(F e^{iθ} e^{-ia}) = |F| cos(θ + 0.5 - a): the peak is at θ = a - 0.5.
            lag = (angle - math.degrees(0.5)) % 360.0
            assert r[f'probe_{probe}_1x_m'] == pytest.approx(E * radius, rel=1e-6)
            assert r[f'probe_{probe}_1x_phase_deg'] == pytest.approx(lag, abs=1e-4)
    amp, lag = probe_1x(fwd, 0j, math.radians(45.0))
    assert lag == pytest.approx(45.0 - math.degrees(0.5))


def test_an_independent_writers_exact_dry_whip(tmp_path, capsys):
    """Exact pure rolling from a third-party bag: pure_rolling, tau_rel 1, ERROR."""
    omega = 0.4
    orbit, whirl_hz, _ = rolling_orbit(omega)
    blocks = stream(orbit, omega, 3.072, block=1024, t0_ns=0)
    path = tmp_path / 'whip.mcap'
    write_independent(path, blocks, omega * 2 * math.pi * FN, probes_topic='probes')
    summary, rows = run_json(capsys, path, tmp_path, '--no-rerun', '--probes-topic', 'probes')
    assert summary['faults'] == {}
    assert rows and all(r['regime'] == 'pure_rolling' and r['tau_rel'] == 1.0 for r in rows)
    assert rows[-1]['level'] == 'ERROR'
    assert all(r['whirl_frequency_hz'] == pytest.approx(whirl_hz, rel=1e-3) for r in rows)


def test_parquet_report_holds_the_csv_rows(tmp_path, capsys):
    """The same analysis as Parquet reads back to the same values."""
    pq = pytest.importorskip('pyarrow.parquet')
    omega = 0.3
    path = tmp_path / 'p.mcap'
    write_independent(path, stream(synchronous_orbit(omega, 0.5), omega, 2.048,
                                   block=2048), omega * 2 * math.pi * FN)
    _, rows = run_json(capsys, path, tmp_path, '--no-rerun')
    _, out = run_json(capsys, path, tmp_path, '--no-rerun', name='r.parquet')
    table = pq.read_table(str(out)).to_pylist()
    assert list(table[0]) == list(COLUMNS) and len(table) == len(rows)
    assert [{k: v for k, v in r.items() if not timed(k)} for r in table] == \
        [{k: v for k, v in r.items() if not timed(k)} for r in rows]


def test_text_summary_names_the_segments(tmp_path, capsys):
    """Without --json: the regime table (the demo's layout) and the outputs."""
    omega = 0.3
    path = tmp_path / 't.mcap'
    write_independent(path, stream(synchronous_orbit(omega, 0.5), omega, 2.048,
                                   block=2048), omega * 2 * math.pi * FN)
    assert main(['analyze', str(path), '-o', str(tmp_path / 'x.csv'), '--no-rerun',
                 '-q']) == 0
    out = capsys.readouterr().out
    assert 'no_contact' in out and 'reports' in out and 'Input faults: none' in out
    assert Path(tmp_path / 'x.csv').is_file()


# ------------------------------------------------------------ the friction columns

class FrozenEstimate:
    """
    The detector's friction tracker, its latest estimate fixed between two messages.

    The estimator runs in its own thread; this waits for it before each message (every
    earlier window and core column in) and holds that snapshot while the core analyses
    the message, so the row and the /diagnostics status read the same estimate.
    """

    def __init__(self, tracker):
        """Wrap the core's tracker."""
        self.tracker = tracker
        self.latest = tracker.latest

    def freeze(self):
        """Wait for the estimator, then hold its snapshot."""
        assert self.tracker.sync(120.0)
        self.latest = self.tracker.latest

    def __getattr__(self, name):
        """Everything else is the tracker's (submit_window, configure, sync, close)."""
        return getattr(self.tracker, name)


def test_friction_columns_are_the_detectors_estimate(tmp_path):
    """
    Stick-slip at 2400 rpm, true mu 0.2, typed 0.35: the report's friction columns.

    Read back from CSV and Parquet they equal the friction_* and mu_* key/values of the
    status the core would publish for the same window, the estimate holds exactly the
    windows before the current block, its interval contains the sim's true mu, and its
    Omega_c interval contains Eq. (19) at the true mu.
    """
    pq = pytest.importorskip('pyarrow.parquet')
    sim = SimConfig()
    assert sim.mu == 0.2 and sim.profile == 'constant'
    bag = tmp_path / 'stick'
    record_sim(sim, str(bag), 24.0, topics=['/probes', '/rotor_state'])
    cfg = DetectorConfig(rerun_mode='off', mu=0.35)
    csv_path, pq_path = tmp_path / 'f.csv', tmp_path / 'f.parquet'
    files = [ReportFile(csv_path), ReportFile(pq_path)]
    published, windows_before = [], []

    def on_row(row):
        for f in files:
            f.add(row)
        st = analysis.core.current_status(analysis.now)
        published.append(dict(st.values))
        windows_before.append(blocks_windows[0])

    analysis = BagAnalysis(cfg, on_row)
    # The tracker's owner: the core, or its window pipeline once the core is split.
    owner = getattr(analysis.core, 'pipeline', analysis.core)
    frozen = owner.friction = FrozenEstimate(owner.friction)
    blocks_windows = [0]
    for msg in MessageStream(open_bag(bag), analysis.topics):
        if msg.topic == '/probes':
            frozen.freeze()
            blocks_windows[0] = analysis.windows
        analysis.feed(msg)
    owner.friction = frozen.tracker
    analysis.close()
    for f in files:
        f.close()
    rows = read_rows(csv_path)
    assert pq.read_table(str(pq_path)).to_pylist() == rows
    assert len(rows) == len(published) > 100
    for r, kv, before in zip(rows, published, windows_before):
        assert r['mu_source'] == kv['mu_source'] and r['mu_used'] == float(kv['mu_used'])
        assert r['friction_windows'] == int(kv['friction_windows']) == before
        for name in ('mu', 'mu_lo', 'mu_hi', 'mu_min', 'mu_max', 'gamma', 'omega_c_rpm',
                     'speed_ratio', 'speed_ratio_lo', 'speed_ratio_hi', 'rpm_to_omega_c',
                     'rpm_to_omega_c_lo', 'rpm_to_omega_c_hi', 'p_whip_possible'):
            key = f'friction_{name}'
            assert r[key] == float(kv[key]), key
        for name in ('mu_lower_bounded', 'mu_upper_bounded'):
            assert r[f'friction_{name}'] == (kv[f'friction_{name}'] == 'true'), name
        assert r['friction_pending_columns'] == int(kv['friction_pending_columns'])
        assert r['friction_mu_lo'] <= r['friction_mu'] <= r['friction_mu_hi']
    # Once bounded on both sides (the core columns of 2400 rpm in): the truth is inside,
    # and the model check takes the estimate instead of the wrong typed 0.35.
    bounded = [r for r in rows if r['friction_mu_lower_bounded']
               and r['friction_mu_upper_bounded']]
    assert len(bounded) > len(rows) // 2
    m = cfg.model
    oc_true = cfg.scale.speed_rpm(float(critical_speed(sim.mu, m.beta, m.zeta, m.gamma,
                                                       m.r0, m.rd)))
    for r in bounded:
        assert r['friction_mu_lo'] <= sim.mu <= r['friction_mu_hi']
        assert r['friction_omega_c_lo_rpm'] <= oc_true <= r['friction_omega_c_hi_rpm']
        assert r['mu_source'] == 'estimate' and r['mu_used'] == r['friction_mu']
    final = analysis.final_friction
    assert final.windows == len(rows) and final.mu_lo <= sim.mu <= final.mu_hi


def test_a_final_estimate_not_done_in_time_is_a_warning(tmp_path, capsys, monkeypatch):
    """The wait for the estimator's last windows is bounded: past it, a warning, no estimate."""
    import rotor_monitor.bag.analyze as analyze_module
    monkeypatch.setattr(analyze_module, 'FINAL_ESTIMATE_TIMEOUT_S', -1.0)  # never waits
    omega = 0.3
    path = tmp_path / 'w.mcap'
    write_independent(path, stream(synchronous_orbit(omega, 0.5), omega, 2.048,
                                   block=2048), omega * 2 * math.pi * FN)
    summary, rows = run_json(capsys, path, tmp_path, '--no-rerun')
    assert rows and summary['friction'] is None
    assert any('no final estimate' in w for w in summary['warnings']), summary['warnings']
    monkeypatch.undo()
    summary, _ = run_json(capsys, path, tmp_path, '--no-rerun', name='again.csv')
    assert summary['friction']['windows'] == len(rows)
    assert not any('no final estimate' in w for w in summary['warnings'])
