# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The pip install into the venv has the layout that ``ros2 run`` resolves.

scripts/setup-venv installs the work tree into the venv (non-editable, so that the
data_files land in the prefix); these tests read that prefix. package.xml is checked
against what the code imports.
"""

import ast
import os
from pathlib import Path
import re
import subprocess
import sys
from typing import Dict, Set

from catkin_pkg.package import parse_package
import pytest

from rotor_monitor.demo.processes import (child_env, install_layout_problems,
                                          resolve_executable)

REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)
PACKAGE = 'rotor_monitor'
EXECUTABLES = ('sim', 'detector')
STALE = 'the installed copy is stale: run scripts/setup-venv (scripts/test does)'

# rosdep key of every module the package may import; a new import needs a line here and
# a dependency in package.xml. None: installed with pip (no rosdep key).
ROSDEP_KEYS: Dict[str, 'str | None'] = {
    'rclpy': 'rclpy', 'std_msgs': 'std_msgs', 'sensor_msgs': 'sensor_msgs',
    'diagnostic_msgs': 'diagnostic_msgs', 'rosgraph_msgs': 'rosgraph_msgs',
    'rcl_interfaces': 'rcl_interfaces', 'builtin_interfaces': 'builtin_interfaces',
    'geometry_msgs': 'geometry_msgs', 'ament_index_python': 'ament_index_python',
    'launch': 'launch', 'launch_ros': 'launch_ros',
    'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba', 'yaml': 'python3-yaml', 'catkin_pkg': 'python3-catkin-pkg',
    'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
    'ament_flake8': 'ament_flake8', 'ament_pep257': 'ament_pep257',
    'rerun': None, 'pyarrow': None,  # rerun-sdk's dependency (pip), for Parquet reports
    'rerun_cli': None,  # the rerun executable, shipped in the rerun-sdk wheel
    'PIL': 'python3-pil',  # Pillow: the cascade's JPEG (rerun-sdk depends on it as well)
    # Recorded data (rotor_monitor.bag): MCAP and CDR without ROS, from PyPI; zstandard and
    # lz4 come with mcap (its chunk compressions).
    'mcap': None, 'mcap_ros2': None, 'zstandard': None, 'lz4': None,
    'tqdm': 'python3-tqdm',
    # Sweeps (rotor_monitor.core.sweep): Dask comes from pip (requirements-dev.txt).
    'distributed': None,
}
# Declared without an import: `ros2 launch` itself, for the installed launch file, and
# std_msgs, whose Header every stamped message of the interface carries.
DECLARED_WITHOUT_IMPORT = {'ros2launch', 'std_msgs'}


def _imported_modules(paths) -> Set[str]:
    """Top-level modules imported (also lazily, or via pytest.importorskip) by files."""
    found = set()
    for path in paths:
        tree = ast.parse(Path(path).read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split('.')[0])
            elif (isinstance(node, ast.Call) and getattr(node.func, 'attr', '') in (
                    'importorskip', 'import_module') and node.args
                    and isinstance(node.args[0], ast.Constant)):
                found.add(str(node.args[0].value).split('.')[0])
    # Modules and packages beside the importing file (test helpers such as test/support)
    # belong to the sources.
    local = {p.stem for path in paths for p in Path(path).parent.glob('*.py')} | {
        p.name for path in paths for p in Path(path).parent.iterdir()
        if (p / '__init__.py').is_file()}
    return {m for m in found if m not in sys.stdlib_module_names and m != PACKAGE
            and m not in local}


def _rosdep_keys(modules: Set[str]) -> Set[str]:
    unknown = sorted(modules - set(ROSDEP_KEYS))
    assert not unknown, (
        f'no rosdep key known for imported modules {unknown}: add them to package.xml and '
        'to ROSDEP_KEYS in this test')
    return {ROSDEP_KEYS[m] for m in modules if ROSDEP_KEYS[m]}


def _package():
    return parse_package(str(REPO))


def _code_files():
    files = list((REPO / PACKAGE).rglob('*.py')) + list((REPO / 'launch').glob('*.py'))
    return files + [REPO / 'scripts' / exe for exe in EXECUTABLES]


def test_venv_prefix_layout_complete():
    """lib/rotor_monitor/<exe>, the ament index marker, package.xml, config, launch."""
    assert install_layout_problems(PREFIX) == []


def test_installed_files_are_the_work_tree_files():
    """Every config and launch file is installed, byte for byte; so are the wrappers."""
    share = PREFIX / 'share' / PACKAGE
    pairs = [(REPO / 'package.xml', share / 'package.xml')]
    for sub, pattern in (('config', '*.yaml'), ('launch', '*.launch.py')):
        sources = sorted(p.name for p in (REPO / sub).glob(pattern))
        installed = sorted(p.name for p in (share / sub).glob(pattern))
        assert installed == sources, f'{sub}: {STALE}'
        pairs += [(REPO / sub / name, share / sub / name) for name in sources]
    pairs += [(REPO / 'scripts' / e, PREFIX / 'lib' / PACKAGE / e) for e in EXECUTABLES]
    for source, installed in pairs:
        assert installed.read_bytes() == source.read_bytes(), f'{installed}: {STALE}'


def test_generic_executable_names_stay_off_path():
    """`sim` and `detector` only live in lib/rotor_monitor; the CLI is on PATH."""
    for exe in EXECUTABLES:
        assert not (PREFIX / 'bin' / exe).exists()
    assert (PREFIX / 'bin' / 'rotor-monitor').is_file()


def test_ament_index_finds_the_venv_prefix(monkeypatch: pytest.MonkeyPatch):
    """With AMENT_PREFIX_PATH = the venv, the index resolves the package to it."""
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    assert Path(get_package_prefix(PACKAGE)) == PREFIX
    assert Path(get_package_share_directory(PACKAGE)) == PREFIX / 'share' / PACKAGE
    assert resolve_executable('sim') == PREFIX / 'lib' / PACKAGE / 'sim'
    monkeypatch.setenv('AMENT_PREFIX_PATH', str(REPO / 'nonexistent'))
    with pytest.raises(LookupError, match='not in the ament index'):
        resolve_executable('sim')


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_resolved_executable_runs_with_help(exe: str, monkeypatch: pytest.MonkeyPatch,
                                            tmp_path: Path):
    """Resolve as ros2run does, run `<exe> --help` from elsewhere: usage, status 0."""
    monkeypatch.setenv('AMENT_PREFIX_PATH', sys.prefix)
    path = resolve_executable(exe)
    env = child_env(int(os.environ['ROS_DOMAIN_ID']))
    # From another directory, so that the installed package is imported, not the tree.
    proc = subprocess.run([str(path), '--help'], cwd=tmp_path, env=env, timeout=120,
                          capture_output=True, text=True, stdin=subprocess.DEVNULL)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert 'usage' in out.lower(), out
    assert 'Traceback' not in out, out


def test_package_xml_is_valid_format_3():
    """catkin_pkg parses and validates it; it agrees with setup.py."""
    pkg = _package()
    pkg.validate()
    assert pkg.package_format == 3
    assert pkg.name == PACKAGE
    assert [e.content for e in pkg.exports if e.tagname == 'build_type'] == ['ament_python']
    setup_py = (REPO / 'setup.py').read_text()
    assert re.search(r"version='([^']+)'", setup_py).group(1) == pkg.version
    assert f"license='{pkg.licenses[0]}'" in setup_py
    assert all(m.email and '@' in m.email for m in pkg.maintainers)


def test_run_dependencies_are_what_the_code_imports():
    """Each imported module has its exec_depend, and no exec_depend is unused."""
    needed = _rosdep_keys(_imported_modules(_code_files()))
    declared = {d.name for d in _package().exec_depends}
    assert needed - declared == set(), 'imported but not in package.xml'
    assert declared - needed - DECLARED_WITHOUT_IMPORT == set(), 'declared but not imported'


def test_test_dependencies_are_declared():
    """Modules the tests import are exec or test dependencies."""
    tests = list((REPO / 'test').rglob('*.py'))
    needed = _rosdep_keys(_imported_modules(tests))
    pkg = _package()
    declared = {d.name for d in pkg.exec_depends} | {d.name for d in pkg.test_depends}
    assert needed - declared == set()


def test_pip_only_dependencies_are_in_setup_py():
    """rerun-sdk has no rosdep key: setup.py and requirements-dev.txt pin the same range."""
    setup_py = (REPO / 'setup.py').read_text()
    requirements = (REPO / 'requirements-dev.txt').read_text().split()
    pins = [r for r in requirements if r.startswith('rerun-sdk')]
    assert len(pins) == 1 and '>=' in pins[0] and '<' in pins[0].split('>=')[1], pins
    assert f"'{pins[0]}'" in setup_py
    assert 'rerun-sdk' in (REPO / 'package.xml').read_text()


def _wrapper_layout(root: Path, layout: str, exe: str = 'sim') -> 'tuple[Path, Path]':
    """Copy the wrapper as installed (<prefix>/lib/rotor_monitor) or as in the repository."""
    if layout == 'installed':
        wrapper, bin_dir = root / 'lib' / PACKAGE / exe, root / 'bin'
    else:
        wrapper, bin_dir = root / 'scripts' / exe, root / '.venv' / 'bin'
    wrapper.parent.mkdir(parents=True)
    wrapper.write_bytes((REPO / 'scripts' / exe).read_bytes())
    wrapper.chmod(0o755)
    return wrapper, bin_dir


def _fake_python(bin_dir: Path, *flags: str) -> Path:
    """<bin_dir>/python3: this venv's interpreter (with flags), as the prefix's own python."""
    bin_dir.mkdir(parents=True, exist_ok=True)
    python = bin_dir / 'python3'
    python.write_text(f'#!/bin/sh\nexec {sys.executable} {" ".join(flags)} "$@"\n')
    python.chmod(0o755)
    return python


def _run_plain(wrapper: Path, tmp_path: Path) -> subprocess.CompletedProcess:
    """Run a wrapper with an interpreter that cannot import rotor_monitor (-S: no site)."""
    env = child_env(int(os.environ['ROS_DOMAIN_ID']))
    env.pop('PYTHONPATH', None)
    return subprocess.run([sys.executable, '-S', '-E', str(wrapper), '--help'], cwd=tmp_path,
                          env=env, timeout=120, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)


@pytest.mark.parametrize('layout', ['installed', 'repository'])
def test_wrapper_reexecs_with_the_prefix_python(layout: str, tmp_path: Path):
    """Started by a python3 that cannot import rotor_monitor, it goes on in <prefix>'s."""
    wrapper, bin_dir = _wrapper_layout(tmp_path / 'prefix', layout)
    _fake_python(bin_dir)
    proc = _run_plain(wrapper, tmp_path)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert proc.stdout.startswith('usage: sim'), out
    assert 'Traceback' not in out, out


