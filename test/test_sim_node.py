"""Tests of the sim node in-process (rclpy, loopback DDS, the domain of test/conftest.py)."""

import math
from pathlib import Path
import signal
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rotor_monitor.core.analytic import rolling_radius, rolling_whirl_speed
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.demo.processes import status_values
# Message types through rotor_monitor modules: one import order for both lint configs.
from rotor_monitor.interface.messages import (Clock, DiagnosticArray, DiagnosticStatus,
                                              JointState, PointCloud2)
from rotor_monitor.interface.probe_stream import decode_block, decode_rotor_state, FRAME_ID
from rotor_monitor.sim.core import WARN_HOLD_S
from rotor_monitor.sim.node import main, SimNode
from rotor_monitor.sim.params import BEST_EFFORT_MAX_BLOCK_BYTES, PARAMS, SimConfig
from support.node_harness import (  # noqa: I100, I201 - the tests' helpers
    kill_if_running, read_until, spin_until, start_node)

REPO = Path(__file__).resolve().parents[1]
TWO_PI = 2.0 * math.pi


class Collector:
    """Subscriber node that keeps everything the sim publishes."""

    def __init__(self, context, executor, use_sim_time=False):
        """Subscribe reliably with deep queues, so that a test loses nothing."""
        self.node = rclpy.create_node(
            'collector', context=context,
            parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)])
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.blocks, self.states, self.truth, self.diag, self.clock = [], [], [], [], []
        self.node.create_subscription(PointCloud2, 'probes', self.blocks.append, qos)
        self.node.create_subscription(JointState, 'rotor_state', self.states.append, qos)
        self.node.create_subscription(DiagnosticStatus, 'sim/ground_truth',
                                      self.truth.append, qos)
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self.diag.append, qos)
        self.node.create_subscription(Clock, '/clock', self.clock.append,
                                      QoSProfile(depth=1000,
                                                 reliability=ReliabilityPolicy.BEST_EFFORT))
        executor.add_node(self.node)
        self.executor = executor


