"""
Parameters of the detector node, validated without ROS.

The machine it monitors (:class:`rotor_monitor.core.machine.Machine`) is the one the sim
simulates, given to both nodes by config/machine.yaml, with the same rules; the detector
may change all of it at run time (the analysis is rebuilt).  :class:`DetectorConfig`
adds the stream, window, status, topic and Rerun parameters, each declared once with its
spec.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import ClassVar, Dict, FrozenSet, Optional, Tuple

from rotor_monitor.core.machine import Machine
from rotor_monitor.core.params import RotorParams
from rotor_monitor.dsp import AnalyzerConfig, ProbePair, WINDOW_NAMES, WindowSpec
from rotor_monitor.dsp.runout import SlowRollCompensator
from rotor_monitor.interface.probe_stream import MAX_BLOCK_SIZE
from rotor_monitor.params.spec import ConfigError, param, ParamConfig, ParamSpec
from rotor_monitor.viz import AMPLITUDES, DEFAULT_ADDRESS, is_bind_address, MODES, RerunLogger

#: Minimum samples per period of the natural frequency f_n (the whirl lines lie near it).
MIN_SAMPLES_PER_FN = 4.0


@dataclass(frozen=True)
class DetectorConfig(Machine, ParamConfig):
    """
    Validated configuration of the detector: the machine plus the monitor's parameters.

    Raises
    ------
    ConfigError
        On construction, if a value has the wrong type or range, or a combination is
        invalid (the machine's rules, a block larger than the window, an inverted
        slow-roll band, a rate too low for f_n, ...).

    """

    #: A monitor's model of the machine can be corrected while it runs (not its name).
    _runtime_machine: ClassVar[FrozenSet[str]] = frozenset(Machine.field_names()) - {
        'machine_name'}
    _numpy_scalars: ClassVar[bool] = True

    sample_rate_hz: float = param(10000.0, 'Hz', 'expected probe sample rate; a stream at '
                                  'another rate is reported (sample_rate_change) and analysed at '
                                  'its own rate', 1.0, 1.0e7, runtime=True)
    max_block_size: int = param(4096, 'samples', 'largest accepted block (larger ones are '
                                'refused as malformed_too_large); at most window_length',
                                1, MAX_BLOCK_SIZE, runtime=True)
    window_length: int = param(4096, 'samples', 'samples per analysis window',
                               16, 1 << 20, runtime=True)
    window_overlap: float = param(0.5, '', 'fraction of a window shared with the next one',
                                  0.0, 0.95, runtime=True)
    window_function: str = param('hann', '', 'window function of the spectrum and 1X fit',
                                 choices=WINDOW_NAMES, runtime=True)
    max_gap_samples: float = param(0.5, 'samples', 'stamp deviation from the expected next '
                                   'sample time tolerated before a gap (or a step back) resets '
                                   'the window', 0.01, 1000.0, runtime=True)
    probe_scale_tolerance: float = param(0.02, '', "relative uncertainty of the probes' scale "
                                         'factor and of e: a sticking V_rel plateau this far '
                                         '(times Omega Rd) from 0 is corrected for, and radii '
                                         'down to R0 (1 - tolerance) may count as contact when '
                                         'sticks prove it; 0: the scale is exact',
                                         0.0, 0.2, runtime=True)
    slow_roll_min_rpm: float = param(0.0, 'rpm', 'lower end of the slow-roll speed band in '
                                     'which the runout waveform is captured (keyphasor-locked, '
                                     'per probe) and then subtracted; equal ends: no capture',
                                     0.0, 1.0e6, runtime=True)
    slow_roll_max_rpm: float = param(0.0, 'rpm', 'upper end of the slow-roll speed band',
                                     0.0, 1.0e6, runtime=True)
    slow_roll_revolutions: float = param(5.0, 'revolutions', 'rotor revolutions captured in '
                                         'the band before the compensation starts', 0.5, 1.0e6,
                                         runtime=True)
    runout_harmonics: int = param(4, '', 'harmonics 1X ... KX of the runout waveform', 1, 32,
                                  runtime=True)
    runout_file: str = param('', '', 'runout vector to subtract from the start (JSON written by '
                             'SlowRollCompensator.save); empty: none, or capture in the band',
                             runtime=True)
    dry_whip_windows: int = param(3, 'windows', 'consecutive pure-rolling windows that raise the '
                                  'status to ERROR (sustained dry whip)', 1, 100000, runtime=True)
    stale_timeout_s: float = param(2.0, 's', 'wall time without a probe block after which the '
                                   'status is STALE', 0.05, 3600.0, runtime=True)
    fault_hold_s: float = param(5.0, 's', 'wall time an input fault keeps the status raised '
                                'after its last occurrence', 0.0, 3600.0, runtime=True)
    log_throttle_s: float = param(10.0, 's', 'shortest wall-time interval between two log lines '
                                  'of one fault kind', 0.0, 3600.0, runtime=True)
    diagnostics_period_s: float = param(0.5, 's', 'wall-time interval of /diagnostics (level and '
                                        'regime changes are published at once; 0: after every '
                                        'window)', 0.0, 60.0, runtime=True)
    friction_estimation: bool = param(True, '', 'estimate the rub friction mu from the windows '
                                      '(in its own thread); the model check uses the estimate '
                                      'once the data bound it on both sides, else the typed mu',
                                      runtime=True)
    friction_cache_dir: str = param('', '', "directory of the friction estimator's core "
                                    'columns on disk, reused after a restart (files '
                                    'rotor_monitor-column-*.npz, created, never replaced); '
                                    'empty: none')
    estimate_gamma: bool = param(False, '', 'estimate gamma jointly with mu (needs a coast-down '
                                 'onset besides stick-slip windows; costs 16 core columns per '
                                 'speed) instead of taking the typed gamma', runtime=True)
    publish_spectrum: bool = param(True, '', 'publish the full spectrum of every window on '
                                   'full_spectrum')
    publish_whirl: bool = param(True, '', 'publish the whirl/orbit summary of every window on '
                                'whirl')
    reliable: bool = param(False, '', 'reliable QoS for probes and rotor_state instead of '
                           'sensor-data (best effort)')
    qos_depth: int = param(50, 'messages', 'history depth of the probes and rotor_state '
                           'subscriptions', 1, 10000)
    rerun_mode: str = param('save', '', "Rerun output: 'save' (rerun_path), 'spawn' a viewer, "
                            "'connect' (rerun_address), 'serve' the web viewer, or 'off'",
                            choices=MODES)
    rerun_path: str = param('recordings/rotor_monitor.rrd', '', "recording file of mode 'save'; "
                            'if a previous run recorded there, it is kept and this run records '
                            'to name_<UTC start>.rrd')
    rerun_address: str = param(DEFAULT_ADDRESS, '', "viewer address of mode 'connect'")
    rerun_web_port: int = param(0, '', "web viewer (HTTP) port of mode 'serve' (0: the SDK "
                                'default)', 0, 65535)
    rerun_grpc_port: int = param(0, '', "gRPC port of mode 'serve' (0: the SDK default, 9876)",
                                 0, 65535)
    rerun_max_file_mb: float = param(64.0, 'MiB', 'size cap of one recording file; logging goes '
                                     'on in the next file (name.0001.rrd, ...); 0: no cap',
                                     0.0, 1.0e6)
    rerun_max_files: int = param(16, 'files', 'recording files kept when rotating (oldest '
                                 'deleted)', 1, 100000)
    rerun_spectrum_max_hz: float = param(500.0, 'Hz', 'frequency span ±f of the spectrum and '
                                         'cascade views', 1.0, 1.0e7)
    rerun_cascade_rows: int = param(120, 'windows', 'spectra kept in the cascade image', 2, 4096)
    rerun_cascade_every: int = param(1, 'views', 'log the cascade image with every n-th view '
                                     '(1: with every view, so it follows the time cursor)',
                                     1, 100000)
    rerun_trace_stride: int = param(5, 'samples', 'display density of the probe traces and '
                                    'V_rel: each min/max pair sent stands for at least 2n '
                                    'samples (and for one third of a pixel column of a 350-px '
                                    'panel), so every peak is kept; 1: every sample (the '
                                    'analysis uses all)', 1, 100000)
    rerun_view_rate_hz: float = param(1.0, 'Hz', 'highest wall-clock rate of the orbit, spectrum '
                                      'and cascade views and, live, of sending queued series (0: '
                                      'every window; mode save sends every 10 s)', 0.0, 1000.0)
    rerun_bind: str = param('127.0.0.1', '', "listen address of mode 'serve' (web viewer and "
                            'gRPC); 127.0.0.1: this machine only; any other address exposes the '
                            'live data to the network without access control (a warning)')
    rerun_amplitude: str = param('pk-pk', '', 'amplitude convention of the spectrum, 1X, Bode, '
                                 "polar and cascade displays: 'pk-pk' (whirl-circle diameter, "
                                 "monitoring screens) or '0-pk' (radius)", choices=AMPLITUDES)
    orbit_alert_ratio: float = param(0.8, '', 'Alert setpoint of the orbit size (largest orbit '
                                     'radius / clearance_m): at or above it the status is at '
                                     'least WARN', 0.01, 100.0)
    orbit_danger_ratio: float = param(3.0, '', 'Danger setpoint of the orbit size (largest orbit '
                                      'radius / clearance_m, above orbit_alert_ratio): at or '
                                      'above it the status is ERROR', 0.01, 100.0)
    rerun_orbit_points: int = param(1024, 'samples', 'newest samples of a window drawn as the '
                                    'unfiltered orbit', 16, 1 << 20)

    def __post_init__(self) -> None:
        """Check types and ranges, the machine's rules, then the monitor's combinations."""
        self._check_fields()
        self._check_machine_rules()
        if self.max_block_size > self.window_length:
            raise ConfigError('max_block_size', f'{self.max_block_size} samples is larger '
                                                f'than window_length {self.window_length}')
        if self.slow_roll_min_rpm > self.slow_roll_max_rpm:
            raise ConfigError('slow_roll_min_rpm', f'{self.slow_roll_min_rpm:g} rpm is above '
                                                   f'slow_roll_max_rpm '
                                                   f'{self.slow_roll_max_rpm:g} rpm')
        if self.runout_file.strip():
            self.runout_compensator()  # refuses a file that is not a runout vector
        if self.sample_rate_hz < MIN_SAMPLES_PER_FN * self.natural_frequency_hz:
            raise ConfigError('sample_rate_hz', f'{self.sample_rate_hz:g} Hz is below '
                                                f'{MIN_SAMPLES_PER_FN:g} samples per period '
                                                f'of natural_frequency_hz '
                                                f'{self.natural_frequency_hz:g} Hz')
        if self.rerun_mode == 'save' and not self.rerun_path.strip():
            raise ConfigError('rerun_path', "must name a file when rerun_mode is 'save'")
        if self.orbit_danger_ratio <= self.orbit_alert_ratio:
            raise ConfigError('orbit_danger_ratio', f'{self.orbit_danger_ratio:g} must be above '
                                                    f'orbit_alert_ratio '
                                                    f'{self.orbit_alert_ratio:g}')
        if not is_bind_address(self.rerun_bind):
            raise ConfigError('rerun_bind', f'must be an IP address (127.0.0.1, 0.0.0.0, ::) '
                                            f'or localhost; got {self.rerun_bind!r}')
        if self.rerun_mode == 'connect' and not self.rerun_address.strip():
            raise ConfigError('rerun_address', "must be set when rerun_mode is 'connect'")

    @property
    def probes(self) -> ProbePair:
        """Probe mounting angles."""
        return ProbePair(*self.probe_angles_rad)

    @cached_property
    def model(self) -> RotorParams:
        """Nondimensional model parameters (Ω is measured, so ``omega`` is 0 here)."""
        # Cached (the config is frozen): the detector's model check reads it per window,
        # and building and range-checking RotorParams costs about 20 µs.
        return self.rotor_params(0.0)

    @property
    def window(self) -> WindowSpec:
        """Window length, overlap and function."""
        return WindowSpec(self.window_length, self.window_overlap, self.window_function)

    def analyzer_config(self, sample_rate_hz: Optional[float] = None) -> AnalyzerConfig:
        """Return the DSP configuration, at ``sample_rate_hz`` if given (a measured rate)."""
        return AnalyzerConfig(
            sample_rate_hz=float(sample_rate_hz or self.sample_rate_hz), window=self.window,
            probes=self.probes, scale=self.scale, machine=self.model,
            slow_roll_min_hz=self.slow_roll_min_rpm / 60.0,
            slow_roll_max_hz=self.slow_roll_max_rpm / 60.0,
            slow_roll_revolutions=self.slow_roll_revolutions,
            runout_harmonics=self.runout_harmonics,
            scale_tolerance=self.probe_scale_tolerance)

    def runout_compensator(self) -> SlowRollCompensator:
        """
        Return the runout compensation of this configuration.

        Raises
        ------
        ConfigError
            If ``runout_file`` cannot be read as a runout vector.

        """
        if not self.runout_file.strip():
            cfg = self.analyzer_config()
            return SlowRollCompensator((cfg.slow_roll_min_hz, cfg.slow_roll_max_hz),
                                       cfg.runout_harmonics, cfg.slow_roll_revolutions,
                                       cfg.runout_include_dc)
        try:
            return SlowRollCompensator.load(self.runout_file)
        except (OSError, ValueError) as exc:
            raise ConfigError('runout_file', f'cannot read {self.runout_file!r}: {exc}') from exc

    def rerun_logger(self) -> RerunLogger:
        """Create the Rerun logger of this configuration (mode 'off': a no-op logger)."""
        return RerunLogger(
            mode=self.rerun_mode, path=self.rerun_path, address=self.rerun_address,
            machine=self.machine_name, clearance_m=self.clearance_m,
            probe_angles_rad=self.probe_angles_rad,
            max_file_mb=self.rerun_max_file_mb, max_files=self.rerun_max_files,
            spectrum_max_hz=self.rerun_spectrum_max_hz, cascade_rows=self.rerun_cascade_rows,
            cascade_every=self.rerun_cascade_every, trace_stride=self.rerun_trace_stride,
            view_rate_hz=self.rerun_view_rate_hz, window_function=self.window_function,
            web_port=self.rerun_web_port or None, grpc_port=self.rerun_grpc_port or None,
            bind=self.rerun_bind, amplitude=self.rerun_amplitude,
            alert_ratio=self.orbit_alert_ratio, danger_ratio=self.orbit_danger_ratio)


#: Every parameter of the detector node, by name, and the ones it can change at run time.
PARAMS: Tuple[ParamSpec, ...] = DetectorConfig.specs()
PARAM_BY_NAME: Dict[str, ParamSpec] = DetectorConfig.spec_by_name()
RUNTIME_PARAMS: Tuple[str, ...] = DetectorConfig.runtime_names()
