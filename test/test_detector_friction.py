# Copyright 2024 rotor_monitor maintainers
# Licensed under the Apache License, Version 2.0
"""
The friction estimator wired into DetectorCore (issue 16), against the exact core.

A coast-down through Ω_c is simulated with the exact Filippov core (rotor_monitor.core
.simulate.Simulator, backward start), measured by two probes with 1 µm noise, packed by
hand from the wire format (support.signals) and fed to a DetectorCore whose typed μ is
wrong by a factor of two.  Truth: the simulated μ and Eq. (19) at it
(core.analytic.critical_speed).  Two machines (f_n, β, ζ, γ, probe layout), one with
the typed μ too high and one too low.
"""

import math
from types import SimpleNamespace
from typing import Any, Dict, List, Tuple

import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.detector.core import DetectorCore
from rotor_monitor.detector.friction import FrictionSetup, FrictionTracker, mu_choice
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.friction import WindowObservation
from rotor_monitor.interface.diagnostics import WARN
from rotor_monitor.viz import RerunLogger
from support.signals import pack, probe_readings  # noqa: I100 - the tests' helpers

BLOCK = 2048
EPOCH_NS = 1_700_000_000_000_000_000

#: (machine parameters, true μ, typed μ): typed twice the truth, and half of it.
CASES = [
    ({}, 0.25, 0.5),
    ({'natural_frequency_hz': 60.0, 'beta': 0.08, 'zeta': 0.04, 'gamma': 0.02,
      'probe_x_angle_deg': 0.0, 'probe_y_angle_deg': 90.0, 'sample_rate_hz': 6000.0},
     0.3, 0.15),
]


