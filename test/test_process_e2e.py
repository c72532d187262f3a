# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Process-level tests: sim and detector as separate OS processes over DDS on localhost.

Both are started through the installed executables (``<prefix>/lib/rotor_monitor/<exe>``,
resolved from the ament index as ``ros2 run`` does) in a DDS domain reserved for the
test; the test listens on /diagnostics in-process. The regime the detector must report
is the one the core integrator predicts for the same machine, run here independently.
"""

from pathlib import Path
import signal
import time
from typing import Any, Dict, List

import pytest

from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.demo import (recording_contents, regime_segments, report_source, ros_args,
                                split_reports, verify_recording)
from rotor_monitor.demo.processes import (child_env, DiagnosticsListener, NodeProcess,
                                          resolve_executable)
from support.domains import reserve_domain_id  # noqa: I100 - the tests' helpers

MACHINE = 'e2e_rotor'
# The paper's base set (docs/model.md) on f_n = 100 Hz: Ω = 1 is 6000 rpm.
BASE = {'beta': 0.04, 'zeta': 0.05, 'gamma': 0.05, 'r0': 1.05, 'rd': 21.0}
RPM_PER_OMEGA = 6000.0
STALE_LEVEL = 3  # diagnostic_msgs/DiagnosticStatus.STALE
# Entities (or entity trees, ending in '/') of the detector's recording that must hold
# data on the stamp timeline (rotor_monitor/viz/).
ENTITIES = ('/traces/probes', '/cascade/image', '/orbit/unfiltered', '/spectrum/',
            '/cascade/', '/kinematics/vrel', '/regime/state', '/speed/rotor',
            '/speed/critical')


def core_regime(omega: float, mu: float) -> Regime:
    """Regime of the steady period the core reaches from backward whirl (no ROS)."""
    sim = Simulator(RotorParams(mu=mu, omega=omega, **BASE))
    sim.advance(2000, 0.2)  # τ = 400: long past the transient (ζ = 0.05)
    p = sim.last_period
    return regime_from_stats(p.contact_fraction[-1], p.tau_rel[-1], int(p.crossings[-1]),
                             p.vrel_mean[-1])


# -- sim and detector as processes ------------------------------------------------------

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


@pytest.fixture
def rig(tmp_path: Path):
    """Yield a Rig in a DDS domain reserved for this test."""
    with reserve_domain_id() as domain_id:
        rig = Rig(domain_id, tmp_path)
        try:
            yield rig
        finally:
            rig.close()


def _outputs(rig: Rig) -> str:
    return '\n'.join(f'--- {p.argv[0]} ---\n{p.output()}' for p in rig.procs)


def _assert_clean_exit(proc: NodeProcess, sig: int = signal.SIGINT) -> None:
    code = proc.stop(sig, timeout=20.0)
    out = proc.output()
    assert code == 0, f'{proc.argv[0]} exited {code} after {sig!r}:\n{out}'
    assert 'Traceback' not in out, out


def _assert_recording_complete(path: Path) -> None:
    ok, out = verify_recording(path)
    assert ok, out
    contents = recording_contents(path)
    for entity in ENTITIES:
        rows = sum(c.get('stamp', 0) for path, c in contents.items()
                   if path == entity or (entity.endswith('/') and path.startswith(entity)))
        assert rows > 0, f'{entity} has no data on the stamp timeline: {sorted(contents)}'


@pytest.mark.slow
@pytest.mark.e2e
@pytest.mark.parametrize('omega, mu, paper', [
    (0.8, 0.3, Regime.PURE_ROLLING),   # the paper's Fig. 3
    (0.4, 0.2, Regime.STICK_SLIP),     # the paper's Fig. 6
])
def test_detector_reports_the_regime_the_core_predicts(rig: Rig, omega: float, mu: float,
                                                       paper: Regime):
    """Detector over DDS names the core's regime; SIGINT: both exit 0; .rrd complete."""
    expected = core_regime(omega, mu)
    assert expected == paper  # the core reproduces the paper before it judges the detector
    detector = rig.start_detector(mu)
    sim = rig.start_sim(omega, mu)
    assert rig.wait_regime(expected.value, timeout=60.0), (
        f'detector never reported {expected.value} 3 times in a row; reports: '
        f'{regime_segments(rig.detector_reports())}\n{_outputs(rig)}')
    # Enough windows for every view of the recording (the cascade is logged every 5th).
    assert rig.wait_windows(12, timeout=30.0), _outputs(rig)
    _assert_clean_exit(sim)
    _assert_clean_exit(detector)
    _assert_recording_complete(rig.recording)


@pytest.mark.slow
@pytest.mark.e2e
def test_sim_restart_detector_goes_stale_then_resynchronises(rig: Rig):
    """Stop the sim (SIGTERM) under a running detector: STALE, then back on a restart."""
    omega, mu = 0.4, 0.2
    expected = core_regime(omega, mu).value
    detector = rig.start_detector(mu)
    sim = rig.start_sim(omega, mu)
    assert rig.wait_regime(expected, timeout=60.0), _outputs(rig)
    _assert_clean_exit(sim, signal.SIGTERM)
    mark = len(rig.listener.snapshot())
    stale = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and r['level'] == STALE_LEVEL
        and r['topic'] == '/diagnostics' and 'detector' in r['name'], 30.0, since=mark)
    assert stale is not None, f'no STALE report after the sim stopped\n{_outputs(rig)}'
    assert detector.running()
    after_stale = rig.listener.snapshot().index(stale)
    rig.start_sim(omega, mu)
    assert rig.wait_regime(expected, timeout=60.0, since=after_stale), (
        f'detector did not resynchronise: {regime_segments(rig.detector_reports(mark))}\n'
        f'{_outputs(rig)}')
    assert len([p for p in rig.procs if p.argv[0].endswith('detector')]) == 1
    _assert_clean_exit(rig.procs[-1])
    _assert_clean_exit(detector, signal.SIGTERM)
    _assert_recording_complete(rig.recording)


