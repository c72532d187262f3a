"""
``ros2 run rotor_monitor detector``: rub and backward-whirl monitor on the probe stream.

The node subscribes to ``probes`` and ``rotor_state`` (the sim's, or any driver that
speaks :mod:`rotor_monitor.interface.probe_stream`), hands them to
:class:`rotor_monitor.detector.core.DetectorCore` and publishes what it returns:

* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): one status per monitored machine,
  see :mod:`rotor_monitor.detector.status` for levels and key/values;
* ``full_spectrum`` (sensor_msgs/PointCloud2): per window, see
  :mod:`rotor_monitor.interface.spectrum`;
* ``whirl`` (diagnostic_msgs/DiagnosticStatus): per window, the orbit and whirl summary;
* a Rerun recording or live view (:mod:`rotor_monitor.viz`).

Here are only the subscriptions, publishers and parameter callbacks; the parameters are
:class:`rotor_monitor.detector.params.DetectorConfig` (docs/detector.md).
"""

from __future__ import annotations

import sys
import threading
from typing import Any, List, Optional, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from rotor_monitor.detector.core import DetectorCore
from rotor_monitor.detector.params import ConfigError, DetectorConfig, PARAM_BY_NAME, PARAMS
from rotor_monitor.interface.messages import (DiagnosticArray, DiagnosticStatus, JointState,
                                              PointCloud2, to_message)
from rotor_monitor.ros.params import (candidate, changed_text, coerce_parameters,
                                      declare_config, NODE_OPTIONS, refusal)
from rotor_monitor.ros.qos import OUTPUT_DEPTH, stream_qos
from rotor_monitor.ros.runner import log_at, parse_cli, RosLogHandler, run_node
from rotor_monitor.viz import RerunLogger

__all__ = ['DetectorNode', 'DiagnosticArray', 'DiagnosticStatus', 'main']


