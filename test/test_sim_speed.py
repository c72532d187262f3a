"""The sim's speed profile (rotor_monitor.sim.speed): constant, run-up, coast-down."""

import pytest

from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.speed import SpeedProfile


def test_ramp_profile_is_linear_and_holds_the_end_speed():
    """Run-up and coast-down at the given rate from the profile start, then hold."""
    up = SpeedProfile(SimConfig(profile='ramp', ramp_start_rpm=600.0, ramp_end_rpm=1200.0,
                                ramp_rate_rpm_per_s=300.0), t0_s=10.0)
    assert up.rpm_at(0.0) == 600.0 and up.rpm_at(10.0) == 600.0
    assert up.rpm_at(11.0) == pytest.approx(900.0)
    assert up.rpm_at(12.0) == pytest.approx(1200.0) and up.rpm_at(99.0) == 1200.0
    assert up.ramp_end_s() == pytest.approx(12.0)
    down = SpeedProfile(SimConfig(profile='ramp', ramp_start_rpm=3000.0, ramp_end_rpm=0.0,
                                  ramp_rate_rpm_per_s=1000.0))
    assert down.rpm_at(1.5) == pytest.approx(1500.0) and down.rpm_at(5.0) == 0.0
    const = SpeedProfile(SimConfig(speed_rpm=1234.0, profile='constant'))
    assert const.rpm_at(0.0) == const.rpm_at(1e6) == 1234.0