# -- deployment faults (issue 13) -------------------------------------------------------

def _detector_records(rig: Rig, since: int = 0) -> List[Dict[str, Any]]:
    return [r for r in rig.listener.snapshot()[since:]
            if r['hardware_id'] == MACHINE and r['topic'] == '/diagnostics'
            and r['name'] == f'detector: {MACHINE}']


def _log_stamp_ns(output: str, needle: str) -> int:
    """ROS log time [ns] of the first line with ``needle`` ('[INFO] [sec.nsec] [...]')."""
    line = next(ln for ln in output.splitlines() if needle in ln)
    sec, nsec = line.split('] [')[1].split('.')
    return int(sec) * 1_000_000_000 + int(nsec)


@pytest.mark.slow
@pytest.mark.e2e
def test_cold_start_compiles_before_the_clock_starts_and_reports_starting(
        rig: Rig, tmp_path: Path):
    """
    Empty numba cache (a first start after an install), both nodes at once, real time.

    The detector says 'starting: compiling analysis code' on /diagnostics meanwhile, then
    analyses without a false STALE or a resynchronisation; the sim takes its time origin
    after its compile (its stamps do not start tens of seconds in the past).
    """
    rig.env['NUMBA_CACHE_DIR'] = str(tmp_path / 'empty_numba_cache')
    omega, mu = 0.4, 0.2
    expected = core_regime(omega, mu).value
    # A stale timeout far above a loaded machine's hiccups, far below a first compile.
    detector = rig.start_detector(mu, stale_timeout_s=10.0)
    sim = rig.start_sim(omega, mu)
    assert rig.wait_regime(expected, timeout=600.0), _outputs(rig)
    records = _detector_records(rig)
    starting = [r for r in records if r['message'].startswith(
        'starting: compiling analysis code')]
    assert starting, f'no starting status: {[r["message"] for r in records]}'
    assert all(r['level'] == STALE_LEVEL for r in starting)
    # After the first analysed window nothing is STALE: the stream never stopped.
    first = next(i for i, r in enumerate(records) if r['values'].get('windows', '0') != '0')
    assert all(r['level'] != STALE_LEVEL for r in records[first:]), [
        r['message'] for r in records[first:] if r['level'] == STALE_LEVEL]
    det_out = detector.output()
    assert 'analysis code compiled' in det_out and 'resynchronised' not in det_out, det_out
    assert 'probe stream stale' not in det_out, det_out
    # The sim's time origin (the stamp of its sample 0) follows its compile.
    truth = next(r['values'] for r in rig.listener.snapshot() if r['topic'] == 'sim/ground_truth')
    ns_per_sample = 100_000  # the sim's default 10 kHz
    samples_before = int(truth['sequence']) * int(truth['samples'])
    epoch_ns = int(truth['stamp_ns']) - samples_before * ns_per_sample
    assert epoch_ns > _log_stamp_ns(sim.output(), 'simulation code compiled'), sim.output()
    _assert_clean_exit(sim)
    _assert_clean_exit(detector)


@pytest.mark.slow
@pytest.mark.e2e
def test_interrupt_while_compiling_exits_cleanly(rig: Rig, tmp_path: Path):
    """SIGINT/SIGTERM while the nodes still compile (empty cache): exit 0, no traceback."""
    rig.env['NUMBA_CACHE_DIR'] = str(tmp_path / 'empty_numba_cache')
    detector = rig.start_detector(0.2)
    sim = rig.start_sim(0.4, 0.2)
    assert rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and r['message'].startswith('starting:'),
        120.0) is not None, detector.output()
    deadline = time.monotonic() + 120.0
    while 'compiling the simulation code' not in sim.output():
        assert time.monotonic() < deadline and sim.running(), sim.output()
        time.sleep(0.1)
    _assert_clean_exit(sim, signal.SIGTERM)
    _assert_clean_exit(detector)
    assert 'simulation code compiled' not in sim.output()  # it was still compiling


@pytest.mark.slow
@pytest.mark.e2e
def test_a_second_sim_is_reported_and_does_not_lower_the_dry_whip_error(rig: Rig):
    """Dry whip at ERROR, then a second sim on probes: multiple_publishers, still ERROR."""
    omega, mu = 0.8, 0.3                      # the paper's Fig. 3: pure rolling
    detector = rig.start_detector(mu)
    sim = rig.start_sim(omega, mu)
    error = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and 'sustained dry whip' in r['message'],
        90.0)
    assert error is not None, _outputs(rig)
    mark = len(rig.listener.snapshot())
    second = rig.start_sim(omega, mu)
    fault = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and 'multiple_publishers' in r['message'],
        60.0, since=mark)
    assert fault is not None, _outputs(rig)
    assert '2 publishers on probes' in fault['message']
    start = rig.listener.snapshot().index(fault)
    assert rig.wait_windows(int(fault['values']['windows']) + 6, 60.0), _outputs(rig)
    after = _detector_records(rig, since=mark)
    assert all(r['level'] == 2 for r in after), [(r['level'], r['message']) for r in after]
    later = _detector_records(rig, since=start)
    assert later and all('sustained dry whip' in r['message'] for r in later)
    _assert_clean_exit(second)
    _assert_clean_exit(sim)
    _assert_clean_exit(detector)