class DetectorNode(Node):
    """
    The detector node: subscriptions, publishers and parameters around DetectorCore.

    Parameters
    ----------
    node_name : str
        Node name (default ``detector``, the key of config/detector.yaml).
    rerun : RerunLogger, optional
        Override the Rerun logger (tests).
    **kwargs
        Passed to :class:`rclpy.node.Node` (``parameter_overrides``, ``context``).

    Raises
    ------
    ConfigError
        If a parameter value or combination is invalid; the message names it.

    """

    def __init__(self, node_name: str = 'detector', rerun: Optional[RerunLogger] = None,
                 **kwargs: Any) -> None:
        """Validate the parameters, declare them, create publishers and subscriptions."""
        super().__init__(node_name, **NODE_OPTIONS, **kwargs)
        cfg = declare_config(self, DetectorConfig)
        # The ROS-free modules' log lines (the Rerun sink's start-up and close-time
        # warnings) go to this node's log, once.
        self._log_handler = RosLogHandler(self.get_logger()).attach()
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        qos = stream_qos(cfg.reliable, cfg.qos_depth)
        self._pubs = {
            'diagnostics': self.create_publisher(DiagnosticArray, '/diagnostics',
                                                 OUTPUT_DEPTH),
            'full_spectrum': self.create_publisher(PointCloud2, 'full_spectrum', OUTPUT_DEPTH)
            if cfg.publish_spectrum else None,
            'whirl': self.create_publisher(DiagnosticStatus, 'whirl', OUTPUT_DEPTH)
            if cfg.publish_whirl else None,
        }
        self.core = DetectorCore(cfg, self._publish, self._log, self.get_name(),
                                 rerun=rerun, wants=self._wanted,
                                 stamp_clock=lambda: self.get_clock().now().nanoseconds,
                                 publishers=self._probe_publishers)
        self._qos = qos
        self._probe_sub = None
        # The analysis code is compiled (or loaded from numba's cache) in a thread before
        # the subscriptions exist: a first start after an install compiles for tens of
        # seconds, during which the timer keeps /diagnostics at its period with
        # 'starting: compiling analysis code', and no block can queue up and be lost.
        # (Compiling in __init__ instead would leave /diagnostics silent meanwhile.)
        self._warmed = threading.Event()
        self._warm_up_error: Optional[BaseException] = None
        self.core.starting_since = self.core.clock()
        threading.Thread(target=self._warm_up, name='detector_warm_up', daemon=True).start()
        # Staleness is judged on the wall clock: simulated time stops with the stream.
        self._timer = self.create_timer(
            min(0.1, max(cfg.diagnostics_period_s, 0.01)), self._tick,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'monitoring {cfg.machine_name}: f_n {cfg.natural_frequency_hz:g} Hz, '
            f'e {cfg.eccentricity_m:g} m, r0 {cfg.clearance_m:g} m, r_d '
            f'{cfg.disk_radius_m:g} m, mu {cfg.mu:g}, gamma {cfg.gamma:g}; windows of '
            f'{cfg.window_length} samples ({cfg.window_function}, overlap '
            f'{cfg.window_overlap:g}) at {cfg.sample_rate_hz:g} Hz; rerun '
            f'{cfg.rerun_mode}' + (f' -> {self.core.rerun.path or cfg.rerun_path}'
                                   if cfg.rerun_mode == 'save' else ''))
        if cfg.rerun_mode == 'save' and cfg.rerun_max_file_mb <= 0.0:
            # The SDK keeps metadata of every chunk in memory until the file closes.
            self.get_logger().warn(
                'rerun_max_file_mb is 0: the recording never rotates, so the file and the '
                'memory the Rerun SDK keeps for its footer (about 3 MB per minute at real '
                'time) grow without bound')

    def _warm_up(self) -> None:
        try:
            self.core.warm_up()
        except Exception as exc:  # noqa: B902 - reported; the first window compiles then
            self._warm_up_error = exc
        self._warmed.set()

    @property
    def listening(self) -> bool:
        """Whether the analysis code is ready and the probe subscriptions exist."""
        return self._probe_sub is not None

    def _tick(self) -> None:
        if not self.listening and self._warmed.is_set():
            self._subscribe()
        self.core.tick()

    def _subscribe(self) -> None:
        seconds = self.core.clock() - self.core.starting_since
        if self._warm_up_error is not None:
            self.get_logger().error(f'compiling the analysis code failed ({seconds:.1f} s): '
                                    f'{self._warm_up_error!r}; listening anyway')
        else:
            self.get_logger().info(f'analysis code compiled (or loaded from the numba cache) '
                                   f'in {seconds:.1f} s; listening on probes')
        # Two parameters: rclpy then passes the message info (sequence numbers) too.
        self._probe_sub = self.create_subscription(
            PointCloud2, 'probes', lambda msg, info: self.core.on_probes(msg, info), self._qos)
        self.create_subscription(JointState, 'rotor_state', self.core.on_rotor_state,
                                 self._qos)
        self.core.started()

    def _probe_publishers(self) -> List[str]:
        # Names of the nodes that publish probes (the ROS graph).
        if self._probe_sub is None:
            return []
        return [f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                for i in self.get_publishers_info_by_topic(self._probe_sub.topic_name)]

    @property
    def config(self) -> DetectorConfig:
        """Return the configuration in force."""
        return self.core.cfg

    def _wanted(self, topic: str) -> bool:
        # Per-window topics are built only for subscribers (a spectrum is 64 KiB).
        pub = self._pubs.get(topic)
        return pub is not None and pub.get_subscription_count() > 0

    def _publish(self, topic: str, payload: Any) -> None:
        pub = self._pubs.get(topic)
        if pub is not None:
            pub.publish(to_message(payload))

    def _log(self, level: int, text: str) -> None:
        log_at(self.get_logger(), level, text)

    def _coerce_parameters(self, params: List[Parameter]) -> List[Parameter]:
        return coerce_parameters(params, PARAM_BY_NAME)

    def _validate_parameters(self, params: List[Parameter]) -> SetParametersResult:
        problem = refusal(params, self.core.cfg)
        if problem is not None:
            self.get_logger().warn(f'refused parameter change: {problem}')
            return SetParametersResult(successful=False, reason=problem)
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: List[Parameter]) -> None:
        if not any(p.name in PARAM_BY_NAME for p in params):
            return
        self.core.reconfigure(candidate(params, self.core.cfg))
        self.get_logger().info('parameters changed (window restarted): '
                               + changed_text(params, PARAM_BY_NAME))

    def destroy_node(self) -> None:
        """Close the recording, then destroy the node."""
        self.core.close()
        self._log_handler.detach()
        super().destroy_node()


def _parse_cli(argv: Sequence[str]) -> None:
    parse_cli(argv, 'detector', 'Rub and backward-whirl monitor: subscribes to probes and '
              'rotor_state, publishes /diagnostics, full_spectrum and whirl, logs to Rerun.',
              PARAMS)


def _spin(node: Node, executor: SingleThreadedExecutor) -> None:
    executor.spin()


def main(args: Optional[List[str]] = None) -> int:
    """Run the detector node until SIGINT/SIGTERM; return the exit status (see run_node)."""
    return run_node('detector', args, _parse_cli, DetectorNode, _spin, (ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
