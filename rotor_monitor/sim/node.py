"""
``ros2 run rotor_monitor sim``: a simulated proximity-probe driver on the Filippov core.

The node publishes what :class:`rotor_monitor.sim.core.SimCore` simulates, block by
block:

* ``probes`` (sensor_msgs/PointCloud2): blocks of samples, see
  :mod:`rotor_monitor.interface.probe_stream`;
* ``rotor_state`` (sensor_msgs/JointState): joint ``rotor``, position = keyphasor phase at
  the block stamp [rad], velocity = rotor speed [rad/s], one per block;
* ``sim/ground_truth`` (diagnostic_msgs/DiagnosticStatus): the model's truth per block;
* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): the ground truth and the driver's own
  status, at most every 0.1 s of wall time;
* ``/clock`` (rosgraph_msgs/Clock): simulated time, only when ``rate_factor`` is not 1.

Here are only the pacing and the parameter callbacks; the publishers and the messages
they reuse are :class:`rotor_monitor.sim.publishing.SimPublishers`, the parameters
:class:`rotor_monitor.sim.params.SimConfig` (docs/sim.md).
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, Callable, List, Optional, Sequence

from rcl_interfaces.msg import SetParametersResult
import rclpy
from rclpy.clock import Clock as RosClock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_monitor.interface.diagnostics import Status
from rotor_monitor.interface.messages import (Clock, DiagnosticArray, DiagnosticStatus,
                                              status_message)
from rotor_monitor.ros.params import (candidate, changed_text, coerce_parameters,
                                      declare_config, NODE_OPTIONS, refusal)
from rotor_monitor.ros.runner import log_at, parse_cli, run_node
from rotor_monitor.sim.core import SimCore
from rotor_monitor.sim.params import ConfigError, PARAM_BY_NAME, PARAMS, SimConfig
from rotor_monitor.sim.publishing import CLOCK_PERIOD_S, DIAGNOSTICS_PERIOD_S, SimPublishers

__all__ = ['CLOCK_PERIOD_S', 'Clock', 'DIAGNOSTICS_PERIOD_S', 'DiagnosticArray',
           'DiagnosticStatus', 'SimNode', 'main']
#: Blocks the paced mode publishes at once to catch up before it gives up the schedule.
MAX_CATCH_UP_BLOCKS = 8


class SimNode(Node):
    """
    The simulated probe driver.

    Parameters
    ----------
    node_name : str
        Node name (default ``sim``, the key of config/sim.yaml).
    wall_clock : callable, optional
        Monotonic wall clock [s] of the pacing and the throttles (default
        :attr:`wall_clock`, ``time.monotonic``); tests pass a clock they move by hand.
    **kwargs
        Passed to :class:`rclpy.node.Node` (e.g. ``parameter_overrides``, ``context``).

    Raises
    ------
    ConfigError
        If a parameter value or combination is invalid; the message names it.

    """

    #: Monotonic wall clock [s] of the pacing and of the throttles of /clock, /diagnostics
    #: and the executor passes (a benchmark that runs the node in slices replaces it by
    #: one that stops between the slices, so the throttled work keeps its rate).
    wall_clock: Callable[[], float] = staticmethod(time.monotonic)

    def __init__(self, node_name: str = 'sim',
                 wall_clock: Optional[Callable[[], float]] = None, **kwargs: Any) -> None:
        """Validate the parameters, declare them, compile, create the publishers."""
        super().__init__(node_name, **NODE_OPTIONS, **kwargs)
        if wall_clock is not None:
            self.wall_clock = wall_clock
        cfg = declare_config(self, SimConfig)
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self.outputs = SimPublishers(self, cfg, lambda: self.wall_clock())
        self.paced = cfg.rate_factor > 0.0
        self.real_time = cfg.rate_factor == 1.0
        # Compile (or load) the JIT code before the time origin and the timers: a first
        # start after an install compiles for tens of seconds, which would otherwise be
        # counted as lag and leave the real-time stamps behind the wall clock for good.
        wall0 = time.monotonic()
        self.get_logger().info('compiling the simulation code (or loading it from the numba '
                               'cache)')
        self._warm_up(cfg)
        self.get_logger().info(f'simulation code compiled (or loaded from the numba cache) '
                               f'in {time.monotonic() - wall0:.1f} s')
        # Real time: stamps on the system clock from now; otherwise simulated time from 0,
        # announced on /clock so that use_sim_time subscribers follow it.
        epoch_ns = RosClock(clock_type=ClockType.SYSTEM_TIME).now().nanoseconds \
            if self.real_time else 0
        self.core = SimCore(cfg, epoch_ns, log=self._log, clock=self.wall_clock)
        self._restart_schedule()
        self._next_spin = 0.0
        self.outputs.publish_clock(self.epoch_ns)
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        if self.paced:
            period = cfg.block_period_s / cfg.rate_factor
            self._timer = self.create_timer(min(period, 0.05), self.pace, clock=steady)
        if self.outputs.clock is not None:
            # Publishes the last block's end if the throttle held it back.
            self._clock_timer = self.create_timer(2 * CLOCK_PERIOD_S, self.outputs.flush_clock,
                                                  clock=steady)
        self.get_logger().info(
            f'simulating {cfg.machine_name}: f_n {cfg.natural_frequency_hz:g} Hz, '
            f'e {cfg.eccentricity_m:g} m, R0 {cfg.r0:g}, Rd {cfg.rd:g}, mu {cfg.mu:g}, '
            f'gamma {cfg.gamma:g}, {cfg.profile} profile from {self.speed_rpm:g} rpm; '
            f'{cfg.sample_rate_hz:g} Hz in blocks of {cfg.block_size}, '
            + ('as fast as possible' if not self.paced else f'{cfg.rate_factor:g}x real time'))

    def _warm_up(self, cfg: SimConfig) -> None:
        # In a thread, so that SIGINT/SIGTERM (which shut the context down) end a long
        # first compile at once instead of after it; the node has no timers yet.
        failure: List[BaseException] = []

        def compile_block() -> None:
            try:
                SimCore.warm_up(cfg)
            except BaseException as exc:  # noqa: B902 - re-raised in the node's thread
                failure.append(exc)

        thread = threading.Thread(target=compile_block, name='sim_warm_up', daemon=True)
        thread.start()
        while thread.is_alive():
            thread.join(0.1)
            if not self.context.ok():
                raise ExternalShutdownException()
        if failure:
            raise failure[0]

    # ---------------------------------------------------------------- the core's state

    @property
    def config(self) -> SimConfig:
        """Return the configuration in force."""
        return self.core.cfg

    @property
    def speed_rpm(self) -> float:
        """Return the speed of the last block [rpm]."""
        return self.core.speed_rpm

    @property
    def sim(self) -> Any:
        """Return the core's integrator (:class:`rotor_monitor.core.simulate.Simulator`)."""
        return self.core.sim

    @property
    def done(self) -> bool:
        """Whether ``duration_s`` is over."""
        return self.core.done

    @property
    def epoch_ns(self) -> int:
        """Stamp of the first sample [ns]."""
        return self.core.epoch_ns

    @property
    def sample_index(self) -> int:
        """Index of the next sample since the start."""
        return self.core.sample_index

    # The publishers by their former names (tests replace their methods).
    _probe_pub = property(lambda self: self.outputs.probes)
    _state_pub = property(lambda self: self.outputs.rotor_state)
    _truth_pub = property(lambda self: self.outputs.truth)

    def _log(self, level: int, text: str) -> None:
        log_at(self.get_logger(), level, text)

    # ---------------------------------------------------------------- parameters

    def _coerce_parameters(self, params: List[Parameter]) -> List[Parameter]:
        """
        Pre-set: accept ints for doubles; log and report a change that will be refused.

        rclpy checks read-only flags and descriptor ranges after this callback and before
        the on-set one, so this is the one place that sees every refused change.
        """
        out = coerce_parameters(params, PARAM_BY_NAME)
        problem = refusal(out, self.core.cfg)
        if problem is not None:
            self.core.note_refusal(problem)
            self.get_logger().warn(f'refused parameter change: {problem}')
        return out

    def _validate_parameters(self, params: List[Parameter]) -> SetParametersResult:
        problem = refusal(params, self.core.cfg)
        if problem is not None:
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: List[Parameter]) -> None:
        names = {p.name for p in params if p.name in PARAM_BY_NAME}
        if not names:
            return
        self.core.reconfigure(candidate(params, self.core.cfg), names)
        self.get_logger().info('parameters changed: ' + changed_text(params, PARAM_BY_NAME))

    # ---------------------------------------------------------------- publishing

    def step(self) -> bool:
        """
        Simulate and publish the next block.

        Returns
        -------
        bool
            True if a block was published, False while the integrator is in a fault or
            the configured duration is over.

        """
        had_fault = self.core.fault is not None
        blk = self.core.next_block()
        if blk is None:
            if self.core.fault is not None:
                self._publish_diagnostics(force=not had_fault)
            return False
        self.outputs.publish_block(blk, self.core.cfg.machine_name)
        self._publish_diagnostics(force=False)
        return True

    def driver_status(self) -> DiagnosticStatus:
        """Return the node's own status: OK, WARN (refused change, lagging) or ERROR."""
        return status_message(self._driver_status())

    def _driver_status(self) -> Status:
        return self.core.driver_status(f'{self.get_name()}: driver')

    def _publish_diagnostics(self, force: bool) -> None:
        core = self.core
        self.outputs.publish_diagnostics(force, lambda: core.stamp_ns(core.sample_index),
                                         self.driver_status, core.cfg.machine_name)

    def _restart_schedule(self) -> None:
        # The pacing schedule: the next sample is due at the wall clock now.
        self._sched_wall0 = self.wall_clock()
        self._sched_index0 = self.core.sample_index

    def pace(self) -> int:
        """
        Publish the blocks that are due at the wall clock now (the paced modes' timer).

        A block is due once its last sample's time has passed on the schedule (wall time
        × ``rate_factor``), as a real driver would publish it.  At most
        :data:`MAX_CATCH_UP_BLOCKS` go out at once: beyond that the node cannot keep up,
        counts a lag event (the driver status is WARN for a while), keeps the stream
        continuous and restarts the schedule from now.

        Returns
        -------
        int
            Blocks published.

        """
        cfg = self.core.cfg
        elapsed = self.wall_clock() - self._sched_wall0
        due = self._sched_index0 + int(elapsed * cfg.rate_factor * cfg.sample_rate_hz)
        blocks = 0
        while self.core.sample_index + cfg.block_size <= due and not self.done:
            if blocks >= MAX_CATCH_UP_BLOCKS:
                self.core.note_lag()
                self.get_logger().warn(
                    f'cannot keep {cfg.rate_factor:g}x real time; continuing slower',
                    throttle_duration_sec=10.0)
                self._restart_schedule()
                break
            if not self.step():
                break
            blocks += 1
        if self.core.fault is not None:
            # Time keeps running while the integrator is stopped: resume on schedule.
            self._restart_schedule()
            self._publish_diagnostics(force=False)
        return blocks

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
            elif self.core.fault is not None:
                time.sleep(0.01)
            now = self.wall_clock()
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
    """Run the sim node until SIGINT/SIGTERM or ``duration_s``; return the exit status."""
    return run_node('sim', args, _parse_cli, SimNode, _spin, (ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
