"""
What the benchmark scripts share: the sources on sys.path, helper processes, soak runs.

Import it before rotor_monitor (``import harness``): from then on ``rotor_monitor`` and
the tests' helpers (``support``) import from this checkout.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
from typing import Any, Dict, Mapping, Optional

REPO = Path(__file__).resolve().parents[1]
for _path in (REPO, REPO / 'test'):  # the sources, and the tests' helpers
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))


def start_helper(code: str, env: Mapping[str, str], *argv: str,
                 stdin: Any = subprocess.DEVNULL) -> subprocess.Popen:
    """
    Start ``python -c code argv...`` with the sources on its path; wait for 'ready'.

    Parameters
    ----------
    code : str
        The helper's program; it prints a line ``ready`` once it listens.
    env : mapping
        Its environment (the DDS domain of the benchmark); PYTHONPATH gets the sources.
    *argv : str
        Its arguments.
    stdin : file or int
        Its standard input (``subprocess.PIPE`` to talk to it).

    Returns
    -------
    subprocess.Popen
        The running helper (text mode, stdout a pipe, stderr merged into it).

    Raises
    ------
    RuntimeError
        If its first line is not 'ready' (the helper is killed).

    """
    env = dict(env)
    env['PYTHONPATH'] = os.pathsep.join([str(REPO), env.get('PYTHONPATH', '')])
    proc = subprocess.Popen([sys.executable, '-c', code, *argv], env=env, stdin=stdin,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    line = proc.stdout.readline()
    if line.strip() != 'ready':
        proc.kill()
        proc.wait(10)
        raise RuntimeError(f'helper process failed: {line}{proc.stdout.read()[-2000:]}')
    return proc


def soak_parser(doc: str) -> argparse.ArgumentParser:
    """Return the soaks' argument parser with their common options."""
    parser = argparse.ArgumentParser(description=doc.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=10.0, help='wall-clock duration')
    parser.add_argument('--speed-rpm', type=float, default=2400.0,
                        help='constant rotor speed (default: the stick-slip case of Fig. 6)')
    parser.add_argument('--keep', action='store_true', help='keep the work directory')
    return parser


def soak_workdir(prefix: str) -> Path:
    """Return a new work directory; the venv is the install prefix (as for scripts/demo)."""
    # ros2 run would use the sourced prefix; the executables here are the venv's.
    os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
    return Path(tempfile.mkdtemp(prefix=prefix))


def drop_workdir(work: Path, keep: bool) -> None:
    """Remove the work directory, or say where it is kept."""
    if keep:
        print(f'  kept {work}')
    else:
        shutil.rmtree(work, ignore_errors=True)


def start_node(name: str, params: Mapping[str, Any], env: Mapping[str, str],
               log: Path) -> Any:
    """Start the installed executable ``name`` (sim, detector) with parameters."""
    from rotor_monitor.demo import ros_args
    from rotor_monitor.demo.processes import NodeProcess, resolve_executable
    return NodeProcess(resolve_executable(name), ros_args(dict(params)), env, log)


def wait_drained(listener: Any, machine: str, since: int, analysed: bool = False,
                 timeout: float = 30.0) -> Optional[Dict[str, Any]]:
    """
    Wait for the detector's STALE report after the sim stopped: it has analysed its queue.

    Parameters
    ----------
    listener : rotor_monitor.demo.processes.DiagnosticsListener
        The listener.
    machine : str
        The machine's name (the reports' hardware id).
    since : int
        Only records from this index count.
    analysed : bool
        Only a report with the analysis key/values (a 'regime') counts.
    timeout : float
        Seconds to wait at most.

    Returns
    -------
    dict or None
        The report, or None on timeout.

    """
    from rotor_monitor.demo import report_source, STALE_LEVEL

    def drained(r: Dict[str, Any]) -> bool:
        return (r['hardware_id'] == machine and r['level'] == STALE_LEVEL
                and report_source(r) == 'detector' and (not analysed or 'regime' in r['values']))

    return listener.wait_for(drained, timeout, since=since)
