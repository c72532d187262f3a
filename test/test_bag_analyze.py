"""
``rotor-monitor analyze``: recorded bags give the detector's answers and the sim's truth.

* round trip: ``record-sim`` then ``analyze`` against the sim's exact ground truth, on
  the default machine and on another one (f_n, rate, probes, noise, runout);
* the report equals what the detector core computes from the very messages the sim
  built (no bag in between), row for row;
* a bag written by an independent writer (``mcap_ros2.writer`` with its own schema text,
  zstd chunks, one .mcap file without metadata.yaml) with exactly known signals: a
  forward 1X circle of known amplitude and phase, and exact pure rolling.
"""

import csv
import json
import math
from pathlib import Path

from mcap_ros2.writer import Writer as McapRos2Writer
import numpy as np
import pytest

from rotor_monitor.bag.analyze import BagAnalysis, COLUMNS, probe_1x, row_values
from rotor_monitor.bag.reader import BagMessage
from rotor_monitor.bag.sim_recording import record_sim, SimBlocks
from rotor_monitor.core.cli import main
from rotor_monitor.demo.recording import recording_contents
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.sim.params import SimConfig
from support.signals import (  # noqa: I100, I201 - the tests' helpers
    E, FN, rolling_orbit, stream, synchronous_orbit)

TEXT = ('regime', 'regime_reason', 'whirl_direction', 'level', 'status')


def read_rows(path):
    """Rows of a CSV report, numbers as floats."""
    with open(path, newline='') as f:
        return [{k: (v if k in TEXT else float(v)) for k, v in r.items()}
                for r in csv.DictReader(f)]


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
    assert table == rows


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
