# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Sim and detector as OS processes for the process-level tests, as ``ros2 run`` starts them.

Both executables are resolved from the ament index (``<prefix>/lib/rotor_monitor/<exe>``)
and run in a DDS domain reserved for the test, which listens on /diagnostics in-process
(the ``rig`` fixture of conftest.py).
"""

from pathlib import Path
import signal
import time
from typing import Any, Dict, List

from rotor_monitor.demo import (recording_contents, report_source, ros_args, split_reports,
                                verify_recording)
from rotor_monitor.demo.processes import (child_env, DiagnosticsListener, NodeProcess,
                                          resolve_executable)

MACHINE = 'e2e_rotor'
# The paper's base set (MODEL.md) on f_n = 100 Hz: Ω = 1 is 6000 rpm.
BASE = {'beta': 0.04, 'zeta': 0.05, 'gamma': 0.05, 'r0': 1.05, 'rd': 21.0}
RPM_PER_OMEGA = 6000.0
STALE_LEVEL = 3  # diagnostic_msgs/DiagnosticStatus.STALE
# Entities (or entity trees, ending in '/') of the detector's recording that must hold
# data on the stamp timeline (rotor_monitor/rerun_log.py; the spectrum's entities depend
# on the rerun-sdk version).
ENTITIES = ('/traces/probes', '/cascade/image', '/orbit/unfiltered', '/spectrum/',
            '/cascade/', '/kinematics/vrel', '/regime/state', '/speed/rotor',
            '/speed/critical')


class Rig:
    """Sim and detector processes plus a /diagnostics listener in one DDS domain."""

    def __init__(self, domain_id: int, tmp_path: Path) -> None:
        """Resolve the executables and start listening."""
        self.domain_id = domain_id
        self.tmp = tmp_path
        self.env = child_env(domain_id)
        self.exe = {n: resolve_executable(n) for n in ('sim', 'detector')}
        self.listener = DiagnosticsListener(domain_id, 'e2e_listener')
        self.procs: List[NodeProcess] = []
        self.recording = tmp_path / 'recording.rrd'

    def start(self, name: str, params: Dict[str, Any]) -> NodeProcess:
        """Start a node with `--ros-args -p` parameters; output goes to tmp_path."""
        log = self.tmp / f'{name}{len(self.procs)}.log'
        proc = NodeProcess(self.exe[name], ros_args(params), self.env, log)
        self.procs.append(proc)
        return proc

    def start_detector(self, mu: float, **params: Any) -> NodeProcess:
        """Start the detector for the test machine, saving its recording."""
        return self.start('detector', {
            'machine_name': MACHINE, 'mu': mu, 'gamma': BASE['gamma'],
            'rerun_mode': 'save', 'rerun_path': str(self.recording), **params})

    def start_sim(self, omega: float, mu: float) -> NodeProcess:
        """Start the sim at constant speed from backward whirl."""
        return self.start('sim', {
            'machine_name': MACHINE, 'profile': 'constant', 'initial_whirl': 'backward',
            'speed_rpm': omega * RPM_PER_OMEGA, 'mu': mu, 'gamma': BASE['gamma']})

    def detector_reports(self, since: int = 0):
        """(time, regime, rpm) of the detector's statuses received since record `since`."""
        records = self.listener.snapshot()[since:]
        return split_reports(records, 0.0, MACHINE)[0]

    def wait_regime(self, regime: str, timeout: float, since: int = 0,
                    consecutive: int = 3) -> bool:
        """Wait until the detector names `regime` in `consecutive` reports in a row."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            names = [r.regime for r in self.detector_reports(since)]
            run = 0
            for name in names:
                run = run + 1 if name == regime else 0
                if run >= consecutive:
                    return True
            if any(p.crashed() for p in self.procs):
                return False
            time.sleep(0.2)
        return False

    def wait_windows(self, count: int, timeout: float) -> bool:
        """Wait until the detector reports at least `count` analysed windows."""
        def enough(rec: Dict[str, Any]) -> bool:
            return (rec['hardware_id'] == MACHINE and report_source(rec) == 'detector'
                    and int(rec['values'].get('windows', '0') or 0) >= count)
        return self.listener.wait_for(enough, timeout) is not None

    def close(self) -> None:
        """Kill whatever still runs and stop listening."""
        for proc in self.procs:
            proc.kill()
        self.listener.close()


def outputs(rig: Rig) -> str:
    """Return what every process of the rig printed, for failure messages."""
    return '\n'.join(f'--- {p.argv[0]} ---\n{p.output()}' for p in rig.procs)


def assert_clean_exit(proc: NodeProcess, sig: int = signal.SIGINT) -> None:
    """Stop a process with `sig`; it must exit 0 without a traceback."""
    code = proc.stop(sig, timeout=20.0)
    out = proc.output()
    assert code == 0, f'{proc.argv[0]} exited {code} after {sig!r}:\n{out}'
    assert 'Traceback' not in out, out


def assert_recording_complete(path: Path) -> None:
    """Check that the recording verifies and every entity of ENTITIES has data on `stamp`."""
    ok, out = verify_recording(path)
    assert ok, out
    contents = recording_contents(path)
    for entity in ENTITIES:
        rows = sum(c.get('stamp', 0) for path, c in contents.items()
                   if path == entity or (entity.endswith('/') and path.startswith(entity)))
        assert rows > 0, f'{entity} has no data on the stamp timeline: {sorted(contents)}'