def make_sim(context, executor, node_name='sim', **params):
    """Create the node with overrides; reliable deep queues unless told otherwise."""
    params.setdefault('rate_factor', 0.0)
    params.setdefault('reliable', True)
    params.setdefault('qos_depth', 1000)
    node = SimNode(node_name, context=context,
                   parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(node)
    return node


def run_blocks(sim, col, k):
    """Publish k blocks and wait until the collector has all of them."""
    have = len(col.blocks)
    spin_until(col.executor, lambda: sim.count_subscribers('probes') > 0 and
               col.node.count_publishers('probes') > 0)
    for _ in range(k):
        assert sim.step()
    spin_until(col.executor, lambda: len(col.blocks) >= have + k and
               len(col.truth) >= have + k and len(col.states) >= have + k)


def truth_dict(status):
    """Key/values of a DiagnosticStatus."""
    return status_values(status)


def test_stream_rate_continuity_units_and_geometry(ctx):
    """Pure rolling (no unbalance): the probes see the analytic backward circle in SI."""
    context, executor = ctx
    cfg = {'unbalance': False, 'noise_m_rms': 0.0, 'sample_rate_hz': 5000.0,
           'block_size': 250, 'probe_x_angle_deg': 30.0, 'probe_y_angle_deg': 120.0,
           'speed_rpm': 2400.0}
    sim = make_sim(context, executor, **cfg)
    col = Collector(context, executor)
    run_blocks(sim, col, 6)
    blocks = [decode_block(m, expected_frame_id=FRAME_ID) for m in col.blocks]
    dt = 1.0 / 5000.0
    for k, blk in enumerate(blocks):
        assert len(blk) == 250
        assert blk.stamp_ns == k * 250 * 200_000  # simulated time from 0 (not real time)
        np.testing.assert_allclose(np.diff(blk.t_offset), dt, rtol=1e-12)
        assert blk.t_offset[0] == 0.0
        if k:
            assert blk.stamp_ns == blocks[k - 1].end_ns  # no gap, no overlap
    t = np.concatenate([b.t for b in blocks])
    np.testing.assert_allclose(np.diff(t), dt, rtol=1e-9)
    # Orthogonal probes, Y 90° counterclockwise of X: z = x + i y = e R exp(i(φ − a_x)).
    z = np.concatenate([b.x for b in blocks]) + 1j * np.concatenate([b.y for b in blocks])
    r_roll = float(rolling_radius(0.4, 0.04, 1.05, 21.0))
    np.testing.assert_allclose(np.abs(z), 0.2e-3 * r_roll, rtol=1e-9)
    omega2 = TWO_PI * 100.0
    whirl = np.polyfit(t, np.unwrap(np.angle(z)), 1)[0]
    assert whirl == pytest.approx(float(rolling_whirl_speed(0.4)) * omega2, rel=1e-8)
    assert whirl < 0  # backward whirl: clockwise about +z
    phase = np.concatenate([b.phase for b in blocks])
    assert ((phase >= 0) & (phase < TWO_PI)).all()
    assert np.polyfit(t, np.unwrap(phase), 1)[0] == pytest.approx(2400 * TWO_PI / 60, rel=1e-9)
    for blk, st, tr in zip(blocks, col.states, col.truth):
        stamp, pos, vel = decode_rotor_state(st)
        assert stamp == blk.stamp_ns and pos == blk.phase[0]
        assert vel == pytest.approx(2400 * TWO_PI / 60, rel=1e-12)
        values = truth_dict(tr)
        assert tr.hardware_id == 'rotor_sim' and tr.level == DiagnosticStatus.OK
        assert values['regime'] == 'pure_rolling' and values['stamp_ns'] == str(blk.stamp_ns)
        assert float(values['radius_m']) == pytest.approx(np.abs(z[-1]), rel=1e-9)
    # /clock follows the simulated time: its latest value is the end of the last block.
    spin_until(executor, lambda: any(
        c.clock.sec * 10 ** 9 + c.clock.nanosec == blocks[-1].end_ns for c in col.clock))
    spin_until(executor, lambda: len(col.diag) > 0)
    names = {s.name for s in col.diag[-1].status}
    assert names == {'sim: driver', 'sim: ground truth'}


def _offline_block(sim, cfg, n, rng, sigma):
    """Compute a block from the core and the documented probe formula, independently."""
    tr = sim.advance(n, cfg.dt_tau)
    a = np.radians([cfg.probe_x_angle_deg, cfg.probe_y_angle_deg])
    e = cfg.eccentricity_m
    noise = rng.standard_normal((n, 2))
    x = (e * np.cos(a[0])) * tr.x + (e * np.sin(a[0])) * tr.y + sigma * noise[:, 0]
    y = (e * np.cos(a[1])) * tr.x + (e * np.sin(a[1])) * tr.y + sigma * noise[:, 1]
    phase = np.where((tr.theta >= 0) & (tr.theta < TWO_PI), tr.theta,
                     np.mod(tr.theta, TWO_PI))
    return tr, x, y, phase


def test_published_samples_equal_an_offline_run_of_the_core(ctx):
    """Same parameters and seed: the same integrator gives the same samples, bit for bit."""
    context, executor = ctx
    sim = make_sim(context, executor, noise_m_rms=2e-6, noise_seed=5, block_size=300,
                   probe_x_angle_deg=45.0, probe_y_angle_deg=135.0)
    col = Collector(context, executor)
    run_blocks(sim, col, 5)
    cfg = SimConfig(noise_m_rms=2e-6, noise_seed=5, block_size=300)
    ref = Simulator(cfg.rotor_params(2400.0), start='backward')
    rng = np.random.default_rng(5)
    for msg, truth in zip(col.blocks, col.truth):
        blk = decode_block(msg)
        tr, x, y, phase = _offline_block(ref, cfg, 300, rng, 2e-6)
        assert np.array_equal(blk.x, x) and np.array_equal(blk.y, y)
        assert np.array_equal(blk.phase, phase)
        values = truth_dict(truth)
        assert float(values['radius']) == tr.r[-1] and float(values['vrel']) == tr.vrel[-1]
    assert float(values['tau_rel']) == ref.tau_rel_last_period


def test_runtime_mu_and_speed_changes_take_effect_on_the_next_block(ctx):
    """A mu and then a speed change between blocks; the state continues, no jump."""
    context, executor = ctx
    sim = make_sim(context, executor, noise_m_rms=0.0, block_size=400)
    col = Collector(context, executor)
    run_blocks(sim, col, 3)
    res = sim.set_parameters([Parameter('mu', value=0.3)])
    assert res[0].successful, res[0].reason
    run_blocks(sim, col, 1)
    res = sim.set_parameters([Parameter('speed_rpm', value=3000)])  # an int is accepted
    assert res[0].successful, res[0].reason
    assert sim.get_parameter('speed_rpm').value == 3000.0
    run_blocks(sim, col, 1)

    cfg = SimConfig(noise_m_rms=0.0, block_size=400)
    ref = Simulator(cfg.rotor_params(2400.0))
    rng = np.random.default_rng(0)
    expected = [_offline_block(ref, cfg, 400, rng, 0.0) for _ in range(3)]
    ref.set_params(cfg.replace(mu=0.3).rotor_params(2400.0))
    expected.append(_offline_block(ref, cfg, 400, rng, 0.0))
    ref.set_params(cfg.replace(mu=0.3).rotor_params(3000.0))
    expected.append(_offline_block(ref, cfg, 400, rng, 0.0))
    blocks = [decode_block(m) for m in col.blocks]
    for blk, (_, x, y, phase) in zip(blocks, expected):
        assert np.array_equal(blk.x, x) and np.array_equal(blk.phase, phase)
    mus = [truth_dict(t)['mu'] for t in col.truth]
    speeds = [float(truth_dict(t)['speed_rpm']) for t in col.truth]
    assert mus == ['0.2', '0.2', '0.2', '0.3', '0.3'] and speeds[3:] == [2400.0, 3000.0]
    assert decode_rotor_state(col.states[4])[2] == pytest.approx(3000 * TWO_PI / 60)
    # No jump across the boundaries: the step there is like the steps inside the blocks,
    # and the phase advances by one sample at the old speed.
    for k in (3, 4):
        prev, cur = blocks[k - 1], blocks[k]
        inside = np.abs(np.diff(prev.x)).max()
        assert abs(cur.x[0] - prev.x[-1]) <= 1.5 * inside
        old_rpm = speeds[k - 1]
        step = (cur.phase[0] - prev.phase[-1]) % TWO_PI
        assert step == pytest.approx(old_rpm * TWO_PI / 60 * 1e-4, rel=1e-9)


@pytest.mark.parametrize('name, value, needle', [
    ('mu', -1.0, 'mu'),
    ('gamma', math.inf, 'gamma'),
    ('profile', 'zigzag', 'constant, ramp'),
    ('speed_rpm', 200_000.0, 'sample_rate_hz'),
    ('ramp_rate_rpm_per_s', 0.0, 'ramp_rate_rpm_per_s'),
    ('clearance_m', 0.1e-3, 'read-only'),
    ('block_size', 512, 'read-only'),
    ('speed_rpm', 'fast', 'type'),
])
def test_invalid_runtime_change_is_refused_with_a_reason(ctx, name, value, needle):
    """The old value stays, the reason names the problem, and blocks keep coming."""
    context, executor = ctx
    sim = make_sim(context, executor, block_size=200)
    col = Collector(context, executor)
    run_blocks(sim, col, 1)
    before = sim.get_parameter(name).value
    res = sim.set_parameters([Parameter(name, value=value)])[0]
    assert not res.successful
    assert needle in res.reason, res.reason
    assert sim.get_parameter(name).value == before
    assert getattr(sim.config, name) == before
    run_blocks(sim, col, 1)
    status = sim.driver_status()
    assert status.level == DiagnosticStatus.WARN and name in status.message, status.message
    assert status_values(status)['refused_changes'] == '1'


def test_integration_fault_is_reported_and_a_change_restarts(ctx):
    """A failing integrator: ERROR on /diagnostics, no blocks, restart on a new value."""
    context, executor = ctx
    sim = make_sim(context, executor, block_size=200)
    col = Collector(context, executor)
    run_blocks(sim, col, 2)
    broken = sim.sim

    def fail(*_, **__):
        raise RuntimeError('injected: the orbit diverged')
    broken.advance = fail
    assert not sim.step() and not sim.step()
    status = sim.driver_status()
    assert status.level == DiagnosticStatus.ERROR and 'diverged' in status.message
    spin_until(executor, lambda: any(s.level == DiagnosticStatus.ERROR
                                     for a in col.diag for s in a.status))
    assert sim.set_parameters([Parameter('mu', value=0.25)])[0].successful
    run_blocks(sim, col, 1)
    assert sim.sim is not broken and sim.driver_status().level == DiagnosticStatus.OK
    blocks = [decode_block(m) for m in col.blocks]
    assert blocks[2].stamp_ns == blocks[1].end_ns  # the stream resumes where it stopped


def test_use_sim_time_subscribers_follow_the_clock(ctx):
    """As fast as possible: /clock carries the simulated time."""
    context, executor = ctx
    sim = make_sim(context, executor, block_size=500)
    col = Collector(context, executor, use_sim_time=True)
    spin_until(executor, lambda: col.node.count_publishers('/clock') > 0)
    run_blocks(sim, col, 4)
    end_ns = decode_block(col.blocks[-1]).end_ns
    assert end_ns == 4 * 500 * 100_000
    spin_until(executor, lambda: col.node.get_clock().now().nanoseconds == end_ns)


class HandClock:
    """Monotonic wall clock the test moves by hand (the pacing's injectable clock)."""

    def __init__(self) -> None:
        """Start at an arbitrary time."""
        self.now = 50.0

    def __call__(self) -> float:
        """Return the current time [s]."""
        return self.now


def test_pacing_publishes_what_the_schedule_makes_due(ctx):
    """rate_factor 4: each block goes out once its last sample is due; a stall is a lag."""
    context, executor = ctx
    clock = HandClock()
    params = {'rate_factor': 4.0, 'block_size': 200, 'reliable': True, 'qos_depth': 1000}
    sim = SimNode('sim', wall_clock=clock, context=context,
                  parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor.add_node(sim)
    col = Collector(context, executor)
    spin_until(executor, lambda: sim.count_subscribers('probes') > 0)
    # 4x real time at 10 kHz: 40 000 samples per second of wall time, 200 per block.
    # Steps of 1/128 s (exact in binary) make 312.5 samples due each: blocks go out when
    # due, not before.
    published = []
    for _ in range(128):
        clock.now += 1.0 / 128
        published.append(sim.pace())
    assert sim.sample_index == 40_000 and sum(published) == 200
    assert set(published) == {1, 2}
    assert sim.pace() == 0  # nothing new is due while the clock stands
    assert sim.driver_status().level == DiagnosticStatus.OK
    # A stall of one second: 200 blocks due at once; 8 go out, then a lag event, the
    # schedule restarts from now and the stream stays continuous.
    clock.now += 1.0
    assert sim.pace() == 8
    status = sim.driver_status()
    assert status.level == DiagnosticStatus.WARN and 'cannot keep 4x' in status.message
    assert status_values(status)['lag_events'] == '1'
    clock.now += 1.0 / 128
    assert sim.pace() == 1  # on the restarted schedule (312.5 samples due, 200 per block)
    spin_until(executor, lambda: len(col.blocks) >= 209)
    blocks = [decode_block(m) for m in col.blocks]
    assert len(blocks) == 209
    assert all(b.stamp_ns == a.end_ns for a, b in zip(blocks, blocks[1:]))
    # The WARN holds for WARN_HOLD_S of wall time after the lag, then the status is OK.
    clock.now += WARN_HOLD_S + 0.1
    assert sim.driver_status().level == DiagnosticStatus.OK


def test_real_time_default_stamps_on_the_system_clock(ctx):
    """rate_factor 1: stamps from now, ~block rate, no /clock publisher, best effort."""
    context, executor = ctx
    sim = make_sim(context, executor, 'sim_rt', rate_factor=1.0, block_size=500,
                   reliable=False, qos_depth=5)
    # (Named apart: the graph may still list /clock publishers of earlier tests' nodes.)
    assert [i for i in sim.get_publishers_info_by_topic('/clock')
            if i.node_name == 'sim_rt'] == []
    info = [i for i in sim.get_publishers_info_by_topic('probes') if i.node_name == 'sim_rt']
    assert info[0].qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT
    got = []
    node = rclpy.create_node('rt_listener', context=context)
    from rclpy.qos import qos_profile_sensor_data
    node.create_subscription(PointCloud2, 'probes', got.append, qos_profile_sensor_data)
    executor.add_node(node)
    spin_until(executor, lambda: len(got) >= 3, timeout=5.0)
    now_ns = time.time_ns()
    blocks = [decode_block(m) for m in got]
    # Stamped at the first sample, published once the block is complete (50 ms later).
    assert 0 < now_ns - blocks[-1].stamp_ns < 2e9
    assert all(b.stamp_ns == a.end_ns for a, b in zip(blocks, blocks[1:]))


def test_ramp_profile_sets_the_speed_of_each_block_and_restarts_on_change(ctx):
    """The speed follows the profile (velocity at each block's stamp); a change restarts it."""
    context, executor = ctx
    sim = make_sim(context, executor, profile='ramp', ramp_start_rpm=600.0,
                   ramp_end_rpm=1200.0, ramp_rate_rpm_per_s=6000.0, block_size=256,
                   unbalance=False)
    col = Collector(context, executor)
    run_blocks(sim, col, 6)
    period = 256 / 10_000.0
    for k, st in enumerate(col.states):
        rpm = min(600.0 + 6000.0 * k * period, 1200.0)
        assert decode_rotor_state(st)[2] == pytest.approx(rpm * TWO_PI / 60, rel=1e-12)
    # Within the blocks the integrator ramps continuously to the next block's speed.
    omega2 = TWO_PI * 100.0
    assert sim.sim.params.omega * omega2 * 60 / TWO_PI == pytest.approx(
        min(600.0 + 6000.0 * 6 * period, 1200.0), rel=1e-12)
    assert sim.set_parameters([Parameter('ramp_end_rpm', value=300.0)])[0].successful
    run_blocks(sim, col, 2)
    # Restarted at 600 rpm at the current time, now coasting down.
    for j, st in enumerate(col.states[6:]):
        rpm = max(600.0 - 6000.0 * j * period, 300.0)
        assert decode_rotor_state(st)[2] == pytest.approx(rpm * TWO_PI / 60, rel=1e-12)
    assert sim.set_parameters([Parameter('profile', value='constant')])[0].successful
    run_blocks(sim, col, 1)
    assert decode_rotor_state(col.states[-1])[2] == pytest.approx(2400 * TWO_PI / 60)


def test_coast_down_through_the_critical_speed_changes_the_regime_live(ctx):
    """From dry whip at 1800 rpm down below Ω_c (771 rpm): rolling is lost on the way."""
    context, executor = ctx
    sim = make_sim(context, executor, profile='ramp', ramp_start_rpm=1800.0,
                   ramp_end_rpm=300.0, ramp_rate_rpm_per_s=3000.0, unbalance=False,
                   block_size=1024)
    col = Collector(context, executor)
    run_blocks(sim, col, 8)
    values = [truth_dict(t) for t in col.truth]
    omega_c_rpm = float(values[0]['omega_c_rpm'])
    assert omega_c_rpm == pytest.approx(771.36, abs=0.01)
    above = [v['regime'] for v in values if float(v['speed_rpm']) > 1000]
    below = [v['regime'] for v in values if float(v['speed_rpm']) < 500]
    assert above and below
    assert set(above) <= {'pure_rolling', 'stick_slip'}
    assert not set(below) & {'pure_rolling', 'stick_slip'}


def test_every_parameter_has_a_descriptor_with_range_and_read_only_flag(ctx):
    """Descriptors carry the unit in the description, the range and read_only."""
    context, executor = ctx
    sim = make_sim(context, executor)
    for spec, d in zip(PARAMS, sim.describe_parameters([p.name for p in PARAMS])):
        assert d.description.startswith(spec.description)
        if spec.unit:
            assert d.description.endswith(f'[{spec.unit}]')
        assert d.read_only == (not spec.runtime)
        if spec.lo is not None and isinstance(spec.default, float):
            r = d.floating_point_range[0]
            assert (r.from_value, r.to_value) == (spec.lo, spec.hi)
        elif spec.lo is not None:
            r = d.integer_range[0]
            assert (r.from_value, r.to_value) == (spec.lo, spec.hi)
        if spec.choices:
            assert all(c in d.additional_constraints for c in spec.choices)


def test_config_yaml_holds_every_parameter_at_its_default(ctx):
    """config/machine.yaml (/**) + sim.yaml (sim:) give exactly the built-in defaults."""
    import yaml  # here: ament's import order would want it after rotor_monitor

    files = [REPO / 'config' / 'machine.yaml', REPO / 'config' / 'sim.yaml']
    given = {}
    for path, key in zip(files, ('/**', 'sim')):
        given.update(yaml.safe_load(path.read_text())[key]['ros__parameters'])
    assert set(given) == set(SimConfig().as_dict())
    context = Context()
    args = ['--ros-args'] + [a for f in files for a in ('--params-file', str(f))]
    rclpy.init(context=context, args=args)
    try:
        node = SimNode(context=context)
        assert node.config == SimConfig()
        assert {n: node.get_parameter(n).value for n in given} == SimConfig().as_dict()
        node.destroy_node()
    finally:
        context.try_shutdown()


@pytest.mark.parametrize('arg, needle', [
    ('mu:=-1.0', 'mu'),
    ('clearance_m:=0.01', 'clearance_m'),
    ('profile:=zigzag', 'profile'),
    ('block_size:=0', 'block_size'),
    ('block_size:=1024.5', 'block_size'),
    ('probe_y_angle_deg:=225.0', 'parallel'),
    ('sample_rate_hz:=200.0', 'sample_rate_hz'),
])
def test_startup_with_invalid_parameters_exits_2_with_one_line(arg, needle, capsys):
    """No traceback: one line on stderr that names the parameter, status 2."""
    assert main(['sim', '--ros-args', '-p', arg]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and err[0].startswith('sim: '), err


def test_help_prints_usage_and_parameters(capsys):
    """`sim --help` lists every parameter with its unit and range; unknown options exit 2."""
    assert main(['sim', '--help']) == 0
    out = capsys.readouterr().out
    assert 'usage' in out
    lines = {ln.split(' = ')[0].strip(): ln for ln in out.splitlines() if ' = ' in ln}
    for spec in PARAMS:
        line = lines[spec.name]
        if spec.lo is not None:
            lo, hi = (int(spec.lo), int(spec.hi)) if isinstance(spec.lo, int) else (
                f'{spec.lo:g}', f'{spec.hi:g}')
            assert f'[{spec.unit}] [{lo}, {hi}]' in line if spec.unit else \
                f'[{lo}, {hi}]' in line, line
        if spec.choices:
            assert 'one of ' + ', '.join(spec.choices) in line, line
    assert 'speed_rpm = 2400.0 [rpm] [0, 1e+06] (run time)' in out
    assert main(['sim', '--bogus']) == 2


def test_best_effort_refuses_blocks_it_would_lose(capsys):
    """block_size beyond the best-effort limit: refused at start-up unless reliable."""
    assert main(['sim', '--ros-args', '-p', 'block_size:=16384']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('sim: invalid parameter block_size: '), err
    assert '512 KiB' in err[0] and 'reliable:=true' in err[0]
    assert SimConfig(block_size=16384, reliable=True).block_size == 16384
    assert SimConfig(block_size=BEST_EFFORT_MAX_BLOCK_BYTES // 32).reliable is False


@pytest.mark.slow
@pytest.mark.parametrize('sig, rate', [(signal.SIGINT, '2.0'), (signal.SIGTERM, '2.0'),
                                       (signal.SIGINT, '0.0'), (signal.SIGTERM, '0.0')])
def test_signal_gives_a_clean_exit(ros_domain_id, sig, rate):
    """SIGINT/SIGTERM while publishing, paced or as fast as possible: 0, no traceback."""
    proc = start_node('sim', ros_domain_id, 'block_size:=500', f'rate_factor:={rate}')
    try:
        lines = read_until(proc, 'simulating')
        time.sleep(0.5)
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        kill_if_running(proc)
    text = ''.join(lines) + out
    assert proc.returncode == 0, text
    assert 'Traceback' not in text, text


@pytest.mark.slow
def test_duration_ends_a_batch_run_with_status_0(ros_domain_id):
    """rate_factor 0 and duration_s: runs as fast as possible and exits by itself."""
    proc = start_node('sim', ros_domain_id, 'rate_factor:=0.0', 'duration_s:=2.0')
    out, _ = proc.communicate(timeout=90)
    assert proc.returncode == 0, out
    assert 'Traceback' not in out, out


def test_overrides_are_read_through_the_public_api(ctx):
    """Overrides of the table are declared typed; unknown ones are dropped; ROS's stay."""
    context, executor = ctx
    sim = make_sim(context, executor, speed_rpm=3000, not_a_parameter=1.5,
                   use_sim_time=False)
    assert sim.get_parameter('speed_rpm').value == 3000.0  # an int override, as a double
    assert sim.get_parameter('speed_rpm').type_ == Parameter.Type.DOUBLE
    assert not sim.has_parameter('not_a_parameter')
    assert sim.has_parameter('use_sim_time') and sim.config.speed_rpm == 3000.0
    described = sim.describe_parameters(['speed_rpm'])[0]
    assert described.floating_point_range[0].to_value == 1.0e6
