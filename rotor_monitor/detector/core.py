"""
The detector without ROS: probe messages in, statuses, spectra and whirl summaries out.

:class:`DetectorCore` decodes each probe block (:mod:`rotor_monitor.interface.probe_stream`,
which reads the message by field name), checks its time base
(:mod:`rotor_monitor.detector.stream_checks`), cuts the stream into sliding windows,
runs the ROS-free pipeline of :mod:`rotor_monitor.dsp` on each, builds one
:class:`~rotor_monitor.detector.report.WindowReport` per window and publishes plain
data: the status (:mod:`rotor_monitor.detector.status`), the full spectrum and the whirl
summary.  Bad input never stops it: each fault kind is counted, logged once per episode
(:mod:`rotor_monitor.detector.faults`) and named in the status, and the analysis
restarts on the next good block; a gap resets the window instead of stitching across it.
"""

from __future__ import annotations

from dataclasses import replace
import math
import time
from typing import Any, Callable, Optional, Tuple

from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.friction import (friction_values, friction_view, FrictionSetup,
                                             FrictionTracker, mu_choice)
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.report import build_report, whirl_status, window_view
from rotor_monitor.detector.status import StatusBuilder
from rotor_monitor.detector.stream_checks import StreamChecker
from rotor_monitor.dsp import SlidingWindows, WindowAnalyzer
from rotor_monitor.dsp.regime import analytic_check
from rotor_monitor.interface.diagnostics import (DiagnosticsReport, fmt, level_name, OK,
                                                 Status, WARN)
from rotor_monitor.interface.probe_stream import (decode_block, decode_rotor_state,
                                                  StreamError)
from rotor_monitor.interface.spectrum import Spectrum
from rotor_monitor.params.spec import ConfigError
from rotor_monitor.viz import RerunLogger


class DetectorCore:
    """
    The detector without ROS: blocks in, statuses, spectra, whirl summaries out.

    Parameters
    ----------
    cfg : DetectorConfig
        Configuration.
    publish : callable
        ``publish(topic, payload)`` for 'diagnostics' (a
        :class:`~rotor_monitor.interface.diagnostics.DiagnosticsReport`), 'full_spectrum'
        (a :class:`~rotor_monitor.interface.spectrum.Spectrum`) and 'whirl' (a
        :class:`~rotor_monitor.interface.diagnostics.Status`); plain data, which
        :func:`rotor_monitor.interface.messages.to_message` turns into messages.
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
        self._runout_key: Optional[tuple] = None
        self.friction: Optional[FrictionTracker] = None   #: μ estimator (own thread)
        self._build(cfg, cfg.sample_rate_hz)

    # -- configuration -----------------------------------------------------------------
    def _build(self, cfg: DetectorConfig, rate_hz: float) -> None:
        self.machine = cfg.machine
        self.rate_hz = float(rate_hz)
        # A captured (or loaded) runout vector outlives rebuilds for a new rate or machine
        # model; only a change of its own settings starts it afresh.
        runout_key = (cfg.slow_roll_min_rpm, cfg.slow_roll_max_rpm, cfg.slow_roll_revolutions,
                      cfg.runout_harmonics, cfg.runout_file)
        if runout_key != self._runout_key:
            self.runout = cfg.runout_compensator()
            self._runout_key = runout_key
        self.analyzer = WindowAnalyzer(cfg.analyzer_config(rate_hz), runout=self.runout)
        self.windows = SlidingWindows(cfg.window, rate_hz,
                                      max_gap_factor=1.0 + cfg.max_gap_samples)
        self.checker = StreamChecker(rate_hz, cfg.max_gap_samples)
        self._build_friction(cfg)

    def _build_friction(self, cfg: DetectorConfig) -> None:
        # The tracker rebuilds its estimator only when the machine, scale or γ changed
        # (a new sample rate or window keeps the posterior: μ is the machine's).
        if not cfg.friction_estimation:
            if self.friction is not None:
                self.friction.close()
                self.friction = None
            return
        setup = FrictionSetup.of(cfg.model, cfg.scale, cfg.estimate_gamma)
        if self.friction is None:
            self.friction = FrictionTracker(setup, cfg.mu)
        else:
            self.friction.configure(setup, cfg.mu)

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
        # Integer-ns stamps and offsets: float epoch seconds cannot resolve the sample step
        # of a fast stream (about 0.2 µs near 1.75e9 s).
        for w in self.windows.push_block(blk.stamp_ns, blk.t_offset, blk.x, blk.y, blk.phase):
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
            res = self.analyzer.analyze_window(w)
        except Exception as exc:  # noqa: B902 - a monitor reports a bad window, not dies
            # ValueError is the analyzer's documented refusal of invalid data; anything
            # else is a bug in the analysis, reported the same way with its type.
            self.analysis_s += time.process_time() - c0
            text = str(exc) if isinstance(exc, ValueError) else f'{type(exc).__name__}: {exc}'
            self._fault('analysis_error', text, now)
            self.status.reset()
            return
        self.analysis_s += time.process_time() - c0
        res, mu_used, source = self._model_check(res)
        report = build_report(res, self.machine, w.t)
        report.mu_used, report.mu_source = mu_used, source
        self.status.update(report)
        if self.cfg.publish_spectrum and self.wants('full_spectrum'):
            self.publish('full_spectrum', Spectrum(report.window_stamp_ns, report.freqs_hz,
                                                   report.amp_m))
        if self.cfg.publish_whirl and self.wants('whirl'):
            self.publish('whirl', whirl_status(report, f'{self.node_name}: whirl',
                                               self.cfg.machine_name))
        if self.rerun.enabled:
            level, why = self.status.regime_level()
            view = window_view(report, level_name(level), self._logged_kin_until,
                               self.cfg.rerun_orbit_points, why, self.cfg.probe_angles_rad)
            self._logged_kin_until = report.stamp_s
            if self.friction is not None:
                view.friction = friction_view(self.friction.latest, self.cfg.mu, self.cfg.scale)
            self.rerun.log_window(view)

    def _model_check(self, res: Any) -> Tuple[Any, float, str]:
        """Queue the window for the μ estimator; redo the model check with the chosen μ."""
        typed = self.cfg.mu
        if self.friction is None:
            return res, typed, 'typed'
        self.friction.submit_window(res)
        est = self.friction.latest.estimate
        mu, source = mu_choice(typed, est)
        model = self.cfg.model
        if source == 'estimate':
            model = replace(model, mu=mu, gamma=est.gamma if self.cfg.estimate_gamma
                            else model.gamma)
            chk = analytic_check(model, res.kinematics.omega_mean, res.regime.regime)
            res = replace(res, analytic=chk)
        note = f'mu {mu:.3f} ({source}): {res.analytic.note}'
        return replace(res, analytic=replace(res.analytic, note=note)), mu, source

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
        warnings = []
        if self.friction is not None:
            values, warning = friction_values(self.friction.latest)
            extra.extend(values)
            if warning:
                warnings.append(warning)
        return self.status.status(now, self.last_block, self.faults.active(now), extra,
                                  warnings)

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
        self.publish('diagnostics', DiagnosticsReport(self.stamp_clock(), [st]))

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
        """Stop the friction estimator; flush and close the Rerun recording."""
        if self.friction is not None:
            self.friction.close()
            self.friction = None
        self.rerun.close()
