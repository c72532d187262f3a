# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
Process-level tests: sim and detector as separate OS processes over DDS on localhost.

Both are started through the installed executables (``<prefix>/lib/rotor_monitor/<exe>``,
resolved from the ament index as ``ros2 run`` does) in a DDS domain reserved for the
test; the test listens on /diagnostics in-process. The regime the detector must report
is the one the core integrator predicts for the same machine, run here independently.
"""

import signal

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
