# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
A real colcon build of the package in a temporary workspace, used as ``ros2 run`` would.

colcon comes from PyPI (requirements-dev.txt) and builds with this interpreter; the build
is the README's own ``colcon build`` command line, read from the README.
catkin_pkg refuses a package.xml it finds invalid and colcon then silently treats the
package as plain python, so the package type colcon identifies is asserted too.
"""

import os
from pathlib import Path
import re
import shlex
import shutil
import subprocess
import sys

import pytest

from rotor_monitor.demo.processes import child_env, install_layout_problems

REPO = Path(__file__).resolve().parents[1]
COLCON = Path(sys.prefix) / 'bin' / 'colcon'
EXECUTABLES = ('sim', 'detector')
# What the source tree holds besides the package: venvs, build products, caches.
NOT_SOURCES = shutil.ignore_patterns(
    '.git', '.venv*', 'build', 'install', 'log', 'recordings', '*.egg-info', '__pycache__',
    '.pytest_cache', '.hypothesis', '*.rrd')

pytestmark = pytest.mark.slow


def readme_colcon_build() -> list:
    """Return the `colcon build ...` command of the README's ros2 run section, split."""
    lines = re.findall(r'^colcon build\b.*$', (REPO / 'README.md').read_text(), re.M)
    assert len(lines) == 1, f'expected one colcon build line in README.md, got {lines}'
    return shlex.split(lines[0].split('#')[0])


@pytest.fixture(scope='module')
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build a colcon workspace holding a copy of the package, and return its root."""
    if not COLCON.is_file():
        pytest.fail(f'{COLCON} missing: scripts/setup-venv installs colcon')
    ws = tmp_path_factory.mktemp('colcon_ws')
    shutil.copytree(REPO, ws / 'src' / 'rotor_monitor', ignore=NOT_SOURCES)
    env = child_env(int(os.environ['ROS_DOMAIN_ID']))
    env.pop('AMENT_PREFIX_PATH')  # the workspace must not lean on the venv's install
    command = readme_colcon_build()
    build = subprocess.run(
        [str(COLCON), *command[1:]], cwd=ws, env=env, capture_output=True, text=True,
        timeout=300, stdin=subprocess.DEVNULL)
    logs = '\n'.join(p.read_text(errors='replace')
                     for p in sorted(ws.glob('log/latest_build/*/stdout_stderr.log')))
    assert build.returncode == 0, f'{shlex.join(command)}:\n{build.stdout}{build.stderr}{logs}'
    return ws


def _bash(ws: Path, script: str) -> subprocess.CompletedProcess:
    """Run a script in bash after `source install/setup.bash`, as a user's shell would."""
    env = child_env(int(os.environ['ROS_DOMAIN_ID']))
    env.pop('AMENT_PREFIX_PATH')
    return subprocess.run(
        ['bash', '-c', f'set -e; source install/setup.bash; {script}'], cwd=ws, env=env,
        capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)


def test_colcon_identifies_an_ament_python_package(workspace: Path):
    """`colcon list` types it ros.ament_python, i.e. catkin_pkg accepted package.xml."""
    proc = subprocess.run([str(COLCON), 'list'], cwd=workspace, capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ['rotor_monitor', 'src/rotor_monitor', '(ros.ament_python)']


def test_install_space_layout(workspace: Path):
    """Same layout as the pip install: executables, index marker, share/ files."""
    assert install_layout_problems(workspace / 'install' / 'rotor_monitor') == []


def test_sourced_workspace_resolves_package_and_imports_install_space(workspace: Path):
    """After sourcing, the ament index and Python both point into install/."""
    code = ('from ament_index_python.packages import get_package_prefix as p; '
            'import rotor_monitor; print(p("rotor_monitor")); print(rotor_monitor.__file__)')
    proc = _bash(workspace, f'{shlex.quote(sys.executable)} -c {shlex.quote(code)}')
    assert proc.returncode == 0, proc.stderr
    prefix, module = proc.stdout.split()
    install = workspace / 'install' / 'rotor_monitor'
    assert Path(prefix) == install
    assert Path(module).is_relative_to(install / 'lib')


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_sourced_workspace_runs_executable_with_help(workspace: Path, exe: str):
    """Resolve `<prefix>/lib/rotor_monitor/<exe>` as ros2run does and run --help."""
    resolve = ('from rotor_monitor.demo.processes import resolve_executable as r; '
               f'print(r("{exe}"))')
    script = (f'exe=$({shlex.quote(sys.executable)} -c {shlex.quote(resolve)}); '
              'echo "resolved $exe"; "$exe" --help')
    proc = _bash(workspace, script)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    resolved = Path(proc.stdout.splitlines()[0].split(' ', 1)[1])
    assert resolved == workspace / 'install' / 'rotor_monitor' / 'lib' / 'rotor_monitor' / exe
    assert 'usage' in out.lower(), out
    assert 'Traceback' not in out, out
