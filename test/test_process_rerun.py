# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The detector's Rerun output at the process level (issue 13, items 1 and 3).

The detector is started as ``ros2 run`` starts it (``<prefix>/lib/rotor_monitor/detector``)
in a DDS domain reserved for the test, and stopped with SIGINT.
"""

from pathlib import Path
import signal
import socket
from typing import Any, Dict

import pytest

from rotor_monitor.demo import ros_args
from rotor_monitor.demo.processes import (child_env, DiagnosticsListener, NodeProcess,
                                          resolve_executable)
from support.domains import reserve_domain_id  # noqa: I100 - the tests' helpers

MACHINE = 'rerun_rotor'


def free_port() -> int:
    """Return a TCP port that is free on loopback now."""
    with socket.socket() as sock:
        sock.bind(('127.0.0.1', 0))
        return sock.getsockname()[1]


def start_detector(domain_id: int, log: Path, params: Dict[str, Any]) -> NodeProcess:
    """Start the installed detector executable with ``-p`` parameters."""
    return NodeProcess(resolve_executable('detector'),
                       ros_args(dict({'machine_name': MACHINE}, **params)),
                       child_env(domain_id), log)


def stop_cleanly(proc: NodeProcess) -> str:
    """SIGINT; the exit status must be 0 (within the generous bound) and no traceback."""
    code = proc.stop(signal.SIGINT, timeout=30.0)
    out = proc.output()
    assert code == 0, f'detector exited {code} after SIGINT:\n{out}'
    assert 'Traceback' not in out and 'RuntimeError' not in out, out
    return out


@pytest.mark.slow
def test_connect_without_a_viewer_warns_and_exits_0_on_sigint(tmp_path: Path) -> None:
    """rerun_mode connect, nothing listening: warned in the log and on /diagnostics."""
    address = f'rerun+http://127.0.0.1:{free_port()}/proxy'
    with reserve_domain_id() as domain_id:
        listener = DiagnosticsListener(domain_id, 'rerun_listener')
        proc = start_detector(domain_id, tmp_path / 'detector.log',
                              {'rerun_mode': 'connect', 'rerun_address': address})
        try:
            rec = listener.wait_for(
                lambda r: r['hardware_id'] == MACHINE
                and r['values'].get('rerun_viewer', '').startswith('no Rerun viewer listens'),
                timeout=90.0)
            assert rec is not None, proc.output()
            assert address in rec['values']['rerun_viewer']
            out = stop_cleanly(proc)
        finally:
            proc.kill()
            listener.close()
    assert f'no Rerun viewer listens at {address}' in out


@pytest.mark.slow
@pytest.mark.e2e
def test_a_restarted_detector_keeps_the_previous_recording(tmp_path: Path) -> None:
    """Two runs on the same rerun_path: two complete recordings, the first untouched."""
    import hashlib

    from rotor_monitor.demo import recording_contents, report_source, verify_recording

    path = tmp_path / 'recordings' / 'rotor_monitor.rrd'

    def windows_at_least(n: int):
        return lambda r: (r['hardware_id'] == MACHINE and report_source(r) == 'detector'
                          and int(r['values'].get('windows', '0') or 0) >= n)

    with reserve_domain_id() as domain_id:
        listener = DiagnosticsListener(domain_id, 'rerun_listener')
        sim = NodeProcess(resolve_executable('sim'), ros_args({'machine_name': MACHINE}),
                          child_env(domain_id), tmp_path / 'sim.log')
        procs = [sim]
        try:
            digest = None
            for run in range(2):
                since = len(listener.snapshot())
                det = start_detector(domain_id, tmp_path / f'detector{run}.log',
                                     {'rerun_mode': 'save', 'rerun_path': str(path)})
                procs.append(det)
                got = listener.wait_for(windows_at_least(3), timeout=120.0,
                                        since=since)
                assert got is not None, det.output() + sim.output()
                stop_cleanly(det)
                if run == 0:
                    digest = hashlib.sha256(path.read_bytes()).hexdigest()
        finally:
            for p in procs:
                p.kill()
            listener.close()
    files = sorted(path.parent.glob('*.rrd'))
    assert len(files) == 2, files
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest  # run 1 untouched
    second = next(f for f in files if f != path)
    assert second.stem.startswith('rotor_monitor_') and second.stem.endswith('Z')
    # Said once, in the node's log (not again by Python's last-resort handler).
    assert (tmp_path / 'detector1.log').read_text().count('holds a previous run') == 1
    for f in files:
        ok, out = verify_recording(f)
        assert ok, out
        # Read back with the SDK: each holds probe data of its own run.
        assert recording_contents(f).get('/traces/probes', {}).get('stamp', 0) > 0, f
