"""The sim's ground truth (rotor_monitor.sim.truth): exact block statistics, SI values."""

import math

import numpy as np
import pytest

from rotor_monitor.core.analytic import critical_speed, rolling_radius, rolling_whirl_speed
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator, Trajectory
from rotor_monitor.core.trajectory import Events
from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.truth import block_stats, ground_truth, TRUTH_KEYS


def _traj(modes, vrel, ev_tau=(), ev_kind=(), ev_mode=(), dt=1.0):
    n = len(modes)
    z = np.zeros(n)
    ev = Events(np.asarray(ev_tau, dtype=float), np.asarray(ev_kind, dtype=np.int8),
                np.asarray(ev_mode, dtype=np.int8), np.zeros(len(ev_tau)),
                np.zeros(len(ev_tau)))
    return Trajectory(tau=np.arange(n) * dt, x=z, y=z, r=z + 2.0, dr=z, phi=z, dphi=z - 0.5,
                      theta=z, vrel=np.asarray(vrel, dtype=float),
                      mode=np.asarray(modes, dtype=np.int8), events=ev)


def test_block_stats_sum_the_time_between_events():
    """Durations by hand: stick 0–2.5, slip 2.5–7, stick 7–10 of a 10-long block."""
    S, P = int(Mode.STICK), int(Mode.SLIP_POS)
    modes = [S, S, S, P, P, P, P, S, S, S]
    tr = _traj(modes, [0, 0, 0, .1, .2, .3, .2, 0, 0, 0], ev_tau=[2.5, 7.0],
               ev_kind=[EventKind.SLIP, EventKind.STICK], ev_mode=[P, S])
    st = block_stats(tr, 10.0)
    assert st.duration == 10.0
    assert st.contact_fraction == 1.0
    assert st.stick_fraction == pytest.approx(0.55, abs=1e-15)
    assert (st.crossings, st.sticks, st.slips) == (0, 1, 1)
    assert st.mean_vrel == pytest.approx(0.08)
    assert st.regime == Regime.STICK_SLIP
    # Events outside (τ0, τ_end] and out of order are handled.
    tr2 = _traj(modes, np.zeros(10), ev_tau=[7.0, 2.5, 11.0],
                ev_kind=[EventKind.STICK, EventKind.SLIP, EventKind.SLIP],
                ev_mode=[S, P, P])
    assert block_stats(tr2, 10.0).stick_fraction == pytest.approx(0.55, abs=1e-15)


def test_block_stats_regimes_without_events_are_exact():
    """A block in one mode has fractions exactly 0 or 1 and the matching regime."""
    n = 8
    stick = block_stats(_traj([int(Mode.STICK)] * n, np.zeros(n)), 8.0)
    assert (stick.contact_fraction, stick.stick_fraction) == (1.0, 1.0)
    assert stick.regime == Regime.PURE_ROLLING
    free = block_stats(_traj([int(Mode.FREE)] * n, np.zeros(n)), 8.0)
    assert (free.contact_fraction, free.regime) == (0.0, Regime.NO_CONTACT)
    assert math.isnan(free.mean_vrel)
    fwd = block_stats(_traj([int(Mode.SLIP_POS)] * n, np.ones(n)), 8.0)
    assert fwd.regime == Regime.FORWARD_RUB
    back = block_stats(_traj([int(Mode.SLIP_NEG)] * n, -np.ones(n)), 8.0)
    assert back.regime == Regime.BACKWARD_SLIP
    F, P = int(Mode.FREE), int(Mode.SLIP_POS)
    rub = block_stats(_traj([F, F, P, P, F, F, F, F], np.ones(8), ev_tau=[1.5, 3.5],
                            ev_kind=[EventKind.CONTACT, EventKind.SEPARATION],
                            ev_mode=[P, F]), 8.0)
    assert rub.contact_fraction == pytest.approx(0.25) and rub.contacts == 1
    assert rub.regime == Regime.INTERMITTENT_RUB


def test_ground_truth_of_pure_rolling_matches_the_analytic_solution():
    """Without unbalance at Ω = 0.4, μ = 0.2 the backward start rolls at the analytic R."""
    cfg = SimConfig(unbalance=False)
    sim = Simulator(cfg.rotor_params(2400.0))
    traj = sim.advance(512, cfg.dt_tau)
    regime, values = ground_truth(cfg, traj, sim.tau, 2400.0, sim.tau_rel_last_period,
                                  123, 4)
    truth = dict(zip(TRUTH_KEYS, values))
    assert len(values) == len(TRUTH_KEYS) == len(set(TRUTH_KEYS))
    assert regime == Regime.PURE_ROLLING and truth['regime'] == 'pure_rolling'
    assert (truth['contact'], truth['sticking'], truth['mode']) == ('true', 'true', 'stick')
    r_roll = float(rolling_radius(0.4, 0.04, 1.05, 21.0))
    assert float(truth['radius']) == pytest.approx(r_roll, rel=1e-9)
    assert float(truth['radius_m']) == pytest.approx(r_roll * 2e-4, rel=1e-9)
    w = float(rolling_whirl_speed(0.4, 0.04, 1.05, 21.0))
    assert float(truth['whirl_speed']) == pytest.approx(w, rel=1e-9)
    assert float(truth['whirl_hz']) == pytest.approx(w * 100.0, rel=1e-9) and w < 0
    assert abs(float(truth['vrel'])) < 1e-12 and float(truth['tau_rel']) == 1.0
    assert float(truth['omega']) == pytest.approx(0.4)
    oc = float(critical_speed(0.2, 0.04, 0.05, 0.05, 1.05, 21.0))
    assert float(truth['omega_c']) == pytest.approx(oc, rel=1e-12)
    assert float(truth['omega_c_rpm']) == pytest.approx(oc * 6000.0, rel=1e-12)
    assert truth['stamp_ns'] == '123' and truth['sequence'] == '4'
    assert truth['last_sample_ns'] == str(123 + 511 * 100_000)
    # Below μ_lim there is no critical speed: 'nan', not an error.
    _, values = ground_truth(cfg.replace(mu=0.1), traj, sim.tau, 2400.0, None, 0, 0)
    truth = dict(zip(TRUTH_KEYS, values))
    assert truth['omega_c'] == 'nan' and truth['tau_rel'] == 'nan'