def test_wrapper_without_an_interpreter_says_so_in_one_line(tmp_path: Path):
    """No <prefix>/bin/python3: one line naming the interpreter, exit 2, no traceback."""
    wrapper, _ = _wrapper_layout(tmp_path / 'prefix', 'installed', 'detector')
    proc = _run_plain(wrapper, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ''
    assert proc.stderr == (
        f'rotor_monitor detector: cannot import rotor_monitor with {sys.executable}; activate '
        "the environment it is installed in (a venv's bin/activate, or a colcon workspace's "
        'install/setup.bash)\n')


def test_wrapper_reexecs_once_at_most(tmp_path: Path):
    """If <prefix>'s python cannot import it either, one line names both, no exec loop."""
    wrapper, bin_dir = _wrapper_layout(tmp_path / 'prefix', 'installed')
    _fake_python(bin_dir, '-S', '-E')
    (bin_dir / 'activate').write_text('')
    proc = _run_plain(wrapper, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == (
        f'rotor_monitor sim: cannot import rotor_monitor with {sys.executable} nor with '
        f'{sys.executable}; activate the environment it is installed in '
        f"(source {bin_dir / 'activate'})\n")


def test_wrappers_differ_only_in_their_node():
    """The two wrappers share their start-up code: one copy of it to keep right."""
    sim, detector = ((REPO / 'scripts' / e).read_text().splitlines() for e in EXECUTABLES)
    assert len(sim) == len(detector)
    differ = [(a, b) for a, b in zip(sim, detector) if a != b]
    assert [a.split('(')[0] if a.startswith('run(') else a[:3] for a, _ in differ] == [
        '"""', 'run'], differ
    assert differ[1] == ("run('rotor_monitor.sim.node')", "run('rotor_monitor.detector.node')")


_BLAS_PROBE = """
import ctypes, os, sys
import numpy
libs = [line.split()[-1] for line in open('/proc/self/maps') if 'openblas' in line.lower()]
lib = ctypes.CDLL(libs[0]) if libs else None
for name in ('scipy_openblas_get_num_threads64_', 'openblas_get_num_threads64_',
             'scipy_openblas_get_num_threads', 'openblas_get_num_threads'):
    if lib is not None and hasattr(lib, name):
        print(getattr(lib, name)())
        break
else:
    print('unknown')
"""


def _blas_threads(tmp_path: Path, launcher: bool, env_value: 'str | None' = None) -> str:
    """Return OpenBLAS's thread count in a new process, started as a node is or plainly."""
    (tmp_path / 'blas_probe.py').write_text(_BLAS_PROBE + 'def main():\n    return 0\n')
    code = ("from rotor_monitor.ros.executable import run; run('blas_probe')" if launcher
            else 'import blas_probe')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), str(REPO)]))
    env.pop('OPENBLAS_NUM_THREADS', None)
    if env_value is not None:
        env['OPENBLAS_NUM_THREADS'] = env_value
    proc = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                          text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def test_node_processes_run_one_blas_thread(tmp_path: Path):
    """The launcher gives OpenBLAS one thread before NumPy loads it; a set value wins."""
    plain = _blas_threads(tmp_path, launcher=False)
    if plain == 'unknown':
        pytest.skip('NumPy does not use OpenBLAS here')
    assert _blas_threads(tmp_path, launcher=True) == '1'
    assert _blas_threads(tmp_path, launcher=True, env_value='2') == '2'
    if len(os.sched_getaffinity(0)) > 1:  # the control: OpenBLAS's own default is more
        assert int(plain) > 1
