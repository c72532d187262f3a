# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The detector as a ROS node: topics over DDS, parameters at start-up and run time, exits.

In-process tests use a private rclpy context; the signal tests start scripts/detector as
a separate process (as ``ros2 run`` would) and feed it from this process over DDS.
"""

import signal
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rotor_monitor.demo import verify_recording
from rotor_monitor.detector.node import (ConfigError, DetectorNode, DiagnosticArray,
                                         DiagnosticStatus, main)
from rotor_monitor.interface.messages import PointCloud2
from rotor_monitor.viz import RerunLogger
from support.node_harness import (  # noqa: I100, I201 - the tests' helpers
    kill_if_running, read_until, spin_until, start_node)
from support.signals import rolling_orbit, stream


def make_detector(context, executor, **params):
    """Create the node with overrides, Rerun off, reliable deep queues."""
    params.setdefault('reliable', True)
    params.setdefault('qos_depth', 1000)
    params.setdefault('diagnostics_period_s', 0.0)
    node = DetectorNode('detector', rerun=RerunLogger('off'), context=context,
                        parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


class Rig:
    """A publisher of probe blocks and a collector of the detector's outputs."""

    def __init__(self, context, executor):
        """Create both nodes with reliable deep queues."""
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node = rclpy.create_node('rig', context=context)
        self.pub = self.node.create_publisher(PointCloud2, 'probes', qos)
        self.diag, self.spectra, self.whirl = [], [], []
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, qos)
        self.node.create_subscription(PointCloud2, 'full_spectrum', self.spectra.append, qos)
        self.node.create_subscription(DiagnosticStatus, 'whirl', self.whirl.append, qos)
        executor.add_node(self.node)
        self.executor = executor

    def statuses(self, machine):
        """Detector statuses for the machine, oldest first."""
        return [s for a in self.diag for s in a.status if s.hardware_id == machine]


def _values(status):
    return {kv.key: kv.value for kv in status.values}


def test_node_reports_sustained_dry_whip_over_dds(ctx):
    """Dry-whip blocks on probes: pure rolling, then ERROR; spectrum and whirl published."""
    context, executor = ctx
    det = make_detector(context, executor, machine_name='m1', dry_whip_windows=2)
    rig = Rig(context, executor)
    spin_until(executor, lambda: rig.node.count_subscribers('probes') > 0
               and det.count_publishers('probes') > 0, timeout=20.0)
    orbit, whirl_hz, _ = rolling_orbit(0.4)
    for msg in stream(orbit, 0.4, 1.6384, noise_m=0.5e-6):
        rig.pub.publish(msg)
        executor.spin_once(timeout_sec=0.0)
    spin_until(executor, lambda: any(
        s.level == DiagnosticStatus.ERROR for s in rig.statuses('m1')), timeout=20.0)
    err = [s for s in rig.statuses('m1') if s.level == DiagnosticStatus.ERROR][-1]
    assert err.name == 'detector: m1' and 'sustained dry whip' in err.message
    v = _values(err)
    assert v['regime'] == 'pure_rolling'
    assert float(v['whirl_frequency_hz']) == pytest.approx(whirl_hz, rel=0.01)
    spin_until(executor, lambda: rig.spectra and rig.whirl, timeout=20.0)
    assert rig.spectra[-1].width == 4096
    assert rig.whirl[-1].hardware_id == 'm1'


def test_runtime_changes_are_validated_and_applied(ctx):
    """Bad values are refused with the reason and the old value kept; good ones apply."""
    context, executor = ctx
    det = make_detector(context, executor)
    res = det.set_parameters([Parameter('mu', value=-0.5)])[0]
    assert not res.successful and res.reason
    assert det.get_parameter('mu').value == 0.2 and det.config.mu == 0.2
    # A combination only the detector knows about: the window below the block size.
    res = det.set_parameters([Parameter('window_length', value=1024)])[0]
    assert not res.successful and res.reason.startswith('max_block_size:')
    assert det.get_parameter('window_length').value == 4096
    # Start-up-only parameters are read-only.
    res = det.set_parameters([Parameter('rerun_mode', value='off')])[0]
    assert not res.successful
    assert det.get_parameter('rerun_mode').value == 'save'
    # Good changes, atomically and with an int for a float parameter.
    res = det.set_parameters_atomically([Parameter('window_length', value=2048),
                                         Parameter('max_block_size', value=2048)])
    assert res.successful
    assert det.config.window_length == 2048 and det.core.analyzer.length == 2048
    res = det.set_parameters([Parameter('mu', value=1)])[0]
    assert res.successful and det.config.mu == 1.0
    assert det.get_parameter('mu').value == 1.0


