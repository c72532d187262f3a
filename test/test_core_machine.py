"""The machine description (rotor_monitor.core.machine): rules and SI↔model conversions."""

import math

import pytest

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.machine import Machine, MachineError
from rotor_monitor.core.params import MachineScale
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.params.spec import ConfigError
from rotor_monitor.sim.params import SimConfig


def test_conversions_follow_the_scale_of_the_model():
    """τ = ω2 t, r = e R, Ω = ω/ω2, v_rel = e ω2 V_rel, whirl φ' f_n — on another machine."""
    m = Machine(natural_frequency_hz=37.0, eccentricity_m=0.05e-3, clearance_m=0.2e-3,
                disk_radius_m=2e-3)
    omega2 = 2.0 * math.pi * 37.0
    assert m.omega2 == pytest.approx(omega2, rel=1e-15)
    assert (m.r0, m.rd) == pytest.approx((4.0, 40.0), rel=1e-12)
    assert m.omega(1000.0) == pytest.approx(1000.0 * 2 * math.pi / 60 / omega2, rel=1e-15)
    assert m.rpm(m.omega(1234.5)) == pytest.approx(1234.5, rel=1e-14)
    assert m.tau(2.0) == pytest.approx(2.0 * omega2, rel=1e-15)
    assert m.length_m(3.0) == pytest.approx(0.15e-3, rel=1e-15)
    assert m.slip_speed_m_s(2.0) == pytest.approx(2.0 * 0.05e-3 * omega2, rel=1e-15)
    assert m.whirl_hz(-0.5) == pytest.approx(-18.5, rel=1e-15)
    assert m.scale == MachineScale(37.0, 0.05e-3)
    p = m.rotor_params(1000.0, unbalance=False)
    assert (p.r0, p.rd, p.omega) == pytest.approx((4.0, 40.0, m.omega(1000.0)))
    assert p.unbalance is False
    assert m.critical_speed() == pytest.approx(float(critical_speed(0.2, 0.04, 0.05, 0.05,
                                                                    4.0, 40.0)), rel=1e-15)


@pytest.mark.parametrize('ax, ay', [(45.0, 100.0), (0.0, 30.0), (10.0, 190.0 - 1.0)])
def test_any_non_parallel_probe_pair_is_a_machine(ax, ay):
    """Non-orthogonal pairs fix X and Y too: both nodes accept them."""
    for cls in (Machine, SimConfig, DetectorConfig):
        assert cls(probe_x_angle_deg=ax, probe_y_angle_deg=ay).probe_y_angle_deg == ay


@pytest.mark.parametrize('changes, name', [
    ({'probe_x_angle_deg': 45.0, 'probe_y_angle_deg': 225.0}, 'probe_y_angle_deg'),
    ({'probe_x_angle_deg': 10.0, 'probe_y_angle_deg': 10.3}, 'probe_y_angle_deg'),
    ({'clearance_m': 5e-3}, 'clearance_m'),
    ({'machine_name': ' '}, 'machine_name'),
])
def test_both_nodes_refuse_a_broken_machine_with_the_same_message(changes, name):
    """One rule set: Machine, SimConfig and DetectorConfig name the same field, same text."""
    with pytest.raises(MachineError) as err:
        Machine(**changes)
    assert err.value.name == name
    for cls in (SimConfig, DetectorConfig):
        with pytest.raises(ConfigError) as node_err:
            cls(**changes)
        assert str(node_err.value) == str(err.value)
