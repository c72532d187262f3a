"""
``ros2 run rotor_monitor sim``: a simulated proximity-probe driver on the Filippov core.

The node runs :class:`rotor_monitor.core.simulate.Simulator` continuously, block by block,
and publishes what a pair of proximity probes and a keyphasor would measure:

* ``probes`` (sensor_msgs/PointCloud2): blocks of samples, see :mod:`rotor_monitor.stream`;
* ``rotor_state`` (sensor_msgs/JointState): joint ``rotor``, position = keyphasor phase at
  the block stamp [rad], velocity = rotor speed [rad/s], one per block;
* ``sim/ground_truth`` (diagnostic_msgs/DiagnosticStatus): the model's truth per block;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the ground truth and the driver's own
  status, at most every 0.1 s of wall time;
* ``/clock`` (rosgraph_msgs/Clock): simulated time, only when ``rate_factor`` is not 1.

The speed follows the profile continuously: within each block it changes linearly from
the profile's value at the block's first sample to its value one block later, and the
core integrates that ramp exactly (Ω is a state of the integrator, with the unbalance's
tangential inertia), so a run-up does not knock a rolling rotor off the stick surface at
block boundaries.  Only a commanded step (``ros2 param set``) changes the speed at once.  All
parameters are listed in :data:`rotor_monitor.sim_config.PARAMS` and docs/sim.md.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any, List, Optional, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import (HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)
from rosgraph_msgs.msg import Clock as ClockMsg

from rotor_monitor.core.modes import Mode
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.node_runner import parse_cli, run_node
from rotor_monitor.ros_params import coerce_parameters, declare_config
from rotor_monitor.sim_config import (ConfigError, PARAM_BY_NAME, PARAMS, RUNTIME_PARAMS,
                                      SimConfig, SpeedProfile)
from rotor_monitor.sim_signals import ground_truth, ProbeModel, TRUTH_KEYS
# sensor_msgs types via stream (the interface module) keep one import order for both
# ament_flake8's default and --application-import-names rotor_monitor.
from rotor_monitor.stream import encode_rows, JointState, make_rotor_state, PointCloud2

#: Wall-time interval between /diagnostics messages [s].
DIAGNOSTICS_PERIOD_S = 0.1
#: Shortest wall-time interval between /clock messages [s].
CLOCK_PERIOD_S = 0.01
#: Blocks the paced mode publishes at once to catch up before it gives up the schedule.
MAX_CATCH_UP_BLOCKS = 8
#: How long a refused parameter change keeps the driver status at WARN [s of wall time].
REJECTION_WARN_S = 5.0


class SimNode(Node):
    """
    The simulated probe driver.

    Parameters
    ----------
    node_name : str
        Node name (default ``sim``, the key of config/sim.yaml).
    **kwargs
        Passed to :class:`rclpy.node.Node` (e.g. ``parameter_overrides``, ``context``).

    Raises
    ------
    ConfigError
        If a parameter value or combination is invalid; the message names it.

    """

    def __init__(self, node_name: str = 'sim', **kwargs: Any) -> None:
        """Validate the parameters, declare them and create the publishers."""
        super().__init__(node_name, **kwargs)
        cfg = declare_config(self, SimConfig, PARAM_BY_NAME)
        self._cfg = cfg
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        if cfg.reliable:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=cfg.qos_depth,
                             reliability=ReliabilityPolicy.RELIABLE)
        else:
            qos = QoSProfile(history=qos_profile_sensor_data.history, depth=cfg.qos_depth,
                             reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability)
        self._probe_pub = self.create_publisher(PointCloud2, 'probes', qos)
        self._state_pub = self.create_publisher(JointState, 'rotor_state', qos)
        self._truth_pub = self.create_publisher(DiagnosticStatus, 'sim/ground_truth', 100)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.paced = cfg.rate_factor > 0.0
        self.real_time = cfg.rate_factor == 1.0
        self._clock_pub = None if self.real_time else self.create_publisher(
            ClockMsg, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))

        # Real time: stamps on the system clock from now; otherwise simulated time from 0,
        # announced on /clock so that use_sim_time subscribers follow it.
        self.epoch_ns = Clock(clock_type=ClockType.SYSTEM_TIME).now().nanoseconds \
            if self.real_time else 0
        self.sample_index = 0
        self.sequence = 0
        self.done = False
        self._t_offset = np.arange(cfg.block_size) * cfg.dt_s
        self._cloud = PointCloud2()
        self._rows: Optional[np.ndarray] = None
        self._joint = make_rotor_state(0, 0.0, 0.0)
        self._probe = ProbeModel(cfg)
        self._profile = SpeedProfile(cfg, 0.0)
        self._rpm = self._profile.rpm_at(0.0)
        self.sim = Simulator(cfg.rotor_params(self._rpm), start=cfg.initial_whirl)
        self._fault: Optional[str] = None
        self._restart = False
        self._rejected: Optional[str] = None
        self._rejected_wall = -math.inf
        self._n_rejected = 0
        self._last_truth: Optional[DiagnosticStatus] = None
        # One status object reused per block (building 25 KeyValues costs more than
        # integrating a few hundred samples).
        self._truth_values = [KeyValue(key=k) for k in TRUTH_KEYS]
        self._truth = DiagnosticStatus(level=DiagnosticStatus.OK,
                                       name=f'{self.get_name()}: ground truth',
                                       hardware_id=cfg.machine_name,
                                       values=self._truth_values)
        self._params_rpm: Optional[float] = None
        self._params_cfg: Optional[SimConfig] = None
        self._last_diag_wall = -math.inf
        self._wall0 = time.monotonic()
        self._sched_wall0 = self._wall0
        self._sched_index0 = 0
        self._lag_events = 0
        self._next_spin = 0.0
        self._clock_msg = ClockMsg()
        self._last_clock_wall = -math.inf
        self._clock_pending: Optional[int] = None
        self._publish_clock(self.epoch_ns)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self.paced:
            period = cfg.block_period_s / cfg.rate_factor
            self._timer = self.create_timer(min(period, 0.05), self._on_timer, clock=steady)
        if self._clock_pub is not None:
            # Publishes the last block's end if the throttle held it back.
            self._clock_timer = self.create_timer(2 * CLOCK_PERIOD_S, self._flush_clock,
                                                  clock=steady)
        self.get_logger().info(
            f'simulating {cfg.machine_name}: f_n {cfg.natural_frequency_hz:g} Hz, '
            f'e {cfg.eccentricity_m:g} m, R0 {cfg.r0:g}, Rd {cfg.rd:g}, mu {cfg.mu:g}, '
            f'gamma {cfg.gamma:g}, {cfg.profile} profile from {self._rpm:g} rpm; '
            f'{cfg.sample_rate_hz:g} Hz in blocks of {cfg.block_size}, '
            + ('as fast as possible' if not self.paced else f'{cfg.rate_factor:g}x real time'))

    # ---------------------------------------------------------------- parameters

    @property
    def config(self) -> SimConfig:
        """Return the configuration in force."""
        return self._cfg

    @property
    def speed_rpm(self) -> float:
        """Return the speed of the last block [rpm]."""
        return self._rpm

    def _coerce_parameters(self, params: List[Parameter]) -> List[Parameter]:
        """
        Pre-set: accept ints for doubles; log and report a change that will be refused.

        rclpy checks read-only flags and descriptor ranges after this callback and before
        the on-set one, so this is the one place that sees every refused change.
        """
        out = coerce_parameters(params, PARAM_BY_NAME)
        problem = self._problem(out)
        if problem is not None:
            self._rejected = problem
            self._rejected_wall = time.monotonic()
            self._n_rejected += 1
            self.get_logger().warn(f'refused parameter change: {problem}')
        return out

    def _problem(self, params: List[Parameter]) -> Optional[str]:
        names = [p.name for p in params if p.name in PARAM_BY_NAME]
        fixed = [n for n in names if n not in RUNTIME_PARAMS]
        if fixed:  # read_only refuses these; keep the reason explicit
            return f'{fixed[0]}: can only be set at start-up (read-only)'
        try:
            self._candidate(params)
        except ConfigError as exc:
            if exc.name in names:
                return str(exc)
            # A combination: say which change caused it.
            changed = ', '.join(f'{p.name}={p.value!r}' for p in params if p.name in names)
            return f'{changed} refused: {exc}'
        return None

    def _candidate(self, params: List[Parameter]) -> SimConfig:
        changes = {p.name: p.value for p in params if p.name in PARAM_BY_NAME}
        return self._cfg.replace(**changes)

    def _validate_parameters(self, params: List[Parameter]) -> SetParametersResult:
        problem = self._problem(params)
        if problem is not None:
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: List[Parameter]) -> None:
        names = {p.name for p in params if p.name in PARAM_BY_NAME}
        if not names:
            return
        self._cfg = self._candidate(params)
        if names & {'profile', 'speed_rpm', 'ramp_start_rpm', 'ramp_end_rpm',
                    'ramp_rate_rpm_per_s'}:
            self._profile = SpeedProfile(self._cfg, self.sim_time_s)
        if self._fault is not None:
            self._restart = True
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{p.name}={p.value}' for p in params if p.name in PARAM_BY_NAME))

    # ---------------------------------------------------------------- simulation

    @property
    def sim_time_s(self) -> float:
        """Return the simulated time of the next sample since the start [s]."""
        return self.sample_index * self._cfg.dt_s

    def stamp_ns(self, sample_index: int) -> int:
        """Stamp of a sample [ns]."""
        return self.epoch_ns + int(round(sample_index * 1e9 / self._cfg.sample_rate_hz))

    def step(self) -> bool:
        """
        Simulate and publish the next block.

        Returns
        -------
        bool
            True if a block was published, False while the integrator is in a fault or
            the configured duration is over.

        """
        cfg = self._cfg
        if self.done:
            return False
        if self._fault is not None:
            if not self._restart:
                self._publish_diagnostics(force=False)
                return False
            self._fault, self._restart = None, False
            rpm = self._profile.rpm_at(self.sim_time_s)
            self.sim = Simulator(cfg.rotor_params(rpm), start=cfg.initial_whirl)
            self.get_logger().info('simulation restarted from the initial state')
        n = cfg.block_size
        rpm = self._profile.rpm_at(self.sim_time_s)
        rpm_end = self._profile.rpm_at(self.sim_time_s + n * cfg.dt_s)
        try:
            if rpm != self._params_rpm or cfg is not self._params_cfg:
                params = cfg.rotor_params(rpm)
                cur = self.sim.params
                # The previous block ended on this speed up to round-off: no step then.
                same_speed = abs(params.omega - cur.omega) <= 1e-12 * max(1.0, cur.omega)
                if params.replace(omega=cur.omega) != cur or not same_speed:
                    self.sim.set_params(params)
                self._params_rpm, self._params_cfg = rpm, cfg
            omega_end = cfg.rotor_params(rpm_end).omega if rpm_end != rpm else None
            traj = self.sim.advance(n, cfg.dt_tau, omega_end=omega_end)
            self._params_rpm = rpm_end
            rows = self._probe.pack(traj.x, traj.y, traj.theta, self._t_offset, self._rows)
        except (ValueError, RuntimeError) as exc:
            # FilippovError is a RuntimeError; the node stays up and reports it.
            self._fault = f'integration failed at t = {self.sim_time_s:.6g} s: {exc}'
            self.get_logger().error(self._fault + ' (a parameter change restarts it)')
            self._params_cfg = None
            self._publish_diagnostics(force=True)
            return False
        self._rpm = rpm
        stamp = self.stamp_ns(self.sample_index)
        self._rows = rows
        # pack() guarantees finite values and wrapped phases; t_offset is fixed.
        self._probe_pub.publish(encode_rows(stamp, rows, out=self._cloud,
                                            check_values=False))
        self._state_pub.publish(make_rotor_state(stamp, rows[0, 3],
                                                 rpm * 2.0 * math.pi / 60.0, out=self._joint))
        regime, values = ground_truth(cfg, traj, self.sim.tau, rpm,
                                      self.sim.tau_rel_last_period, stamp, self.sequence)
        truth = self._truth
        truth.message = regime.value
        truth.hardware_id = cfg.machine_name
        for kv, v in zip(self._truth_values, values):
            kv.value = v
        self._truth_pub.publish(truth)
        self._last_truth = truth
        self.sample_index += n
        self.sequence += 1
        self._publish_clock(self.stamp_ns(self.sample_index), force=False)
        self._publish_diagnostics(force=False)
        if cfg.duration_s > 0 and self.sim_time_s >= cfg.duration_s - 0.5 * cfg.dt_s:
            self.done = True
        return True

    def _publish_clock(self, stamp_ns: int, force: bool = True) -> None:
        # After each block, but at most every CLOCK_PERIOD_S of wall time: as fast as
        # possible that is ~100 Hz instead of ~1 kHz, and the value is always the end of
        # the last published block, so use_sim_time subscribers never run ahead of data.
        if self._clock_pub is None:
            return
        now = time.monotonic()
        if not force and now - self._last_clock_wall < CLOCK_PERIOD_S:
            self._clock_pending = stamp_ns
            return
        self._last_clock_wall = now
        self._clock_pending = None
        msg = self._clock_msg
        msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
        self._clock_pub.publish(msg)

    def _flush_clock(self) -> None:
        if self._clock_pending is not None:
            self._publish_clock(self._clock_pending)

    def driver_status(self) -> DiagnosticStatus:
        """Return the node's own status: OK, WARN (refused change, lagging) or ERROR."""
        cfg = self._cfg
        wall = time.monotonic() - self._wall0
        level, message = DiagnosticStatus.OK, 'simulating'
        if self._fault is not None:
            level, message = DiagnosticStatus.ERROR, self._fault
        elif time.monotonic() - self._rejected_wall < REJECTION_WARN_S:
            level, message = DiagnosticStatus.WARN, f'refused parameter change: ' \
                                                    f'{self._rejected}'
        values = {
            'blocks': str(self.sequence),
            'sim_time_s': repr(self.sim_time_s),
            'speed_rpm': repr(self._rpm),
            'profile': cfg.profile,
            'rate_factor': repr(cfg.rate_factor),
            'achieved_rate_factor': repr(self.sim_time_s / wall) if wall > 0 else 'nan',
            'lag_events': str(self._lag_events),
            'refused_changes': str(self._n_rejected),
            'last_refusal': self._rejected or '',
            'sample_rate_hz': repr(cfg.sample_rate_hz),
            'block_size': str(cfg.block_size),
            'mode': Mode(self.sim.mode).name.lower(),
        }
        return DiagnosticStatus(level=level, name=f'{self.get_name()}: driver',
                                message=message, hardware_id=cfg.machine_name,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def _publish_diagnostics(self, force: bool) -> None:
        now = time.monotonic()
        if not force and now - self._last_diag_wall < DIAGNOSTICS_PERIOD_S:
            return
        self._last_diag_wall = now
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(
            self.stamp_ns(self.sample_index), 1_000_000_000)
        arr.status = [self.driver_status()]
        if self._last_truth is not None:
            arr.status.append(self._last_truth)
        self._diag_pub.publish(arr)

    def _on_timer(self) -> None:
        cfg = self._cfg
        elapsed = time.monotonic() - self._sched_wall0
        # A block is due once its last sample's time has passed (as a real driver would).
        due = self._sched_index0 + int(elapsed * cfg.rate_factor * cfg.sample_rate_hz)
        blocks = 0
        while self.sample_index + cfg.block_size <= due and not self.done:
            if blocks >= MAX_CATCH_UP_BLOCKS:
                # Cannot keep up: keep the stream continuous and restart the schedule.
                self._lag_events += 1
                self.get_logger().warn(
                    f'cannot keep {cfg.rate_factor:g}x real time; continuing slower',
                    throttle_duration_sec=10.0)
                self._sched_wall0 = time.monotonic()
                self._sched_index0 = self.sample_index
                break
            if not self.step():
                break
            blocks += 1
        if self._fault is not None:
            # Time keeps running while the integrator is stopped: resume on schedule.
            self._sched_wall0 = time.monotonic()
            self._sched_index0 = self.sample_index
            self._publish_diagnostics(force=False)

    def run_fast(self, executor: Any, max_blocks: Optional[int] = None,
                 spin_period_s: float = 0.1) -> int:
        """
        Publish blocks as fast as possible, serving callbacks every ``spin_period_s``.

        Parameters
        ----------
        executor : rclpy.executors.Executor
            Executor this node is added to (parameter services, other nodes).
        max_blocks : int, optional
            Stop after this many blocks (for benchmarks); None: until done or shutdown.
        spin_period_s : float
            Wall time between executor passes: a pass costs ~0.2-1 ms, a 2048-sample
            block ~1.5 ms, so serving after every block would cost much of the throughput;
            parameter changes are still applied between two blocks.

        Returns
        -------
        int
            Number of blocks published.

        """
        published = 0
        context = self.context
        while context.ok() and not self.done and (
                max_blocks is None or published < max_blocks):
            if self.step():
                published += 1
            elif self._fault is not None:
                time.sleep(0.01)
            now = time.monotonic()
            if now >= self._next_spin:
                for _ in range(2):
                    executor.spin_once(timeout_sec=0.0)
                self._next_spin = now + spin_period_s
        return published


def _parse_cli(argv: Sequence[str]) -> None:
    parse_cli(argv, 'sim', 'Simulated proximity-probe driver of a rotor rubbing on its '
              'stator (Filippov model). Publishes probes, rotor_state, sim/ground_truth, '
              '/diagnostics and, unless rate_factor is 1, /clock.', PARAMS)


def _spin(node: 'SimNode', executor: SingleThreadedExecutor) -> None:
    # Paced: timers publish the blocks; as fast as possible: the node drives the loop.
    if node.paced:
        while rclpy.ok() and not node.done:
            executor.spin_once(timeout_sec=0.1)
    else:
        node.run_fast(executor)


def main(args: Optional[List[str]] = None) -> int:
    """
    Run the sim node until SIGINT/SIGTERM or ``duration_s``.

    Parameters
    ----------
    args : list of str, optional
        Command line (default ``sys.argv``); ROS arguments follow ``--ros-args``.

    Returns
    -------
    int
        0 on a normal or signalled exit, 2 for invalid parameters or arguments.

    """
    return run_node('sim', args, _parse_cli, SimNode, _spin, (ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
