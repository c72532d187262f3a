"""
Live and offline give the same answers: one simulated run, analysed both ways.

The sim and the detector run as OS processes over DDS (as ``ros2 run`` starts them, in a
domain reserved for the test, reliable QoS with deep queues); an in-process
:class:`TopicRecorder` records ``/probes``, ``/rotor_state`` and the detector's outputs
(``/whirl`` per window, ``/diagnostics``) into one bag with the project's writer.  Then
``rotor-monitor analyze`` runs on the bag, and every window the live detector reported
must have the same numbers in the offline report.
"""

import json
import signal
import subprocess
import sys
import time

import pytest

from rotor_monitor.bag.reader import MessageStream, open_bag
from rotor_monitor.bag.recorder import TopicRecorder
from rotor_monitor.core.cli import main
from rotor_monitor.demo.processes import child_env, NodeProcess, resolve_executable
from rotor_monitor.demo.run import ros_args
from test_bag_analyze import read_rows  # noqa: I100, I201 - the test module beside this

pytestmark = [pytest.mark.slow, pytest.mark.e2e]
MACHINE = 'bag_rotor'
WINDOW = 4096
FS = 10000.0


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_live_detector_and_analyze_of_its_recording_agree(ros_domain_id, tmp_path, capsys):
    """A run-up into dry whip: per-window whirl and regime equal live and offline."""
    env = child_env(ros_domain_id)
    # Compile (or load) the installed package's JIT code first, as the demo does.
    subprocess.run([sys.executable, '-c', 'from rotor_monitor.demo.run import warm_up; warm_up()'],
                   env=env, cwd='/', check=True, timeout=600)
    common = {'machine_name': MACHINE, 'mu': 0.3, 'reliable': True, 'qos_depth': 1000}
    det = NodeProcess(resolve_executable('detector'),
                      ros_args(dict(common, rerun_mode='off', diagnostics_period_s=0.1)),
                      env, tmp_path / 'detector.log')
    # Subscribed before the sim starts (fewer blocks lost to discovery).
    recorder = TopicRecorder(str(tmp_path / 'live'), ['/probes', '/rotor_state', '/whirl',
                                                      '/diagnostics'], ros_domain_id,
                             types={'/probes': 'sensor_msgs/msg/PointCloud2',
                                    '/rotor_state': 'sensor_msgs/msg/JointState'})
    sim = None
    try:
        deadline = time.monotonic() + 60.0
        while '/whirl' not in recorder.subscribed():
            assert det.running(), det.output()
            assert time.monotonic() < deadline, 'the detector did not come up'
            time.sleep(0.1)
        sim = NodeProcess(resolve_executable('sim'), ros_args(dict(
            common, profile='ramp', ramp_start_rpm=2400.0, ramp_end_rpm=4200.0,
            ramp_rate_rpm_per_s=150.0, rate_factor=1.0, duration_s=12.0)), env,
            tmp_path / 'sim.log')
        deadline = time.monotonic() + 120.0
        while sim.running():
            assert time.monotonic() < deadline, 'the sim did not finish'
            time.sleep(0.2)
        assert sim.stop(signal.SIGINT) == 0, sim.output()
        # Wait until the detector has reported its last window (none for 3 s).
        deadline = time.monotonic() + 120.0
        last, quiet_since = -1, time.monotonic()
        while time.monotonic() - quiet_since < 3.0:
            assert det.running(), det.output()
            assert time.monotonic() < deadline, (recorder.counts, det.output())
            if recorder.counts['/whirl'] != last:
                last, quiet_since = recorder.counts['/whirl'], time.monotonic()
            time.sleep(0.2)
    finally:
        if sim is not None and sim.running():
            sim.kill()
        code = det.stop(signal.SIGINT)
        recorder.close()
    assert code == 0, det.output()

    info = open_bag(tmp_path / 'live')
    live_whirl = {}
    live_status = {}
    for m in MessageStream(info, ['/whirl', '/diagnostics']):
        if m.topic == '/whirl':
            v = _values(m.value)
            live_whirl[int(v['window_stamp_ns'])] = v
        else:
            for st in m.value.status:
                v = _values(st)
                if st.hardware_id == MACHINE and v.get('regime') and \
                        st.name.startswith('detector'):
                    live_status[float(v['window_stamp_s'])] = v
    assert len(live_whirl) > 30

    assert main(['analyze', str(tmp_path / 'live'), '-o', str(tmp_path / 'r.csv'),
                 '--no-rerun', '--json', '-p', 'mu=0.3', '-p', f'machine_name={MACHINE}']) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary['faults'] == {}, summary['faults']
    rows = read_rows(tmp_path / 'r.csv')
    # Window stamps: the first sample's [ns] live, the last one's [s] offline; at epoch
    # stamps a float second resolves ~0.2 us, so they are matched within 10 us.
    live_by_us = {round(ns / 1e4): ns for ns in live_whirl}
    by_first = {}
    for r in rows:
        ns = (r['stamp_s'] - (WINDOW - 1) / FS) * 1e9
        key = next((live_by_us[k] for k in (round(ns / 1e4) + d for d in (0, -1, 1))
                    if k in live_by_us and abs(live_by_us[k] - ns) < 1e4), None)
        if key is not None:
            by_first[key] = r
    common_stamps = sorted(by_first)
    # The sim publishes from its start, so the detector and the recorder may each lose a
    # few first blocks to discovery (as `ros2 bag record` does); the windows both have
    # are the same samples (windows hop by one block) and must give the same numbers.
    assert len(common_stamps) > 25, (len(by_first), len(live_whirl))
    for stamp in common_stamps:
        r, w = by_first[stamp], live_whirl[stamp]
        for key in ('speed_rpm', 'whirl_frequency_hz', 'backward_forward_ratio',
                    'forward_1x_m', 'backward_1x_m'):
            assert float(w[key]) == pytest.approx(r[key], rel=1e-12), (stamp, key)
    matched = 0
    for r in rows:
        v = live_status.get(r['stamp_s'])  # both are repr of the same float
        if v is None:
            continue
        matched += 1
        assert v['regime'] == r['regime']
        assert float(v['tau_rel']) == r['tau_rel'] and float(v['confidence']) == r['confidence']
    assert matched > 10
    # Stick-slip up to about 3100 rpm (4.7 s), then dry whip: both compared.
    assert {r['regime'] for r in rows} >= {'stick_slip', 'pure_rolling'}