def test_start_up_refuses_invalid_parameters(ctx):
    """Invalid values and combinations stop the node before it declares anything."""
    context, _ = ctx
    for overrides, name in (({'mu': -1.0}, 'mu'),
                            ({'clearance_m': 5e-3}, 'clearance_m'),
                            ({'max_block_size': 8192}, 'max_block_size'),
                            ({'window_function': 'kaiser'}, 'window_function')):
        with pytest.raises(ConfigError, match=f'^{name}:'):
            DetectorNode('detector', rerun=RerunLogger('off'), context=context,
                         parameter_overrides=[Parameter(k, value=v)
                                              for k, v in overrides.items()])


def test_yaml_off_is_read_as_the_rerun_mode_off(ctx, tmp_path):
    """``-p rerun_mode:=off`` arrives as the YAML boolean false: it means mode 'off'."""
    context, _ = ctx
    node = DetectorNode('detector', context=context, parameter_overrides=[
        Parameter('rerun_mode', value=False), Parameter('rerun_path',
                                                        value=str(tmp_path / 'x.rrd'))])
    try:
        assert node.config.rerun_mode == 'off' and not node.core.rerun.enabled
        assert node.get_parameter('rerun_mode').value == 'off'
        assert not list(tmp_path.iterdir())
    finally:
        node.destroy_node()


def test_main_exits_2_with_a_clear_message(capsys):
    """main(): an invalid parameter gives exit status 2 and names it; --help gives 0."""
    assert main(['detector', '--ros-args', '-p', 'mu:=-1.0', '-p', 'rerun_mode:=off']) == 2
    err = capsys.readouterr().err
    assert 'invalid parameter mu:' in err
    assert main(['detector', '--help']) == 0
    out = capsys.readouterr().out
    assert 'window_length = 4096 [samples] [16, 1048576] (run time)' in out
    assert 'rerun_mode = ' in out and 'one of off, save, spawn, connect, serve' in out


def test_an_unusable_recording_path_is_named_as_such(capsys, tmp_path):
    """rerun_path under a regular file: exit 2, 'invalid parameter rerun_path'."""
    blocker = tmp_path / 'not_a_directory'
    blocker.write_text('')
    assert main(['detector', '--ros-args', '-p', f'rerun_path:={blocker / "rec.rrd"}']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('detector: invalid parameter rerun_path: '), err


@pytest.mark.slow
def test_an_uncapped_recording_is_warned_about(ros_domain_id, tmp_path):
    """rerun_max_file_mb 0 starts, with a warning that the SDK's footer memory is unbounded."""
    proc = start_node('detector', ros_domain_id, f'rerun_path:={tmp_path / "rec.rrd"}',
                      'rerun_max_file_mb:=0.0', cwd=tmp_path)
    try:
        lines = read_until(proc, 'grow without bound')
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        kill_if_running(proc)
    assert any('WARN' in ln and 'rerun_max_file_mb is 0' in ln for ln in lines), lines
    assert proc.returncode == 0, ''.join(lines) + out


@pytest.mark.slow
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_gives_a_clean_exit_and_a_complete_recording(ros_domain_id, tmp_path, sig):
    """SIGINT/SIGTERM while analysing: status 0, no traceback, the .rrd verifies."""
    rrd = tmp_path / 'rec.rrd'
    proc = start_node('detector', ros_domain_id, f'rerun_path:={rrd}', 'reliable:=true',
                      'qos_depth:=500', cwd=tmp_path)
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    node = rclpy.create_node('feeder', context=context)
    try:
        lines = read_until(proc, 'monitoring')
        pub = node.create_publisher(PointCloud2, 'probes', QoSProfile(
            depth=500, reliability=ReliabilityPolicy.RELIABLE))
        deadline = time.monotonic() + 20
        while pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'the detector never subscribed'
            time.sleep(0.05)
        orbit, _, _ = rolling_orbit(0.4)
        for msg in stream(orbit, 0.4, 1.6384):
            pub.publish(msg)
            time.sleep(0.005)
        time.sleep(1.0)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=30)
    finally:
        node.destroy_node()
        context.try_shutdown()
        kill_if_running(proc)
    text = ''.join(lines) + out
    assert proc.returncode == 0, text
    assert 'Traceback' not in text, text
    ok, report = verify_recording(rrd)
    assert ok, report
    assert rrd.stat().st_size > 100_000  # the traces of 16384 samples at least


@pytest.mark.slow
def test_executable_refuses_bad_parameters_with_status_2(ros_domain_id, tmp_path):
    """scripts/detector with a bad combination: exit 2, the message names the parameter."""
    proc = start_node('detector', ros_domain_id, 'window_length:=1024', 'rerun_mode:=off',
                      cwd=tmp_path)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 2, out
    assert 'max_block_size' in out and 'Traceback' not in out
