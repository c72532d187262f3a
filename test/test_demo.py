# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""The demo's helpers (rotor_monitor.demo): --ros-args, regime segments, agreement, reports."""

import math
import os

import pytest

from rotor_monitor.demo import (agreement, regime_segments, Report, ros_args, split_reports,
                                STALE_LEVEL)
from rotor_monitor.demo.run import critical_speed_rpm, SCENARIOS
from rotor_monitor.demo.summary import friction_line

MACHINE = 'e2e_rotor'


def test_ros_args_are_parsed_back_by_rclpy():
    """The demo's --ros-args round-trip through rcl's own parser with their types."""
    from rclpy.context import Context
    import rclpy

    args = ros_args({'mu': 0.3, 'reliable': True, 'profile': 'ramp', 'block_size': 1024})
    assert args[0] == '--ros-args'
    context = Context()
    rclpy.init(args=['prog', *args], context=context,
               domain_id=int(os.environ['ROS_DOMAIN_ID']))
    try:
        node = rclpy.create_node('args_probe', context=context,
                                 automatically_declare_parameters_from_overrides=True)
        got = {n: node.get_parameter(n).value for n in ('mu', 'reliable', 'profile',
                                                        'block_size')}
        node.destroy_node()
    finally:
        context.try_shutdown()
    assert got == {'mu': 0.3, 'reliable': True, 'profile': 'ramp', 'block_size': 1024}
    assert ros_args({}) == []


def test_regime_segments_merge_runs_and_keep_speeds():
    """Consecutive equal regimes form one segment: times, speeds, the τ_rel span."""
    reports = [Report(0.0, 'a', 100.0, 0.5), Report(1.0, 'a', 110.0, 0.7),
               Report(2.0, 'b', 120.0), Report(3.0, 'a', 130.0, 1.0),
               Report(4.0, 'a', math.nan, math.nan)]
    segs = regime_segments(reports)
    assert [(s.start, s.end, s.regime, s.reports) for s in segs] == [
        (0.0, 1.0, 'a', 2), (2.0, 2.0, 'b', 1), (3.0, 4.0, 'a', 2)]
    assert segs[0].speed_rpm == (100.0, 110.0) and segs[0].tau_rel == (0.5, 0.7)
    assert all(math.isnan(v) for v in segs[1].tau_rel)
    assert segs[2].tau_rel == (1.0, 1.0) and math.isnan(segs[2].speed_rpm[1])
    assert regime_segments([]) == []


def test_agreement_compares_with_latest_truth_and_skips_stale():
    """Each report is scored against the truth in force at its time."""
    truth = [Report(0.0, 'x', 0.0), Report(2.0, 'y', 0.0)]
    detector = [Report(-1.0, 'x', 0.0), Report(0.5, 'x', 0.0), Report(1.5, 'y', 0.0),
                Report(2.5, 'y', 0.0), Report(3.0, 'stale', 0.0),
                Report(3.5, 'no_window_yet', 0.0)]
    assert agreement(detector, truth) == pytest.approx(2 / 3)
    assert agreement([Report(1.0, 'stale', 0.0)], truth) is None


def test_split_reports_sorts_detector_truth_and_other_machines():
    """Detector vs ground truth by topic/name; STALE level means 'stale'; others dropped."""
    def rec(topic, name, hw, level, values, wall):
        return {'topic': topic, 'name': name, 'hardware_id': hw, 'level': level,
                'values': values, 'wall': wall, 'message': '', 'stamp': None}

    records = [
        rec('sim/ground_truth', 'sim: ground truth', MACHINE, 0,
            {'regime': 'pure_rolling', 'speed_rpm': '4800.0', 'stick_fraction': '1.0'}, 10.0),
        rec('/diagnostics', 'sim: ground truth', MACHINE, 0, {'regime': 'pure_rolling'}, 10.1),
        rec('/diagnostics', 'sim: driver', MACHINE, 0, {'speed_rpm': '4800.0'}, 10.1),
        rec('/diagnostics', 'detector: e2e_rotor', MACHINE, 2,
            {'regime': 'pure_rolling', 'tau_rel': '0.98'}, 10.5),
        rec('/diagnostics', 'detector: e2e_rotor', MACHINE, STALE_LEVEL, {'regime': ''}, 11.0),
        rec('/diagnostics', 'detector: whirl', MACHINE, 0, {'whirl_hz': '-95.0'}, 11.0),
        rec('/diagnostics', 'detector: e2e_rotor', MACHINE, 0, {'regime': ''}, 11.5),
        rec('/diagnostics', 'detector: other', 'other_machine', 0, {'regime': 'x'}, 11.0),
    ]
    detector, truth = split_reports(records, 10.0, MACHINE)
    assert truth == [Report(0.0, 'pure_rolling', 4800.0, 1.0)]
    assert detector[0] == Report(0.5, 'pure_rolling', 4800.0, 0.98)
    assert detector[1][:3] == (1.0, 'stale', 4800.0)
    assert detector[2][:3] == (1.5, 'no_window_yet', 4800.0) and len(detector) == 3