class Run:
    """A DetectorCore with captured /diagnostics and a coast-down of the exact core."""

    def __init__(self, machine: Dict[str, Any], mu: float, typed: float,
                 seconds: float = 10.0) -> None:
        """Simulate the coast-down from 1.6 Ω_c to 0.6 Ω_c and build the core."""
        self.cfg = DetectorConfig(rerun_mode='off', mu=typed, **machine)
        p = self.cfg.model.replace(mu=mu)
        self.omega_c = float(critical_speed(mu, p.beta, p.zeta, p.gamma, p.r0, p.rd))
        fs = self.cfg.sample_rate_hz
        sim = Simulator(p.replace(omega=1.6 * self.omega_c), start='backward')
        sim.run_until(200.0)
        n = int(seconds * fs) // BLOCK * BLOCK
        tr = sim.advance(n, self.cfg.scale.omega2 / fs, omega_end=0.6 * self.omega_c)
        e = self.cfg.scale.eccentricity_m
        px, py = probe_readings(e * tr.x, e * tr.y,
                                (self.cfg.probe_x_angle_deg, self.cfg.probe_y_angle_deg))
        rng = np.random.default_rng(16)
        px, py = px + rng.normal(0.0, 1e-6, n), py + rng.normal(0.0, 1e-6, n)
        phase = np.mod(tr.theta, 2.0 * math.pi)
        t_off = np.arange(BLOCK) / fs
        self.msgs = [pack(EPOCH_NS + int(round(k * BLOCK * 1e9 / fs)), t_off,
                          px[k * BLOCK:(k + 1) * BLOCK], py[k * BLOCK:(k + 1) * BLOCK],
                          phase[k * BLOCK:(k + 1) * BLOCK]) for k in range(n // BLOCK)]
        self.diags: List[Any] = []
        self.core = DetectorCore(self.cfg, self._publish, lambda level, text: None,
                                 rerun=RerunLogger('off'), clock=lambda: 0.0)

    def _publish(self, topic: str, payload: Any) -> None:
        if topic == 'diagnostics':
            self.diags.append(payload)

    def feed(self, msgs: List[Any]) -> None:
        """Pass blocks to the core."""
        for m in msgs:
            self.core.on_probes(m)

    def values(self) -> Tuple[int, str, Dict[str, str]]:
        """Level, message and key/values of the current status."""
        st = self.core.current_status()
        return st.level, st.message, dict(st.values)


@pytest.mark.parametrize('machine,mu,typed', CASES)
def test_coast_down_estimates_mu_and_replaces_the_typed_one(machine, mu, typed):
    """μ from a coast-down: interval holds the truth, the model check uses it, typed flagged."""
    run = Run(machine, mu, typed)
    try:
        # The coast-down down to 1 s before its end, then every window folded in.
        tail = max(3, int(1.0 * run.cfg.sample_rate_hz / BLOCK))
        run.feed(run.msgs[:-tail])
        assert run.core.friction.sync(120.0)
        level, message, kv = run.values()
        lo, hi = float(kv['friction_mu_lo']), float(kv['friction_mu_hi'])
        assert lo <= mu <= hi, (kv['friction_text'], mu)
        assert hi - lo < 0.2 * mu            # a real interval, not the prior
        assert kv['friction_mu_lower_bounded'] == kv['friction_mu_upper_bounded'] == 'true'
        assert int(kv['friction_onsets']) >= 1     # the coast-down's loss of backward whirl
        # Ω_c of Eq. (19) at the true μ inside the estimate's Ω_c interval [rpm].
        rpm = run.cfg.scale.speed_rpm
        oc_lo, oc_hi = (float(kv[f'friction_omega_c_{s}']) for s in ('lo', 'hi'))
        assert oc_lo <= run.omega_c <= oc_hi
        assert math.isclose(float(kv['friction_omega_c_rpm']),
                            rpm(float(kv['friction_omega_c'])), rel_tol=1e-9)
        assert abs(float(kv['friction_omega_c_rpm']) - rpm(run.omega_c)) <= \
            rpm(oc_hi) - rpm(oc_lo)
        # The typed μ (2x off) is flagged at WARN in the message and in its key.
        assert kv['typed_mu_check'].startswith('flagged: ')
        assert f'typed mu {typed:.3f} is far outside' in message and level >= WARN
        assert int(kv['friction_dropped']) == 0 and kv['friction_error'] == ''

        # The next windows run the model check with the estimate, and say so.
        run.feed(run.msgs[-tail:])
        _, _, kv = run.values()
        assert kv['mu_source'] == 'estimate'
        mu_used = float(kv['mu_used'])
        assert lo <= mu_used <= hi
        m = run.cfg.model
        assert math.isclose(float(kv['omega_c']), float(critical_speed(
            mu_used, m.beta, m.zeta, m.gamma, m.r0, m.rd)), rel_tol=1e-9)
        assert kv['analytic'].startswith(f'mu {mu_used:.3f} (estimate)')
        speed = float(kv['omega'])
        assert math.isclose(float(kv['omega_over_omega_c']), speed / float(kv['omega_c']),
                            rel_tol=1e-9)
    finally:
        run.core.close()


def test_typed_mu_until_bounded_and_off_switch():
    """Before any backward whirl the typed μ is used; friction_estimation false: no keys."""
    run = Run({}, 0.25, 0.5, seconds=1.0)
    try:
        level, _, kv = run.values()
        assert kv['friction_windows'] == '0'
        assert kv.get('friction_text', 'mu not constrained yet').startswith(
            'mu not constrained yet')
        assert mu_choice(0.5, None) == (0.5, 'typed')
        run.core.reconfigure(run.cfg.replace(friction_estimation=False))
        assert run.core.friction is None
        run.feed(run.msgs)
        _, _, kv = run.values()
        assert kv['mu_source'] == 'typed' and float(kv['mu_used']) == 0.5
        assert not any(k.startswith('friction_') or k == 'typed_mu_check' for k in kv)
        m = run.cfg.model
        assert math.isclose(float(kv['omega_c']), float(critical_speed(
            0.5, m.beta, m.zeta, m.gamma, m.r0, m.rd)), rel_tol=1e-9)
    finally:
        run.core.close()


def test_machine_change_rebuilds_the_estimator_typed_mu_does_not():
    """A new γ (or machine) replaces the estimator; a new typed μ keeps its windows."""
    run = Run({}, 0.25, 0.5, seconds=2.0)
    try:
        run.feed(run.msgs)
        assert run.core.friction.sync(60.0)
        _, _, kv = run.values()
        n = int(kv['friction_windows'])
        assert n > 0 and kv['friction_rebuilds'] == '1'
        run.core.reconfigure(run.cfg.replace(mu=0.3))
        assert run.core.friction.sync(60.0)
        _, _, kv = run.values()
        assert kv['friction_rebuilds'] == '1' and int(kv['friction_windows']) == n
        assert 'typed mu 0.300' in kv['typed_mu_check']
        run.core.reconfigure(run.cfg.replace(mu=0.3, gamma=0.07))
        assert run.core.friction.sync(60.0)
        _, _, kv = run.values()
        assert kv['friction_rebuilds'] == '2' and kv['friction_windows'] == '0'
        assert float(kv['friction_gamma']) == 0.07
    finally:
        run.core.close()


def test_tracker_drops_the_oldest_when_behind_and_counts():
    """A full queue drops its oldest observation, counts it, and the worker goes on."""
    cfg = DetectorConfig(rerun_mode='off')
    tr = FrictionTracker(FrictionSetup.of(cfg.model, cfg.scale, False), cfg.mu,
                         queue_size=4, summary_period_s=3600.0)
    try:
        obs = [WindowObservation(stamp_s=0.4 * i, duration_s=0.4, omega=0.5,
                                 regime=Regime.NO_CONTACT, tau_rel=0.0, radius=math.nan)
               for i in range(12)]
        assert tr.sync(30.0)   # the worker now sits in its summary period
        for o in obs:
            tr.submit(o)
        snap = tr.latest
        assert (snap.queued, snap.dropped, snap.windows) == (4, 8, 0)
        assert tr.sync(30.0)
        snap = tr.latest
        assert (snap.queued, snap.dropped, snap.windows) == (0, 8, 4)
        assert snap.estimate is not None and snap.estimate.windows == 4
        # A window the estimator cannot take (reversed keyphasor: Ω < 0) is counted.
        kin = SimpleNamespace(r=np.ones(8), omega=-np.ones(8), omega_mean=-1.0,
                              noise_sigma=0.0, stick_fraction=0.0)
        bad = SimpleNamespace(stamp_s=5.0, duration_s=0.4, kinematics=kin,
                              regime=SimpleNamespace(regime=Regime.NO_CONTACT))
        assert not tr.submit_window(bad)
        assert tr.latest.skipped == 1 and tr.latest.queued == 0
    finally:
        tr.close()
