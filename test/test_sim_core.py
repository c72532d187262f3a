"""The sim's core without ROS (rotor_monitor.sim.core): blocks, changes, faults, status."""

import math

import numpy as np
import pytest

from rotor_monitor.core.simulate import Simulator
from rotor_monitor.interface.diagnostics import ERROR, OK, WARN
from rotor_monitor.interface.probe_stream import check_rows
from rotor_monitor.sim.core import SimCore
from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.truth import TRUTH_KEYS
from support.jit import signatures_before_and_after  # noqa: I100 - the tests' helpers

TWO_PI = 2.0 * math.pi


def _offline(cfg, blocks, rng):
    """Run the core integrator and the documented probe formula, without SimCore."""
    ref = Simulator(cfg.rotor_params(cfg.speed_rpm), start=cfg.initial_whirl)
    a = np.radians([cfg.probe_x_angle_deg, cfg.probe_y_angle_deg])
    e = cfg.eccentricity_m
    out = []
    for _ in range(blocks):
        tr = ref.advance(cfg.block_size, cfg.dt_tau)
        noise = rng.standard_normal((cfg.block_size, 2)) * cfg.noise_m_rms
        x = (e * np.cos(a[0])) * tr.x + (e * np.sin(a[0])) * tr.y + noise[:, 0]
        y = (e * np.cos(a[1])) * tr.x + (e * np.sin(a[1])) * tr.y + noise[:, 1]
        out.append((tr, x, y))
    return out, ref


def test_blocks_equal_an_offline_run_of_the_integrator_bit_for_bit():
    """Same machine and seed, no ROS: the rows are the integrator's samples projected."""
    cfg = SimConfig(noise_m_rms=2e-6, noise_seed=7, block_size=300, probe_x_angle_deg=30.0,
                    probe_y_angle_deg=100.0, rate_factor=0.0)
    core = SimCore(cfg)
    expected, ref = _offline(cfg, 4, np.random.default_rng(7))
    stamps = []
    for tr, x, y in expected:
        blk = core.next_block()
        assert np.array_equal(blk.rows[:, 1], x) and np.array_equal(blk.rows[:, 2], y)
        np.testing.assert_allclose(blk.rows[:, 0], np.arange(300) / 10_000.0, rtol=1e-15)
        assert ((blk.rows[:, 3] >= 0) & (blk.rows[:, 3] < TWO_PI)).all()
        truth = dict(zip(TRUTH_KEYS, blk.truth))
        assert float(truth['radius']) == tr.r[-1] and float(truth['vrel']) == tr.vrel[-1]
        assert blk.speed_rad_s == pytest.approx(2400 * TWO_PI / 60, rel=1e-15)
        check_rows(blk.rows, blk.stamp_ns)  # what the stream's decoder would accept
        stamps.append((blk.stamp_ns, blk.end_ns))
    assert float(truth['tau_rel']) == ref.tau_rel_last_period
    assert all(b[0] == a[1] for a, b in zip(stamps, stamps[1:]))  # no gap, no overlap
    assert stamps[0][0] == 0 and stamps[-1][1] == 4 * 300 * 100_000


def test_a_speed_change_continues_from_the_state_and_restarts_the_profile():
    """reconfigure(): the next block runs at the new speed from where the last one ended."""
    cfg = SimConfig(noise_m_rms=0.0, block_size=400, rate_factor=0.0)
    core = SimCore(cfg)
    for _ in range(2):
        core.next_block()
    core.reconfigure(cfg.replace(speed_rpm=3000.0))
    blk = core.next_block()
    assert blk.speed_rpm == 3000.0
    ref = Simulator(cfg.rotor_params(2400.0))
    for _ in range(2):
        ref.advance(400, cfg.dt_tau)
    ref.set_params(cfg.rotor_params(3000.0))
    tr = ref.advance(400, cfg.dt_tau)
    assert float(dict(zip(TRUTH_KEYS, blk.truth))['radius']) == tr.r[-1]
    # A ramp set at run time starts at the current simulated time.
    ramp = cfg.replace(profile='ramp', ramp_start_rpm=600.0, ramp_end_rpm=1200.0,
                       ramp_rate_rpm_per_s=6000.0)
    core.reconfigure(ramp, {'profile'})
    speeds = [core.next_block().speed_rpm for _ in range(3)]
    assert speeds == pytest.approx([600.0, 840.0, 1080.0])


def test_a_fault_stops_the_blocks_and_a_change_restarts_on_schedule():
    """An integrator failure: no blocks, ERROR; the next change restarts at the next stamp."""
    cfg = SimConfig(block_size=200, rate_factor=0.0)
    core = SimCore(cfg)
    last = core.next_block()

    def fail(*_, **__):
        raise RuntimeError('injected: the orbit diverged')
    broken = core.sim
    broken.advance = fail
    assert core.next_block() is None and core.next_block() is None
    status = core.driver_status('sim: driver')
    assert status.level == ERROR and 'diverged' in status.message
    core.reconfigure(cfg.replace(mu=0.25))
    blk = core.next_block()
    assert core.sim is not broken and blk.stamp_ns == last.end_ns
    assert core.driver_status('sim: driver').level == OK


def test_refusals_warn_and_duration_ends_the_run():
    """A refused change is WARN for a while and counted; duration_s stops the blocks."""
    now = [100.0]
    core = SimCore(SimConfig(block_size=500, duration_s=0.1, rate_factor=0.0),
                   clock=lambda: now[0])
    core.note_refusal('mu: must be in [0, 10]; got -1.0')
    st = core.driver_status('sim: driver')
    assert st.level == WARN and 'mu: must be' in st.message
    assert st.value('refused_changes') == '1'
    now[0] += 6.0
    assert core.driver_status('sim: driver').level == OK
    assert core.next_block() is not None and core.next_block() is not None
    assert core.done and core.next_block() is None  # 2 blocks of 0.05 s


@pytest.mark.slow
def test_warm_up_compiles_everything_a_block_needs():
    """After SimCore.warm_up, simulating (constant, ramp, forward start) compiles nothing."""
    before, after = signatures_before_and_after("""
        from rotor_monitor.sim.core import SimCore
        from rotor_monitor.sim.params import SimConfig
        SimCore.warm_up(SimConfig())
    """, """
        for cfg in (SimConfig(), SimConfig(profile='ramp', initial_whirl='forward',
                                           ramp_start_rpm=100.0, ramp_end_rpm=3000.0,
                                           ramp_rate_rpm_per_s=20000.0, runout_m=1e-6)):
            core = SimCore(cfg)
            for _ in range(5):
                assert core.next_block() is not None
    """)
    compiled = {name.rsplit('.', 1)[0] for name, sigs in before.items() if sigs}
    assert compiled == {'rotor_monitor.core.engine', 'rotor_monitor.sim.probes',
                        'rotor_monitor.sim.truth'}
    assert after == before