def test_friction_line_reads_the_latest_detector_estimate():
    """The live friction line: the detector's latest estimate, none before its first window."""
    def rec(values, wall, hw=MACHINE):
        return {'topic': '/diagnostics', 'name': 'detector: demo', 'hardware_id': hw,
                'level': 1, 'values': values, 'wall': wall, 'message': '', 'stamp': None}

    est = {'friction_windows': '30', 'friction_mu': '0.201', 'friction_text': 'mu 0.201 [..]',
           'friction_speed_ratio': '0.73', 'friction_speed_ratio_lo': '0.71',
           'friction_speed_ratio_hi': '0.75', 'friction_rpm_to_omega_c': '207.4',
           'speed_rpm': '557.0', 'mu_used': '0.201', 'mu_source': 'estimate',
           'typed_mu_check': 'flagged: typed mu 0.400 is far outside'}
    assert friction_line([rec({'friction_windows': '0'}, 10.0)], 10.0, MACHINE) is None
    records = [rec(est, 24.0), rec({'regime': 'x', 'friction_windows': '9',
                                    'friction_mu': '0.9'}, 25.0, hw='other')]
    line = friction_line(records, 10.0, MACHINE)
    assert line == (' 14.0 s    557 rpm  mu 0.201 [..]; speed/Omega_c 0.73 [0.71, 0.75], 207 '
                    'rpm below Omega_c; model check: mu 0.201 (estimate); TYPED MU FLAGGED')
    est['friction_rpm_to_omega_c'] = '-3333.0'   # well above Ω_c: said so, not "-3333 to"
    assert '3333 rpm above Omega_c;' in friction_line([rec(est, 24.0)], 10.0, MACHINE)


def test_scenario_critical_speeds_are_eq_19_on_the_machine():
    """The demo's Ω_c: 0.0528 = 317 rpm at μ 0.3 (run-up), 771 rpm at μ 0.2 (coast-down)."""
    from rotor_monitor.core.analytic import critical_speed

    omega_c, rpm = critical_speed_rpm(SCENARIOS['runup'])
    assert omega_c == pytest.approx(float(critical_speed(0.3, 0.04, 0.05, 0.05, 1.05, 21.0)),
                                    rel=1e-12)
    assert omega_c == pytest.approx(0.0528, abs=1e-4) and rpm == pytest.approx(6000 * omega_c)
    assert critical_speed_rpm(SCENARIOS['coastdown'])[1] == pytest.approx(771.36, abs=0.01)


def demo_refuses(argv, capsys):
    """Run the demo's main on ``argv``: it must exit 2 before starting; (stdout, stderr)."""
    from rotor_monitor.demo.run import main

    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    return capsys.readouterr()


def test_explicit_recording_that_exists_is_refused(tmp_path, capsys):
    """`--recording PATH` of an existing file: one line, exit 2, the file untouched."""
    mine = tmp_path / 'mine.rrd'
    mine.write_text('precious\n')
    err = demo_refuses(['--recording', str(mine)], capsys).err.strip()
    assert str(mine) in err and 'exists' in err
    assert mine.read_text() == 'precious\n'
    # A rotation of the run named counts as well: the detector would record elsewhere.
    rotated = tmp_path / 'run.0001.rrd'
    rotated.write_text('part 2\n')
    demo_refuses(['--recording', str(tmp_path / 'run.rrd')], capsys)
    assert rotated.read_text() == 'part 2\n'


def test_previous_default_recording_is_kept_under_its_time(tmp_path):
    """The previous run's file and rotations are renamed with its UTC time, not removed."""
    from rotor_monitor.demo.recording import keep_previous

    path = tmp_path / 'rotor_monitor.rrd'
    assert keep_previous(path) == []
    path.write_text('run 1\n')
    (tmp_path / 'rotor_monitor.0001.rrd').write_text('run 1, part 2\n')
    os.utime(path, (1766398500, 1766398500))  # 2025-12-22 10:15:00 UTC
    os.utime(tmp_path / 'rotor_monitor.0001.rrd', (1766398440, 1766398440))
    moves = keep_previous(path)
    kept = tmp_path / 'rotor_monitor_20251222T101500Z.rrd'
    assert moves == [(path, kept),
                     (tmp_path / 'rotor_monitor.0001.rrd',
                      tmp_path / 'rotor_monitor_20251222T101500Z.0001.rrd')]
    assert not path.exists() and kept.read_text() == 'run 1\n'
    assert moves[1][1].read_text() == 'run 1, part 2\n'
    # A second previous run of the same second gets a name of its own.
    path.write_text('run 2\n')
    os.utime(path, (1766398500, 1766398500))
    assert keep_previous(path) == [
        (path, tmp_path / 'rotor_monitor_20251222T101500Z-2.rrd')]
    assert kept.read_text() == 'run 1\n'


