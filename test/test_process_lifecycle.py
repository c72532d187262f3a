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
import subprocess

import pytest

from rotor_monitor.demo.processes import child_env, resolve_executable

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
