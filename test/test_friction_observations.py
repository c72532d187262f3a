"""What one window tells about μ: the closed forms against the paper's analytic results."""

import math

import numpy as np
import pytest

from rotor_monitor.core.analytic import (critical_speed, eq18_coefficients, mu_lim,
                                         rolling_holds, rolling_radius)
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.friction.observations import (CoastDownOnset, critical_mu,
                                                 rolling_bound, rolling_bound_slope,
                                                 WindowObservation)

MACHINES = [RotorParams(), RotorParams(beta=0.1, zeta=0.03, r0=0.5, rd=10.0),
            RotorParams(beta=0.02, zeta=0.08, r0=2.0, rd=40.0),
            RotorParams(beta=0.2, zeta=0.04, r0=1.5, rd=15.0)]
OMEGAS = np.array([0.02, 0.05, 0.1, 0.3, 0.7, 1.5])


@pytest.mark.parametrize('machine', MACHINES)
@pytest.mark.parametrize('gamma', [0.0, 0.05, 0.12])
def test_critical_mu_inverts_eq19_exactly(machine, gamma):
    # Below R0 sqrt(β) / Rd the rolling radius is inside the clearance: no μ is enough.
    floor = machine.r0 * math.sqrt(machine.beta) / machine.rd
    assert np.isinf(critical_mu(0.999 * floor, machine, gamma))
    omegas = OMEGAS[OMEGAS > floor]
    mu = critical_mu(omegas, machine, gamma)
    assert np.all(mu > mu_lim(machine.beta, machine.zeta, gamma))
    oc = critical_speed(mu, machine.beta, machine.zeta, gamma, machine.r0, machine.rd)
    np.testing.assert_allclose(oc, omegas, rtol=1e-10)
    # ... and it is a root of the paper's Eq. (18) at that speed.
    a, b, c = eq18_coefficients(mu, machine.beta, machine.zeta, gamma, machine.r0,
                                machine.rd)
    scale = np.abs(a * omegas ** 2) + np.abs(b * omegas) + np.abs(c)
    assert np.all(np.abs(a * omegas ** 2 + b * omegas + c) <= 1e-10 * scale)
    # μ_c falls with Ω towards μ_lim.
    assert np.all(np.diff(mu) < 0)


@pytest.mark.parametrize('machine', MACHINES)
def test_rolling_bound_is_the_rolling_condition(machine):
    gamma = 0.05
    floor = machine.r0 * math.sqrt(machine.beta) / machine.rd
    for om in OMEGAS[OMEGAS > floor]:
        r = float(rolling_radius(om, machine.beta, machine.r0, machine.rd))
        b = float(rolling_bound(om, r, machine, gamma))
        assert b == pytest.approx(float(critical_mu(om, machine, gamma)), rel=1e-12)
        # The closed form of rolling_holds (independent code path) switches at the bound.
        assert bool(rolling_holds(om, machine.replace(mu=b * (1 + 1e-9), gamma=gamma)))
        assert not bool(rolling_holds(om, machine.replace(mu=b * (1 - 1e-9), gamma=gamma)))


def test_rolling_bound_with_a_measured_radius():
    m = RotorParams()
    om, r = 0.3, 7.0
    expected = (2 * m.zeta * om * m.rd + 0.05 * r) / (r - m.r0)
    assert float(rolling_bound(om, r, m, 0.05)) == pytest.approx(expected, rel=1e-14)
    h = 1e-6
    fd = (rolling_bound(om, r + h, m, 0.05) - rolling_bound(om, r - h, m, 0.05)) / (2 * h)
    assert float(rolling_bound_slope(om, r, m, 0.05)) == pytest.approx(float(fd), rel=1e-6)
    # No contact solution: nothing bounds μ from a radius inside the clearance.
    assert math.isinf(float(rolling_bound(om, 0.9 * m.r0, m, 0.05)))


def test_coast_down_bracket_maps_onto_mu_through_eq19():
    m = RotorParams()
    onset = CoastDownOnset(0.10, 0.11, 0.0)
    lo, hi = onset.mu_bracket(m, 0.05)
    assert lo < hi
    for mu, om in ((lo, 0.11), (hi, 0.10)):
        assert float(critical_speed(mu, m.beta, m.zeta, 0.05, m.r0, m.rd)) == pytest.approx(
            om, rel=1e-10)


def test_window_observation_validates_and_names_the_field():
    ok = WindowObservation(0.0, 0.4, 0.3, 'stick_slip', 0.5)
    assert ok.regime is Regime.STICK_SLIP and ok.backward
    assert ok.omega_first == ok.omega_last == 0.3
    assert not WindowObservation(0.0, 0.4, 0.3, 'forward_rub', 0.0).backward
    for kwargs, word in (({'tau_rel': 1.5}, 'tau_rel'), ({'omega': math.nan}, 'omega'),
                         ({'omega': -1.0}, 'omega'), ({'stamp_s': math.inf}, 'stamp_s'),
                         ({'tau_sigma': 0.0}, 'tau_sigma'),
                         ({'omega_first': math.nan}, 'omega_first')):
        args = {'stamp_s': 0.0, 'duration_s': 0.4, 'omega': 0.3, 'regime': 'stick_slip',
                'tau_rel': 0.5}
        args.update(kwargs)
        with pytest.raises(ValueError, match=word):
            WindowObservation(**args)
    with pytest.raises(ValueError):
        WindowObservation(0.0, 0.4, 0.3, 'not_a_regime', 0.5)


def test_from_window_of_the_real_analyzer():
    from rotor_monitor.core.params import MachineScale
    from rotor_monitor.core.simulate import Simulator
    from rotor_monitor.dsp import AnalyzerConfig, WindowAnalyzer, WindowSpec

    scale = MachineScale()
    p = RotorParams(mu=0.3, omega=0.3)
    cfg = AnalyzerConfig(sample_rate_hz=10000.0, window=WindowSpec(4096, 0.5, 'hann'),
                         scale=scale, machine=p.replace(mu=0.2))
    sim = Simulator(p, start='backward')
    sim.run_until(400.0)
    tr = sim.advance(4096, scale.omega2 / 10000.0)
    e = scale.eccentricity_m
    px, py = cfg.probes.to_probes(e * tr.x, e * tr.y)
    rng = np.random.default_rng(0)
    res = WindowAnalyzer(cfg).analyze(None, px + rng.normal(0, 1e-6, px.size),
                                      py + rng.normal(0, 1e-6, py.size), tr.theta)
    obs = WindowObservation.from_window(res)
    assert obs.regime is Regime.PURE_ROLLING and obs.backward
    assert obs.omega == pytest.approx(0.3, rel=1e-6)
    assert obs.radius == pytest.approx(float(tr.r.mean()), rel=2e-3)
    assert obs.tau_rel == pytest.approx(1.0, abs=0.01)
    assert obs.duration_s == pytest.approx(0.4096)
    assert 0 < obs.radius_sigma < 0.01