@pytest.mark.parametrize('argv, says', [
    (['--duration', '-5'], 'argument --duration: must be a finite number of seconds above 0'),
    (['--duration', '0'], 'argument --duration: must be a finite number of seconds above 0'),
    (['--duration', 'nan'], 'argument --duration: must be a finite number of seconds above 0'),
    (['--duration', 'abc'], "argument --duration: not a number of seconds: 'abc'"),
    (['--scenario', 'bogus'], "argument --scenario: invalid choice: 'bogus'"),
    (['--typed-mu', '-1'], 'detector: invalid parameter mu: must be in [0, 10]; got -1.0'),
    (['--typed-mu', 'inf'], 'detector: invalid parameter mu: must be finite'),
])
def test_bad_demo_input_is_one_line_and_exit_2(argv, says, tmp_path, capsys):
    """Refused before anything starts: one line, no usage, nothing written."""
    out, err = demo_refuses([*argv, '--output-dir', str(tmp_path / 'out')], capsys)
    assert out == '' and err.count('\n') == 1, err
    assert err.startswith(f'scripts/demo: error: {says}'), err
    assert not (tmp_path / 'out').exists()


def test_exit_line_names_status_and_last_output_line(tmp_path):
    """A node that ended by itself is told in one line: status, last line, log file."""
    import sys

    from rotor_monitor.demo.processes import NodeProcess
    from rotor_monitor.demo.run import exit_line

    code = ("import sys; print('starting'); "
            "print('detector: invalid parameter mu: bad', file=sys.stderr); sys.exit(2)")
    proc = NodeProcess(sys.executable, ['-c', code], dict(os.environ),
                       tmp_path / 'detector.log')
    proc.popen.wait(60)
    line = exit_line('detector', proc, 'at start-up')
    proc.stop()
    assert line == ('detector exited at start-up with status 2: detector: invalid parameter '
                    f"mu: bad (log: {tmp_path / 'detector.log'})")


def test_demo_domain_honours_ros_domain_id_first():
    """ROS_DOMAIN_ID, then ROTOR_MONITOR_DEMO_DOMAIN_ID, then 42; a bad value is named."""
    from rotor_monitor.demo.processes import demo_domain_id

    assert demo_domain_id({}) == 42
    assert demo_domain_id({'ROS_DOMAIN_ID': ''}) == 42
    assert demo_domain_id({'ROTOR_MONITOR_DEMO_DOMAIN_ID': '7'}) == 7
    assert demo_domain_id({'ROS_DOMAIN_ID': '75', 'ROTOR_MONITOR_DEMO_DOMAIN_ID': '7'}) == 75
    for bad in ('abc', '233', '-1'):
        with pytest.raises(ValueError, match=f'^ROS_DOMAIN_ID={bad}: must be an integer in 0 '
                                             'to 232'):
            demo_domain_id({'ROS_DOMAIN_ID': bad})


@pytest.mark.parametrize('argv, env, says', [
    (['--domain-id', '300'], {}, 'argument --domain-id: must be an integer in 0 to 232, got 300'),
    ([], {'ROS_DOMAIN_ID': 'x'}, "ROS_DOMAIN_ID=x: must be an integer in 0 to 232, got 'x'"),
])
def test_bad_domain_id_is_one_line_and_exit_2(argv, env, says, monkeypatch, capsys):
    """A domain outside ROS 2's range, from the option or the environment, is refused."""
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    assert demo_refuses(argv, capsys).err == f'scripts/demo: error: {says}\n'


def test_output_dir_that_is_a_file_is_one_line(tmp_path, capsys):
    """An output directory that cannot be created is refused, the file left as it was."""
    taken = tmp_path / 'out'
    taken.write_text('mine\n')
    assert demo_refuses(['--output-dir', str(taken)], capsys).err == (
        f'scripts/demo: error: cannot create the directory {taken}: File exists\n')
    assert taken.read_text() == 'mine\n'
