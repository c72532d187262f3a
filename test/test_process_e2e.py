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
from rotor_monitor.demo import regime_segments
from support.rig import (assert_clean_exit, assert_recording_complete, BASE,  # noqa: I100
                         MACHINE, outputs, Rig, STALE_LEVEL)


def core_regime(omega: float, mu: float) -> Regime:
    """Regime of the steady period the core reaches from backward whirl (no ROS)."""
    sim = Simulator(RotorParams(mu=mu, omega=omega, **BASE))
    sim.advance(2000, 0.2)  # τ = 400: long past the transient (ζ = 0.05)
    p = sim.last_period
    return regime_from_stats(p.contact_fraction[-1], p.tau_rel[-1], int(p.crossings[-1]),
                             p.vrel_mean[-1])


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
        f'{regime_segments(rig.detector_reports())}\n{outputs(rig)}')
    # Enough windows for every view of the recording (the cascade is logged every 5th).
    assert rig.wait_windows(12, timeout=30.0), outputs(rig)
    assert_clean_exit(sim)
    assert_clean_exit(detector)
    assert_recording_complete(rig.recording)


@pytest.mark.slow
@pytest.mark.e2e
def test_sim_restart_detector_goes_stale_then_resynchronises(rig: Rig):
    """Stop the sim (SIGTERM) under a running detector: STALE, then back on a restart."""
    omega, mu = 0.4, 0.2
    expected = core_regime(omega, mu).value
    detector = rig.start_detector(mu)
    sim = rig.start_sim(omega, mu)
    assert rig.wait_regime(expected, timeout=60.0), outputs(rig)
    assert_clean_exit(sim, signal.SIGTERM)
    mark = len(rig.listener.snapshot())
    stale = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and r['level'] == STALE_LEVEL
        and r['topic'] == '/diagnostics' and 'detector' in r['name'], 30.0, since=mark)
    assert stale is not None, f'no STALE report after the sim stopped\n{outputs(rig)}'
    assert detector.running()
    after_stale = rig.listener.snapshot().index(stale)
    rig.start_sim(omega, mu)
    assert rig.wait_regime(expected, timeout=60.0, since=after_stale), (
        f'detector did not resynchronise: {regime_segments(rig.detector_reports(mark))}\n'
        f'{outputs(rig)}')
    assert len([p for p in rig.procs if p.argv[0].endswith('detector')]) == 1
    assert_clean_exit(rig.procs[-1])
    assert_clean_exit(detector, signal.SIGTERM)
    assert_recording_complete(rig.recording)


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
    assert rig.wait_regime(expected, timeout=600.0), outputs(rig)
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
    assert_clean_exit(sim)
    assert_clean_exit(detector)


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
    assert_clean_exit(sim, signal.SIGTERM)
    assert_clean_exit(detector)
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
    assert error is not None, outputs(rig)
    mark = len(rig.listener.snapshot())
    second = rig.start_sim(omega, mu)
    fault = rig.listener.wait_for(
        lambda r: r['hardware_id'] == MACHINE and 'multiple_publishers' in r['message'],
        60.0, since=mark)
    assert fault is not None, outputs(rig)
    assert '2 publishers on probes' in fault['message']
    start = rig.listener.snapshot().index(fault)
    assert rig.wait_windows(int(fault['values']['windows']) + 6, 60.0), outputs(rig)
    after = _detector_records(rig, since=mark)
    assert all(r['level'] == 2 for r in after), [(r['level'], r['message']) for r in after]
    later = _detector_records(rig, since=start)
    assert later and all('sustained dry whip' in r['message'] for r in later)
    assert_clean_exit(second)
    assert_clean_exit(sim)
    assert_clean_exit(detector)
