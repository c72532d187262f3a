"""
``ros2 run rotor_monitor detector``: rub and backward-whirl monitor on the probe stream.

The node subscribes to the probe stream of :mod:`rotor_monitor.stream` (the sim's, or any
driver that speaks it), cuts it into sliding analysis windows, runs the ROS-free pipeline
of :mod:`rotor_monitor.dsp` on each (full spectrum, 1X orbit, kinematics, regime, analytic
check) and publishes

* ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): one status per monitored machine,
  see :mod:`rotor_monitor.diagnostics` for levels and key/values;
* ``full_spectrum`` (sensor_msgs/PointCloud2): per window, fields ``frequency`` [Hz] and
  ``amplitude`` [m, 0-pk] (FLOAT64 at offsets 0 and 8, point_step 16), frequencies
  ascending from −fs/2 (backward whirl) to +fs/2 (forward whirl);
* ``whirl`` (diagnostic_msgs/DiagnosticStatus): per window, the orbit and whirl summary;
* a Rerun recording or live view (:mod:`rotor_monitor.rerun_log`).

Bad input never stops the node: each fault kind is logged once per episode (throttled),
named on /diagnostics, and the analysis restarts on the next good block; a gap resets the
window instead of stitching across it.  The ROS-free part (:class:`DetectorConfig`,
:class:`StreamChecker`, :class:`DetectorCore`) is usable and testable without a ROS graph.
All parameters are listed in :data:`PARAMS` and docs/detector.md.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, qos_profile_sensor_data, QoSProfile, ReliabilityPolicy

from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.diagnostics import (ERROR, FaultTracker, fmt, level_name,
                                       make_diagnostic_array, OK, Status, StatusBuilder,
                                       summarize, WARN)
from rotor_monitor.dsp import (AnalyzerConfig, ProbePair, SlidingWindows, WINDOW_NAMES,
                               WindowAnalyzer, WindowSpec)
from rotor_monitor.node_params import ConfigError, ParamConfig, ParamSpec
from rotor_monitor.node_runner import parse_cli, run_node
from rotor_monitor.ros_params import coerce_parameters, declare_config
# sensor_msgs types via stream (the interface module), as in sim_node.
from rotor_monitor.stream import (decode_block, decode_rotor_state, FRAME_ID, JointState,
                                  MAX_BLOCK_SIZE, PointCloud2, PointField, ProbeBlock,
                                  StreamError)
from rotor_monitor.viz import DEFAULT_ADDRESS, MODES, RerunLogger, WindowView

#: Relative deviation of a block's sample spacing from the expected period that counts as
#: a sample-rate change (or, inside one block, as non-uniform sampling).
RATE_TOLERANCE = 0.01
#: Minimum samples per period of the natural frequency f_n (the whirl lines lie near it).
MIN_SAMPLES_PER_FN = 4.0


_P = ParamSpec
PARAMS: Tuple[ParamSpec, ...] = (
    _P('machine_name', 'rotor_sim', '', 'hardware_id of the status on /diagnostics'),
    # Machine geometry and model coefficients: the same names and units as the sim's.
    _P('natural_frequency_hz', 100.0, 'Hz', 'f_n = ω2/2π, natural frequency of the rotor '
       'on the stator at zero clearance', 0.1, 1.0e5, runtime=True),
    _P('eccentricity_m', 0.2e-3, 'm', 'mass eccentricity e; R = r/e', 1.0e-9, 1.0,
       runtime=True),
    _P('clearance_m', 0.21e-3, 'm', 'radial clearance r0 (R0 = r0/e)', 1.0e-9, 1.0,
       runtime=True),
    _P('disk_radius_m', 4.2e-3, 'm', 'disk radius at the contact r_d (Rd = r_d/e), '
       '> clearance_m', 1.0e-9, 10.0, runtime=True),
    _P('beta', 0.04, '', 'shaft/contact stiffness ratio β = k_s/k_b', 0.0, 100.0,
       runtime=True),
    _P('zeta', 0.05, '', 'damping ratio ζ', 0.0, 10.0, runtime=True),
    _P('gamma', 0.05, '', 'cross-coupling stiffness ratio γ = Q_s/k_b', 0.0, 10.0,
       runtime=True),
    _P('mu', 0.2, '', 'Coulomb friction coefficient μ at the rub', 0.0, 10.0, runtime=True),
    _P('probe_x_angle_deg', 45.0, 'deg', 'X probe axis, counterclockwise from +x of '
       'rotor_probe_plane', -360.0, 360.0, runtime=True),
    _P('probe_y_angle_deg', 135.0, 'deg', 'Y probe axis, counterclockwise from +x (not '
       'parallel to the X probe)', -360.0, 360.0, runtime=True),
    # Stream and windows.
    _P('sample_rate_hz', 10000.0, 'Hz', 'expected probe sample rate; a stream at another '
       'rate is reported (sample_rate_change) and analysed at its own rate', 1.0, 1.0e7,
       runtime=True),
    _P('max_block_size', 4096, 'samples', 'largest accepted block (larger ones are '
       'refused as malformed_too_large); at most window_length', 1, MAX_BLOCK_SIZE,
       runtime=True),
    _P('window_length', 4096, 'samples', 'samples per analysis window', 16, 1 << 20,
       runtime=True),
    _P('window_overlap', 0.5, '', 'fraction of a window shared with the next one',
       0.0, 0.95, runtime=True),
    _P('window_function', 'hann', '', 'window function of the spectrum and 1X fit',
       choices=WINDOW_NAMES, runtime=True),
    _P('max_gap_samples', 0.5, 'samples', 'stamp deviation from the expected next sample '
       'time tolerated before a gap (or a step back) resets the window', 0.01, 1000.0,
       runtime=True),
    _P('sg_window', 7, 'samples', 'Savitzky–Golay window of the kinematics (odd)',
       5, 1001, runtime=True),
    _P('sg_order', 3, '', 'Savitzky–Golay polynomial order (< sg_window − 1)', 1, 10,
       runtime=True),
    # Status.
    _P('dry_whip_windows', 3, 'windows', 'consecutive pure-rolling windows that raise the '
       'status to ERROR (sustained dry whip)', 1, 100000, runtime=True),
    _P('stale_timeout_s', 2.0, 's', 'wall time without a probe block after which the '
       'status is STALE', 0.05, 3600.0, runtime=True),
    _P('fault_hold_s', 5.0, 's', 'wall time an input fault keeps the status raised after '
       'its last occurrence', 0.0, 3600.0, runtime=True),
    _P('log_throttle_s', 10.0, 's', 'shortest wall-time interval between two log lines of '
       'one fault kind', 0.0, 3600.0, runtime=True),
    _P('diagnostics_period_s', 0.5, 's', 'wall-time interval of /diagnostics (level and '
       'regime changes are published at once; 0: after every window)', 0.0, 60.0,
       runtime=True),
    # Topics and QoS.
    _P('publish_spectrum', True, '', 'publish the full spectrum of every window on '
       'full_spectrum'),
    _P('publish_whirl', True, '', 'publish the whirl/orbit summary of every window on '
       'whirl'),
    _P('reliable', False, '', 'reliable QoS for probes and rotor_state instead of '
       'sensor-data (best effort)'),
    _P('qos_depth', 50, 'messages', 'history depth of the probes and rotor_state '
       'subscriptions', 1, 10000),
    # Rerun.
    _P('rerun_mode', 'save', '', "Rerun output: 'save' (rerun_path), 'spawn' a viewer, "
       "'connect' (rerun_address), 'serve' the web viewer, or 'off'", choices=MODES),
    _P('rerun_path', 'recordings/rotor_monitor.rrd', '', "recording file of mode 'save'"),
    _P('rerun_address', DEFAULT_ADDRESS, '', "viewer address of mode 'connect'"),
    _P('rerun_web_port', 0, '', "web viewer (HTTP) port of mode 'serve' (0: the SDK "
       'default)', 0, 65535),
    _P('rerun_grpc_port', 0, '', "gRPC port of mode 'serve' (0: the SDK default, 9876)",
       0, 65535),
    _P('rerun_max_file_mb', 64.0, 'MiB', 'size cap of one recording file; logging goes '
       'on in the next file (name.0001.rrd, ...); 0: no cap', 0.0, 1.0e6),
    _P('rerun_max_files', 16, 'files', 'recording files kept when rotating (oldest '
       'deleted)', 1, 100000),
    _P('rerun_spectrum_max_hz', 500.0, 'Hz', 'frequency span ±f of the spectrum and '
       'cascade views', 1.0, 1.0e7),
    _P('rerun_cascade_rows', 120, 'windows', 'spectra kept in the cascade image', 2, 4096),
    _P('rerun_cascade_every', 5, 'views', 'log the cascade image with every n-th view',
       1, 100000),
    _P('rerun_trace_stride', 5, 'samples', 'log every n-th probe sample and every 2n-th V_rel '
       'sample (display decimation; the analysis uses all)', 1, 100000),
    _P('rerun_view_rate_hz', 5.0, 'Hz', 'highest wall-clock rate of the orbit, spectrum and '
       'cascade views and, live, of sending queued series (0: every window; mode save '
       'sends every 2 s)', 0.0, 1000.0),
    _P('rerun_orbit_points', 1024, 'samples', 'newest samples of a window drawn as the '
       'unfiltered orbit', 16, 1 << 20),
)
PARAM_BY_NAME: Dict[str, ParamSpec] = {p.name: p for p in PARAMS}
RUNTIME_PARAMS = tuple(p.name for p in PARAMS if p.runtime)


@dataclass(frozen=True)
class DetectorConfig(ParamConfig):
    """
    Validated configuration of the detector (see :data:`PARAMS` for every field).

    Raises
    ------
    ConfigError
        On construction, if a value has the wrong type or range, or a combination is
        invalid (clearance not below the disk radius, a block larger than the window,
        parallel probes, an even Savitzky–Golay window, a rate too low for f_n, ...).

    """

    _params = PARAM_BY_NAME
    _numpy_scalars = True

    machine_name: str = 'rotor_sim'
    natural_frequency_hz: float = 100.0
    eccentricity_m: float = 0.2e-3
    clearance_m: float = 0.21e-3
    disk_radius_m: float = 4.2e-3
    beta: float = 0.04
    zeta: float = 0.05
    gamma: float = 0.05
    mu: float = 0.2
    probe_x_angle_deg: float = 45.0
    probe_y_angle_deg: float = 135.0
    sample_rate_hz: float = 10000.0
    max_block_size: int = 4096
    window_length: int = 4096
    window_overlap: float = 0.5
    window_function: str = 'hann'
    max_gap_samples: float = 0.5
    sg_window: int = 7
    sg_order: int = 3
    dry_whip_windows: int = 3
    stale_timeout_s: float = 2.0
    fault_hold_s: float = 5.0
    log_throttle_s: float = 10.0
    diagnostics_period_s: float = 0.5
    publish_spectrum: bool = True
    publish_whirl: bool = True
    reliable: bool = False
    qos_depth: int = 50
    rerun_mode: str = 'save'
    rerun_path: str = 'recordings/rotor_monitor.rrd'
    rerun_address: str = DEFAULT_ADDRESS
    rerun_web_port: int = 0
    rerun_grpc_port: int = 0
    rerun_max_file_mb: float = 64.0
    rerun_max_files: int = 16
    rerun_spectrum_max_hz: float = 500.0
    rerun_cascade_rows: int = 120
    rerun_cascade_every: int = 5
    rerun_trace_stride: int = 5
    rerun_view_rate_hz: float = 5.0
    rerun_orbit_points: int = 1024

    def __post_init__(self) -> None:
        """Check types, ranges and combinations."""
        self._check_fields()
        if not self.machine_name.strip():
            raise ConfigError('machine_name', 'must not be empty')
        if self.clearance_m >= self.disk_radius_m:
            raise ConfigError('clearance_m', f'clearance {self.clearance_m:g} m must be '
                                             f'smaller than disk_radius_m '
                                             f'{self.disk_radius_m:g} m')
        if self.max_block_size > self.window_length:
            raise ConfigError('max_block_size', f'{self.max_block_size} samples is larger '
                                                f'than window_length {self.window_length}')
        if self.sg_window % 2 == 0:
            raise ConfigError('sg_window', f'must be odd, got {self.sg_window}')
        if self.sg_order >= self.sg_window - 1:
            raise ConfigError('sg_order', f'{self.sg_order} must be below sg_window − 1 = '
                                          f'{self.sg_window - 1}')
        if self.sg_window > self.window_length:
            raise ConfigError('sg_window', f'{self.sg_window} samples is longer than '
                                           f'window_length {self.window_length}')
        if self.sample_rate_hz < MIN_SAMPLES_PER_FN * self.natural_frequency_hz:
            raise ConfigError('sample_rate_hz', f'{self.sample_rate_hz:g} Hz is below '
                                                f'{MIN_SAMPLES_PER_FN:g} samples per period '
                                                f'of natural_frequency_hz '
                                                f'{self.natural_frequency_hz:g} Hz')
        if self.rerun_mode == 'save' and not self.rerun_path.strip():
            raise ConfigError('rerun_path', "must name a file when rerun_mode is 'save'")
        if self.rerun_mode == 'connect' and not self.rerun_address.strip():
            raise ConfigError('rerun_address', "must be set when rerun_mode is 'connect'")
        try:
            self.probes
        except ValueError as exc:
            raise ConfigError('probe_y_angle_deg', str(exc)) from exc
        try:
            self.machine
        except ValueError as exc:
            raise ConfigError('eccentricity_m', f'the machine model refuses the geometry: '
                                                f'{exc}') from exc

    @property
    def scale(self) -> MachineScale:
        """Natural frequency and eccentricity."""
        return MachineScale(self.natural_frequency_hz, self.eccentricity_m)

    @property
    def probes(self) -> ProbePair:
        """Probe mounting angles."""
        return ProbePair.from_degrees(self.probe_x_angle_deg, self.probe_y_angle_deg)

    @property
    def machine(self) -> RotorParams:
        """Nondimensional model parameters (Ω is measured, so ``omega`` is 0 here)."""
        return RotorParams(beta=self.beta, zeta=self.zeta, gamma=self.gamma, mu=self.mu,
                           r0=self.clearance_m / self.eccentricity_m,
                           rd=self.disk_radius_m / self.eccentricity_m, omega=0.0)

    @property
    def window(self) -> WindowSpec:
        """Window length, overlap and function."""
        return WindowSpec(self.window_length, self.window_overlap, self.window_function)

    def analyzer_config(self, sample_rate_hz: Optional[float] = None) -> AnalyzerConfig:
        """Return the DSP configuration, at ``sample_rate_hz`` if given (a measured rate)."""
        return AnalyzerConfig(
            sample_rate_hz=float(sample_rate_hz or self.sample_rate_hz), window=self.window,
            probes=self.probes, scale=self.scale, machine=self.machine,
            sg_window=self.sg_window, sg_order=self.sg_order)

    def rerun_logger(self) -> RerunLogger:
        """Create the Rerun logger of this configuration (mode 'off': a no-op logger)."""
        return RerunLogger(
            mode=self.rerun_mode, path=self.rerun_path, address=self.rerun_address,
            machine=self.machine_name, clearance_m=self.clearance_m,
            probe_angles_rad=(math.radians(self.probe_x_angle_deg),
                              math.radians(self.probe_y_angle_deg)),
            max_file_mb=self.rerun_max_file_mb, max_files=self.rerun_max_files,
            spectrum_max_hz=self.rerun_spectrum_max_hz, cascade_rows=self.rerun_cascade_rows,
            cascade_every=self.rerun_cascade_every, trace_stride=self.rerun_trace_stride,
            view_rate_hz=self.rerun_view_rate_hz, window_function=self.window_function,
            web_port=self.rerun_web_port or None, grpc_port=self.rerun_grpc_port or None)


@dataclass(frozen=True)
class StreamFault:
    """
    A problem with one probe block found by :class:`StreamChecker`.

    Attributes
    ----------
    kind : str
        Fault kind (see :data:`rotor_monitor.diagnostics.FAULT_LEVELS`).
    detail : str
        What exactly was wrong.
    drop : bool
        Whether the block must be dropped (True) or starts a fresh window (False).
    new_rate_hz : float or None
        For 'sample_rate_change': the stream's rate, to re-configure the analysis.

    """

    kind: str
    detail: str
    drop: bool = False
    new_rate_hz: Optional[float] = None


class StreamChecker:
    """
    Check the time base of consecutive probe blocks: rate, repeats, steps back, gaps.

    Parameters
    ----------
    sample_rate_hz : float
        Expected sample rate [Hz].
    max_gap_samples : float
        Tolerated deviation of a block stamp from the expected next sample time, in
        sample periods.

    """

    def __init__(self, sample_rate_hz: float, max_gap_samples: float = 0.5) -> None:
        """Start without a previous block."""
        self.set_rate(sample_rate_hz)
        self.max_gap_samples = float(max_gap_samples)
        self.prev_stamp_ns: Optional[int] = None
        self.next_ns: Optional[int] = None

    def set_rate(self, sample_rate_hz: float) -> None:
        """Set the expected sample rate [Hz]."""
        self.sample_rate_hz = float(sample_rate_hz)
        self.dt_s = 1.0 / self.sample_rate_hz

    def reset(self) -> None:
        """Forget the previous block: the next one starts the stream afresh."""
        self.prev_stamp_ns = None
        self.next_ns = None

    def check(self, blk: ProbeBlock) -> Optional[StreamFault]:
        """
        Check a decoded block against the expected rate and the previous block.

        Returns
        -------
        StreamFault or None
            None for a good continuation.  A dropped block leaves the state unchanged;
            otherwise the block becomes the reference for the next one.

        """
        n = len(blk)
        if n > 1:
            steps = np.diff(blk.t_offset)
            period = float((blk.t_offset[-1] - blk.t_offset[0]) / (n - 1))
            if np.max(np.abs(steps - period)) > RATE_TOLERANCE * period:
                return StreamFault('nonuniform_sampling', f'sample spacing inside the block '
                                   f'varies from {steps.min():.6g} to {steps.max():.6g} s',
                                   drop=True)
            if abs(period * self.sample_rate_hz - 1.0) > RATE_TOLERANCE:
                rate = 1.0 / period
                detail = (f'block at {rate:.6g} Hz, expected {self.sample_rate_hz:.6g} Hz; '
                          f'analysis re-configured for {rate:.6g} Hz')
                self._accept(blk, 1.0 / rate)
                return StreamFault('sample_rate_change', detail, new_rate_hz=rate)
        fault = None
        if self.next_ns is not None:
            tol_ns = self.max_gap_samples * self.dt_s * 1e9
            diff_ns = blk.stamp_ns - self.next_ns
            if blk.stamp_ns == self.prev_stamp_ns:
                return StreamFault('stamp_repeated', f'block stamp {blk.stamp_ns} ns repeats '
                                   'the previous one; block dropped', drop=True)
            if diff_ns < -tol_ns:
                fault = StreamFault('stamp_backwards', f'block stamp {blk.stamp_ns} ns is '
                                    f'{-diff_ns * 1e-9:.6g} s before the expected '
                                    f'{self.next_ns} ns; window restarted')
            elif diff_ns > tol_ns:
                missing = diff_ns * 1e-9 / (n * self.dt_s)
                fault = StreamFault('stamp_gap', f'{diff_ns * 1e-9:.6g} s of samples missing '
                                    f'(about {missing:.3g} blocks of {n}) before stamp '
                                    f'{blk.stamp_ns} ns; window restarted')
        self._accept(blk, self.dt_s)
        return fault

    def _accept(self, blk: ProbeBlock, dt_s: float) -> None:
        self.prev_stamp_ns = blk.stamp_ns
        last_ns = blk.stamp_ns + int(round(float(blk.t_offset[-1]) * 1e9))
        self.next_ns = last_ns + int(round(dt_s * 1e9))


def encode_spectrum(stamp_ns: int, freqs_hz: np.ndarray, amp_m: np.ndarray,
                    frame_id: str = FRAME_ID) -> PointCloud2:
    """
    Pack a full spectrum into the ``full_spectrum`` PointCloud2.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the window's first sample [ns].
    freqs_hz, amp_m : numpy.ndarray
        Signed frequencies [Hz] (ascending) and 0-pk amplitudes [m], equal length.
    frame_id : str
        Frame of the orbit the spectrum belongs to.

    Returns
    -------
    sensor_msgs.msg.PointCloud2
        height 1, width = bins, little-endian, point_step 16, FLOAT64 fields
        ``frequency`` (offset 0) and ``amplitude`` (offset 8).

    """
    f = np.asarray(freqs_hz, dtype='<f8')
    a = np.asarray(amp_m, dtype='<f8')
    if f.shape != a.shape or f.ndim != 1:
        raise ValueError(f'spectrum arrays differ in shape: {f.shape} vs {a.shape}')
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(int(stamp_ns), 0),
                                                            1_000_000_000)
    msg.header.frame_id = frame_id
    msg.height, msg.width = 1, int(f.size)
    msg.fields = [PointField(name='frequency', offset=0, datatype=PointField.FLOAT64,
                             count=1),
                  PointField(name='amplitude', offset=8, datatype=PointField.FLOAT64,
                             count=1)]
    msg.is_bigendian = False
    msg.point_step = 16
    msg.row_step = 16 * int(f.size)
    msg.data = np.column_stack([f, a]).tobytes()
    msg.is_dense = True
    return msg


def decode_spectrum(msg: PointCloud2) -> Tuple[np.ndarray, np.ndarray]:
    """Unpack a ``full_spectrum`` message into (frequency [Hz], amplitude [m]) arrays."""
    rec = np.frombuffer(bytes(msg.data), dtype='<f8').reshape(int(msg.width), 2)
    return rec[:, 0].copy(), rec[:, 1].copy()


class DetectorCore:
    """
    The detector without ROS: blocks in, statuses, spectra, whirl summaries out.

    Parameters
    ----------
    cfg : DetectorConfig
        Configuration.
    publish : callable
        ``publish(topic, message)`` for 'diagnostics' (DiagnosticArray), 'full_spectrum'
        (PointCloud2) and 'whirl' (DiagnosticStatus).
    log : callable
        ``log(level, text)`` with a diagnostics level int (OK = info).
    node_name : str
        Name used in status names.
    rerun : RerunLogger, optional
        Rerun logger (default: the one of ``cfg``; pass a disabled logger in tests).
    clock : callable
        Monotonic wall clock [s] (default ``time.monotonic``).
    wants : callable, optional
        ``wants(topic)``: whether anyone listens to 'full_spectrum' or 'whirl' now; the
        messages are neither built nor published otherwise (default: always).
    stamp_clock : callable, optional
        Current time [ns] for the /diagnostics header (the node's ROS clock); default:
        the stamp of the last sample received.

    """

    def __init__(self, cfg: DetectorConfig, publish: Callable[[str, Any], None],
                 log: Callable[[int, str], None], node_name: str = 'detector',
                 rerun: Optional[RerunLogger] = None,
                 clock: Callable[[], float] = time.monotonic,
                 wants: Optional[Callable[[str], bool]] = None,
                 stamp_clock: Optional[Callable[[], int]] = None) -> None:
        """Build the analysis pipeline, the status and the Rerun logger."""
        self.publish = publish
        self.wants = wants or (lambda topic: True)
        self.stamp_clock = stamp_clock or (lambda: int(round(self.last_stamp_s * 1e9)))
        self.log = log
        self.node_name = node_name
        self.clock = clock
        if rerun is None:
            try:
                rerun = cfg.rerun_logger()
            except Exception as exc:  # noqa: B902 - the SDK raises many kinds; name the cause
                raise ConfigError('rerun_mode', f'cannot start Rerun in mode '
                                                f'{cfg.rerun_mode!r}: {exc}') from exc
        self.rerun = rerun
        self.cfg = cfg
        self.faults = FaultTracker(cfg.fault_hold_s, cfg.log_throttle_s)
        self.status = StatusBuilder(cfg.machine_name, f'{node_name}: {cfg.machine_name}',
                                    cfg.dry_whip_windows, cfg.stale_timeout_s)
        self.blocks = 0            #: good blocks accepted
        self.dropped = 0           #: blocks refused or dropped
        self.resets = 0            #: window restarts after a fault
        self.analysis_s = 0.0      #: CPU time spent in the DSP pipeline [s]
        self.last_block: Optional[float] = None   # monotonic time of the last good block
        self.last_stamp_s: float = 0.0
        self.rotor_state_rpm = math.nan
        self._stale = True
        self._published_level: Optional[int] = None
        self._published_regime: Optional[str] = None
        self._last_publish = -math.inf
        self._logged_kin_until = -math.inf
        self._build(cfg, cfg.sample_rate_hz)

    # -- configuration -----------------------------------------------------------------
    def _build(self, cfg: DetectorConfig, rate_hz: float) -> None:
        self.rate_hz = float(rate_hz)
        self.analyzer = WindowAnalyzer(cfg.analyzer_config(rate_hz))
        self.windows = SlidingWindows(cfg.window, rate_hz,
                                      max_gap_factor=1.0 + cfg.max_gap_samples)
        self.checker = StreamChecker(rate_hz, cfg.max_gap_samples)

    def reconfigure(self, cfg: DetectorConfig) -> None:
        """
        Apply a new configuration (run-time parameter change); the window restarts.

        Parameters
        ----------
        cfg : DetectorConfig
            Validated configuration; start-up-only fields must equal the current ones.

        """
        self.cfg = cfg
        self.faults.hold_s, self.faults.log_throttle_s = cfg.fault_hold_s, cfg.log_throttle_s
        self.status.dry_whip_windows = cfg.dry_whip_windows
        self.status.stale_timeout_s = cfg.stale_timeout_s
        self._build(cfg, cfg.sample_rate_hz)
        self.status.reset()

    # -- input ---------------------------------------------------------------------------
    def _fault(self, kind: str, detail: str, now: float) -> None:
        line = self.faults.report(kind, detail, now)
        if line is not None:
            level = self.faults.records[kind].level
            self.log(level, line)
            self.rerun.log_event(self.last_stamp_s, line, level_name(level))

    def _restart(self) -> None:
        self.windows.reset()
        self.status.reset()
        self.resets += 1

    def on_probes(self, msg: Any) -> int:
        """
        Take one probe-stream message.

        Parameters
        ----------
        msg : sensor_msgs.msg.PointCloud2
            The message (anything else is reported as malformed).

        Returns
        -------
        int
            Number of windows analysed from it.

        """
        now = self.clock()
        try:
            blk = decode_block(msg, max_block_size=self.cfg.max_block_size)
        except StreamError as exc:
            self.dropped += 1
            self._fault(f'malformed_{exc.kind}', exc.message, now)
            self._maybe_publish(now)
            return 0
        except Exception as exc:  # noqa: B902 - a broken message must never stop the node
            self.dropped += 1
            self._fault('malformed_type', f'undecodable message: {exc!r}', now)
            self._maybe_publish(now)
            return 0
        if self._stale:
            # First block after start-up or a stale stream: resynchronise, no gap fault.
            self.checker.reset()
            self._restart()
            if self.last_block is not None:
                self.log(OK, 'probe stream resumed; resynchronised')
                self.rerun.log_event(blk.stamp_ns * 1e-9, 'probe stream resumed', 'OK')
            self._stale = False
        fault = self.checker.check(blk)
        if fault is not None:
            self._fault(fault.kind, fault.detail, now)
            if fault.drop:
                self.dropped += 1
                self._maybe_publish(now)
                return 0
            if fault.new_rate_hz is not None:
                self._rebuild_rate(fault.new_rate_hz, now)
            self._restart()
        self.blocks += 1
        self.last_block = now
        self.last_stamp_s = float(blk.t[-1])
        self.rerun.log_block(blk.t, blk.x, blk.y, blk.phase)
        n = 0
        for w in self.windows.push(blk.t, blk.x, blk.y, blk.phase):
            self._analyse(w, now)
            n += 1
        self._maybe_publish(now)
        return n

    def _rebuild_rate(self, rate_hz: float, now: float) -> None:
        try:
            cfg = self.cfg.replace(sample_rate_hz=rate_hz)
            self._build(cfg, rate_hz)
        except (ValueError, ConfigError) as exc:
            self._fault('analysis_error', f'cannot analyse at {rate_hz:g} Hz: {exc}', now)

    def on_rotor_state(self, msg: Any) -> None:
        """Take one ``rotor_state`` message (speed for the status; faults reported)."""
        now = self.clock()
        try:
            _, _, speed = decode_rotor_state(msg)
        except StreamError as exc:
            self._fault('rotor_state', f'{exc.kind}: {exc.message}', now)
            return
        except Exception as exc:  # noqa: B902 - never let a message stop the node
            self._fault('rotor_state', f'undecodable message: {exc!r}', now)
            return
        self.rotor_state_rpm = speed * 60.0 / (2.0 * math.pi)

    # -- analysis ------------------------------------------------------------------------
    def _analyse(self, w: Any, now: float) -> None:
        c0 = time.process_time()
        try:
            res = self.analyzer.analyze(w.t, w.probe_x, w.probe_y, w.phase)
        except Exception as exc:  # noqa: B902 - a monitor reports a bad window, not dies
            # ValueError is the analyzer's documented refusal of invalid data; anything
            # else is a bug in the analysis, reported the same way with its type.
            self.analysis_s += time.process_time() - c0
            text = str(exc) if isinstance(exc, ValueError) else f'{type(exc).__name__}: {exc}'
            self._fault('analysis_error', text, now)
            self.status.reset()
            return
        self.analysis_s += time.process_time() - c0
        stamp = float(w.t[-1])
        summary = summarize(res, self.cfg.natural_frequency_hz, stamp)
        self.status.update(summary)
        stamp0_ns = int(round(float(w.t[0]) * 1e9))
        if self.cfg.publish_spectrum and self.wants('full_spectrum'):
            self.publish('full_spectrum', encode_spectrum(
                stamp0_ns, res.spectrum.freqs_hz, res.spectrum.amplitude))
        if self.cfg.publish_whirl and self.wants('whirl'):
            self.publish('whirl', self._whirl_message(res, summary, stamp0_ns))
        if self.rerun.enabled:
            self.rerun.log_window(self._view(w, res, summary))

    def _whirl_message(self, res: Any, s: Any, stamp0_ns: int) -> DiagnosticStatus:
        ell = res.ellipse
        values = [
            ('window_stamp_ns', str(stamp0_ns)),
            ('window_duration_s', fmt(float(res.duration_s))),
            ('speed_rpm', fmt(s.speed_rpm)),
            ('whirl_frequency_hz', fmt(s.whirl_hz)),
            ('whirl_direction', s.whirl_direction),
            ('forward_1x_m', fmt(float(ell.forward_radius))),
            ('backward_1x_m', fmt(float(ell.backward_radius))),
            ('semi_major_1x_m', fmt(float(ell.semi_major))),
            ('semi_minor_1x_m', fmt(float(ell.semi_minor))),
            ('inclination_1x_deg', fmt(math.degrees(ell.inclination_rad))
             if math.isfinite(ell.inclination_rad) else 'nan'),
            ('precession_1x', ell.precession),
            ('backward_line_hz', fmt(s.backward_hz)),
            ('backward_line_m', fmt(s.backward_amp_m)),
            ('forward_line_hz', fmt(float(res.lines.forward_hz))),
            ('forward_line_m', fmt(float(res.lines.forward_amp))),
            ('backward_forward_ratio', fmt(s.backward_forward_ratio)),
            ('orbit_radius_max_m', fmt(s.radius_max_m)),
            ('orbit_radius_mean_m', fmt(float(res.orbit.radius_mean))),
            ('clearance_m', fmt(float(res.orbit.clearance))),
            ('orbit_max_over_clearance', fmt(s.max_over_clearance)),
        ]
        return DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{self.node_name}: whirl',
                                message=f'{s.whirl_direction} whirl {s.whirl_hz:+.2f} Hz',
                                hardware_id=self.cfg.machine_name,
                                values=[KeyValue(key=k, value=v) for k, v in values])

    def _view(self, w: Any, res: Any, s: Any) -> WindowView:
        kin = res.kinematics
        scale = self.cfg.scale
        k = self.cfg.rerun_orbit_points
        # Each sample's V_rel is logged once although windows overlap: the new samples are
        # a tail of the (sorted) window.
        new = slice(int(np.searchsorted(w.t, self._logged_kin_until, side='right')), None)
        self._logged_kin_until = float(w.t[-1])
        level, why = self.status.regime_level()
        lines = res.lines
        return WindowView(
            stamp=float(w.t[-1]), orbit_x=res.x_m[-k:], orbit_y=res.y_m[-k:],
            freqs_hz=res.spectrum.freqs_hz, amp_m=res.spectrum.amplitude,
            regime=s.regime.value, level=level_name(level), fwd_1x=res.ellipse.forward,
            bwd_1x=res.ellipse.backward, t_kin=w.t[new],
            vrel_m_s=kin.vrel[new] * (scale.eccentricity_m * scale.omega2),
            sticking=kin.stick[new], confidence=s.confidence, tau_rel=s.tau_rel,
            contact_fraction=s.contact_fraction, whirl_hz=s.whirl_hz,
            one_x_hz=s.speed_rpm / 60.0, bf_ratio=s.backward_forward_ratio,
            speed_rpm=s.speed_rpm, critical_rpm=s.critical_rpm, reason=why,
            omega_ratio=s.omega_ratio, rolling_possible=s.rolling_possible,
            disagreement=s.disagreement, max_over_clearance=s.max_over_clearance,
            probe_pkpk_m=(float(np.ptp(w.probe_x)), float(np.ptp(w.probe_y))),
            backward_line=(lines.backward_hz, lines.backward_amp),
            forward_line=(lines.forward_hz, lines.forward_amp))

    # -- status --------------------------------------------------------------------------
    def current_status(self, now: Optional[float] = None) -> Status:
        """Return the machine's status now."""
        now = self.clock() if now is None else now
        extra = [
            ('blocks', str(self.blocks)),
            ('blocks_dropped', str(self.dropped)),
            ('window_restarts', str(self.resets)),
            ('input_faults', str(self.faults.total())),
            ('sample_rate_hz', fmt(self.rate_hz)),
            ('rotor_state_speed_rpm', fmt(self.rotor_state_rpm)),
        ]
        return self.status.status(now, self.last_block, self.faults.active(now), extra)

    def _maybe_publish(self, now: float, force: bool = False) -> None:
        st = None
        level, _ = self.status.regime_level()
        last = self.status.last
        regime = last.regime.value if last is not None else ''
        changed = regime != self._published_regime
        if not (force or changed or now - self._last_publish >= self.cfg.diagnostics_period_s):
            # Cheap check first: a level change from faults also forces a publication.
            act = self.faults.active(now)
            top = max([level] + [f.level for f in act])
            if top == self._published_level:
                return
        st = self.current_status(now)
        self._last_publish = now
        if st.level != self._published_level and self._published_level is not None:
            self.log(st.level if st.level != OK else OK,
                     f'status {level_name(self._published_level)} -> '
                     f'{level_name(st.level)}: {st.message}')
        if regime != self._published_regime and last is not None:
            self.rerun.log_event(last.stamp_s, f'{level_name(st.level)}: {st.message}',
                                 level_name(st.level))
        self._published_level = st.level
        self._published_regime = regime
        self.publish('diagnostics', make_diagnostic_array(self.stamp_clock(), [st]))

    def tick(self) -> None:
        """Timer: detect a stale stream and publish the status at the configured period."""
        now = self.clock()
        age = math.inf if self.last_block is None else now - self.last_block
        if age > self.cfg.stale_timeout_s and not self._stale:
            self._stale = True
            self.status.reset()
            self.windows.reset()
            msg = f'probe stream stale: no block for {age:.1f} s'
            self.log(WARN, msg)
            self.rerun.log_event(self.last_stamp_s, msg, 'STALE')
        self._maybe_publish(now)

    def close(self) -> None:
        """Flush and close the Rerun recording."""
        self.rerun.close()


# ------------------------------------------------------------------------------- ROS node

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
        super().__init__(node_name, **kwargs)
        cfg = declare_config(self, DetectorConfig, PARAM_BY_NAME)
        self.add_pre_set_parameters_callback(self._coerce_parameters)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        if cfg.reliable:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=cfg.qos_depth,
                             reliability=ReliabilityPolicy.RELIABLE)
        else:
            qos = QoSProfile(history=qos_profile_sensor_data.history,
                             depth=cfg.qos_depth,
                             reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability)
        self._pubs = {
            'diagnostics': self.create_publisher(DiagnosticArray, '/diagnostics', 10),
            'full_spectrum': self.create_publisher(PointCloud2, 'full_spectrum', 10)
            if cfg.publish_spectrum else None,
            'whirl': self.create_publisher(DiagnosticStatus, 'whirl', 10)
            if cfg.publish_whirl else None,
        }
        self.core = DetectorCore(cfg, self._publish, self._log, self.get_name(),
                                 rerun=rerun, wants=self._wanted,
                                 stamp_clock=lambda: self.get_clock().now().nanoseconds)
        self.create_subscription(PointCloud2, 'probes', self.core.on_probes, qos)
        self.create_subscription(JointState, 'rotor_state', self.core.on_rotor_state,
                                 qos)
        # Staleness is judged on the wall clock: simulated time stops with the stream.
        self._timer = self.create_timer(
            min(0.1, max(cfg.diagnostics_period_s, 0.01)), self.core.tick,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'monitoring {cfg.machine_name}: f_n {cfg.natural_frequency_hz:g} Hz, '
            f'e {cfg.eccentricity_m:g} m, r0 {cfg.clearance_m:g} m, r_d '
            f'{cfg.disk_radius_m:g} m, mu {cfg.mu:g}, gamma {cfg.gamma:g}; windows of '
            f'{cfg.window_length} samples ({cfg.window_function}, overlap '
            f'{cfg.window_overlap:g}) at {cfg.sample_rate_hz:g} Hz; rerun '
            f'{cfg.rerun_mode}' + (f' -> {cfg.rerun_path}' if cfg.rerun_mode == 'save'
                                   else ''))
        if cfg.rerun_mode == 'save' and cfg.rerun_max_file_mb <= 0.0:
            # The SDK keeps metadata of every chunk in memory until the file closes.
            self.get_logger().warn(
                'rerun_max_file_mb is 0: the recording never rotates, so the file and the '
                'memory the Rerun SDK keeps for its footer (about 3 MB per minute at real '
                'time) grow without bound')

    @property
    def config(self) -> DetectorConfig:
        """Return the configuration in force."""
        return self.core.cfg

    def _wanted(self, topic: str) -> bool:
        # Per-window topics are built only for subscribers (a spectrum is 64 KiB).
        pub = self._pubs.get(topic)
        return pub is not None and pub.get_subscription_count() > 0

    def _publish(self, topic: str, msg: Any) -> None:
        pub = self._pubs.get(topic)
        if pub is not None:
            pub.publish(msg)

    def _log(self, level: int, text: str) -> None:
        logger = self.get_logger()
        if level >= ERROR:
            logger.error(text)
        elif level == WARN:
            logger.warn(text)
        else:
            logger.info(text)

    def _coerce_parameters(self, params: List[Parameter]) -> List[Parameter]:
        return coerce_parameters(params, PARAM_BY_NAME)

    def _candidate(self, params: List[Parameter]) -> DetectorConfig:
        return self.core.cfg.replace(**{p.name: p.value for p in params
                                        if p.name in PARAM_BY_NAME})

    def _validate_parameters(self, params: List[Parameter]) -> SetParametersResult:
        try:
            fixed = [p.name for p in params if p.name in PARAM_BY_NAME
                     and p.name not in RUNTIME_PARAMS]
            if fixed:  # read_only refuses these already; keep the reason explicit
                raise ConfigError(fixed[0], 'can only be set at start-up')
            self._candidate(params)
        except ConfigError as exc:
            self.get_logger().warn(f'refused parameter change: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params: List[Parameter]) -> None:
        if not any(p.name in PARAM_BY_NAME for p in params):
            return
        self.core.reconfigure(self._candidate(params))
        self.get_logger().info('parameters changed (window restarted): ' + ', '.join(
            f'{p.name}={p.value}' for p in params if p.name in PARAM_BY_NAME))

    def destroy_node(self) -> None:
        """Close the recording, then destroy the node."""
        self.core.close()
        super().destroy_node()


def _parse_cli(argv: Sequence[str]) -> None:
    parse_cli(argv, 'detector', 'Rub and backward-whirl monitor: subscribes to probes and '
              'rotor_state, publishes /diagnostics, full_spectrum and whirl, logs to Rerun.',
              PARAMS)


def _spin(node: Node, executor: SingleThreadedExecutor) -> None:
    executor.spin()


def main(args: Optional[List[str]] = None) -> int:
    """
    Run the detector node until SIGINT/SIGTERM.

    Parameters
    ----------
    args : list of str, optional
        Command line (default ``sys.argv``); ROS arguments follow ``--ros-args``.

    Returns
    -------
    int
        0 on a normal or signalled exit, 2 for invalid parameters or arguments.

    """
    return run_node('detector', args, _parse_cli, DetectorNode, _spin, (ConfigError,))


if __name__ == '__main__':
    sys.exit(main())
