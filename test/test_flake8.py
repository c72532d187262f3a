# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""ament_flake8 over the whole package (99 columns, single quotes, google import order)."""

import json
from pathlib import Path
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
# Build products (pip's in-tree build/, colcon's install/ and log/) hold copies of the
# sources; ament_flake8 itself only skips folders that start with '.' or '_'.
GENERATED = ['build', 'install', 'log', 'recordings']
# The ament template's call, in a fresh interpreter: flake8 forks its worker processes,
# and a fork of this pytest process (rclpy, Rerun and numba threads from earlier tests)
# can crash a worker with a segmentation fault.
RUN = ('import json, sys\n'
       'from ament_flake8.main import main_with_errors\n'
       'rc, errors = main_with_errors(argv=sys.argv[1:])\n'
       'print(json.dumps(errors))\n')


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8() -> None:
    """Check the package with the default ament_flake8 configuration."""
    excludes = [str(REPO / d) for d in GENERATED]
    proc = subprocess.run([sys.executable, '-c', RUN, '--exclude', *excludes], cwd=REPO,
                          capture_output=True, text=True, timeout=600,
                          stdin=subprocess.DEVNULL)
    lines = proc.stdout.strip().splitlines()
    assert lines, f'ament_flake8 did not report (exit {proc.returncode}):\n{proc.stderr}'
    errors = json.loads(lines[-1])
    assert proc.returncode == 0 and not errors, (
        'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors))
