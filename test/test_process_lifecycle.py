# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The life cycle of the node processes, started as ``ros2 run`` starts them.

Each node runs as ``<prefix>/lib/rotor_monitor/<exe>`` resolved from the ament index
(:func:`~rotor_monitor.demo.processes.resolve_executable`): command lines that rcl cannot
parse, and signals repeated while the node shuts down (a Ctrl-C in the terminal of
``ros2 launch``: each node gets SIGINT from the terminal and again from launch).
"""

import os
from pathlib import Path
import signal
import subprocess
import time

import pytest

from rotor_monitor.demo import report_source
from rotor_monitor.demo.processes import child_env, NodeProcess, resolve_executable
from rotor_monitor.demo.recording import series_stamps, verify_recording
from support.rig import MACHINE, outputs, Rig, STALE_LEVEL  # noqa: I100 - tests' helpers

pytestmark = pytest.mark.slow


# -- unparsable --ros-args ----------------------------------------------------------------

def _bad_ros_args(tmp_path: Path):
    """(ROS arguments, text the error line must name) that rcl refuses to parse."""
    broken = tmp_path / 'broken.yaml'
    broken.write_text('sim: [\n')  # a YAML sequence where a node name belongs
    missing = tmp_path / 'missing.yaml'
    return {
        'empty value': (['-p', 'speed_rpm:='], 'speed_rpm:='),
        'missing params file': (['--params-file', str(missing)], str(missing)),
        'broken params file': (['--params-file', str(broken)], str(broken)),
        'no params file': (['--params-file'], '--params-file'),
        'bogus log level': (['--log-level', 'bogus'], 'bogus'),
    }


@pytest.mark.parametrize('case', ['empty value', 'missing params file', 'broken params file',
                                  'no params file', 'bogus log level'])
@pytest.mark.parametrize('exe', ['sim', 'detector'])
def test_unparsable_ros_args_give_one_line_and_exit_2(tmp_path: Path, ros_domain_id: int,
                                                      exe: str, case: str):
    """The refusal of rcl as one line on stderr naming the argument, exit 2, no traceback."""
    args, named = _bad_ros_args(tmp_path)[case]
    proc = subprocess.run(
        [str(resolve_executable(exe)), '--ros-args', *args], env=child_env(ros_domain_id),
        capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f'{exe}: invalid ROS arguments: '), lines[0]
    assert named in lines[0], lines[0]
    assert ', at ' not in lines[0], lines[0]  # no rcl source locations
    assert proc.stdout == ''


def test_valid_params_file_is_not_refused(tmp_path: Path, ros_domain_id: int):
    """The same path with a valid parameter file starts the node (--help stops it)."""
    good = tmp_path / 'good.yaml'
    good.write_text('sim:\n  ros__parameters:\n    speed_rpm: 1200.0\n')
    proc = subprocess.run(
        [str(resolve_executable('sim')), '--help', '--ros-args', '--params-file', str(good)],
        env=child_env(ros_domain_id), capture_output=True, text=True, timeout=120,
        stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    assert 'usage' in proc.stdout.lower()
    assert os.fspath(good) not in proc.stderr


# -- a stop signal during the start-up -------------------------------------------------

@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_during_start_up_exits_0_quietly(tmp_path: Path, ros_domain_id: int,
                                                sig: int):
    """A Ctrl-C a second after the start (the imports take seconds): exit 0, no output."""
    proc = NodeProcess(resolve_executable('sim'), [], child_env(ros_domain_id),
                       tmp_path / 'sim.log')
    time.sleep(1.0)
    code = proc.stop(sig, timeout=30.0)
    assert code == 0, proc.output()
    assert 'Traceback' not in proc.output(), proc.output()


# -- a signal repeated during the shutdown ---------------------------------------------

def _signal_twice(proc: NodeProcess, sig: int, gap_s: float, timeout: float = 30.0) -> int:
    """Send `sig`, then again `gap_s` later (if it still runs); return the exit status."""
    proc.popen.send_signal(sig)
    time.sleep(gap_s)
    if proc.running():
        proc.popen.send_signal(sig)
    return proc.stop(sig, timeout)


@pytest.mark.e2e
@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('gap_s', [0.05, 0.2])
def test_signal_repeated_during_shutdown_exits_0_with_a_complete_recording(
        rig: Rig, sig: int, gap_s: float):
    """
    Each node gets the signal twice, `gap_s` apart: exit 0, no traceback, nothing lost.

    The detector's STALE report after the sim stopped (every block analysed) counts its
    windows; the recording read back must hold a row of each per-window series for each
    of them, up to the last window stamp it reported, and the probe trace up to there.
    """
    detector = rig.start('detector', {
        'machine_name': MACHINE, 'rerun_mode': 'save', 'rerun_path': str(rig.recording)})
    sim = rig.start('sim', {'machine_name': MACHINE, 'profile': 'constant',
                            'speed_rpm': 2400.0, 'rate_factor': 4.0})
    assert rig.wait_windows(20, timeout=90.0), outputs(rig)
    mark = len(rig.listener.snapshot())
    code = _signal_twice(sim, sig, gap_s)
    assert code == 0 and 'Traceback' not in sim.output(), outputs(rig)
    final = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and r['level'] == STALE_LEVEL
        and report_source(r) == 'detector' and 'windows' in r['values'], 30.0, since=mark)
    assert final is not None, f'no STALE report after the sim stopped\n{outputs(rig)}'
    stamps = [float(r['values']['window_stamp_s']) for r in rig.listener.snapshot()
              if r['hardware_id'] == MACHINE and r['values'].get('window_stamp_s')]
    code = _signal_twice(detector, sig, gap_s)
    assert code == 0 and 'Traceback' not in detector.output(), outputs(rig)

    ok, text = verify_recording(rig.recording)
    assert ok, text
    windows = int(final['values']['windows'])
    for entity in ('/speed/rotor', '/regime/stats'):  # one row per window
        rows = series_stamps(rig.recording, entity)
        assert len(rows) == windows, (entity, len(rows), windows)
        assert rows[-1] >= max(stamps) - 1e-6, (entity, rows[-1], max(stamps))
    probes = series_stamps(rig.recording, '/traces/probes')
    assert probes[-1] >= max(stamps) - 0.01, (probes[-1], max(stamps))
