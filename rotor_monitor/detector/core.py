"""
The detector without ROS: probe messages in, statuses, spectra and whirl summaries out.

:class:`DetectorCore` decodes each probe block (:mod:`rotor_monitor.interface.probe_stream`,
which reads the message by field name), checks its time base
(:mod:`rotor_monitor.detector.stream_checks`), cuts the stream into sliding windows and
hands each to the :class:`~rotor_monitor.detector.pipeline.WindowPipeline` (the ROS-free
pipeline of :mod:`rotor_monitor.dsp`, one
:class:`~rotor_monitor.detector.report.WindowReport` per window); it publishes plain
data: the status (:mod:`rotor_monitor.detector.status`, published by
:mod:`rotor_monitor.detector.publication`), the full spectrum and the whirl summary.
Bad input never stops it: each fault kind is counted, logged once per episode
(:mod:`rotor_monitor.detector.faults`) and named in the status, and the analysis
restarts on the next good block; a gap resets the window instead of stitching across it.
"""

from __future__ import annotations

import time
from typing import Any, Callable, Mapping, Optional, Sequence

from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.intake import StreamIntake
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.pipeline import warm_up_blocks, WindowPipeline
from rotor_monitor.detector.publication import StatusPublisher, VIEWER_WARN_PERIOD_S
from rotor_monitor.detector.report import whirl_status
from rotor_monitor.detector.status import StatusBuilder
from rotor_monitor.detector.stream_checks import RangeCheck
from rotor_monitor.dsp import SlidingWindows
from rotor_monitor.interface.diagnostics import level_name, Status
from rotor_monitor.interface.probe_stream import ProbeBlock
from rotor_monitor.interface.spectrum import Spectrum
from rotor_monitor.params.spec import ConfigError
from rotor_monitor.viz import RerunLogger

# Moved to the modules of their concepts; importable from here as before.
__all__ = ['DetectorCore', 'RERUN_MODE_PARAM', 'VIEWER_WARN_PERIOD_S', 'warm_up_blocks']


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
    publishers : callable, optional
        ``publishers()``: the names of the nodes publishing ``probes`` (the ROS graph);
        more than one is the fault 'multiple_publishers'.  Default: unknown (no check).

    """

    def __init__(self, cfg: DetectorConfig, publish: Callable[[str, Any], None],
                 log: Callable[[int, str], None], node_name: str = 'detector',
                 rerun: Optional[RerunLogger] = None,
                 clock: Callable[[], float] = time.monotonic,
                 wants: Optional[Callable[[str], bool]] = None,
                 stamp_clock: Optional[Callable[[], int]] = None,
                 publishers: Optional[Callable[[], Sequence[str]]] = None) -> None:
        """Build the analysis pipeline, the status and the Rerun logger."""
        self.publish = publish
        self.wants = wants or (lambda topic: True)
        self.stamp_clock = stamp_clock or (lambda: int(round(self.last_stamp_s * 1e9)))
        self.log = log
        self.node_name = node_name
        self.clock = clock
        self.publishers = publishers
        if rerun is None:
            try:
                rerun = cfg.rerun_logger()
            except Exception as exc:  # noqa: B902 - the SDK raises many kinds; name the cause
                # The parameter the mode reads is the one to fix (a path that cannot be
                # written, an address that cannot be parsed).
                name = RERUN_MODE_PARAM.get(cfg.rerun_mode, 'rerun_mode')
                raise ConfigError(name, f'cannot start Rerun in mode {cfg.rerun_mode!r}: '
                                        f'{exc}') from exc
        self.rerun = rerun
        self.cfg = cfg
        self.faults = FaultTracker(cfg.fault_hold_s, cfg.log_throttle_s)
        self.status = StatusBuilder(cfg.machine_name, f'{node_name}: {cfg.machine_name}',
                                    cfg.dry_whip_windows, cfg.stale_timeout_s,
                                    (cfg.orbit_alert_ratio, cfg.orbit_danger_ratio))
        self.intake = StreamIntake(self.faults, log, rerun, cfg.sample_rate_hz,
                                   cfg.max_gap_samples)
        self.pipeline = WindowPipeline(cfg)
        self._build_windows(cfg, cfg.sample_rate_hz)
        self.publication = StatusPublisher(cfg, self.status, self.faults, rerun, publish, log,
                                           self.stamp_clock, self.intake.values,
                                           lambda: self.pipeline.friction, clock())

    # -- the parts' state, as attributes of the detector ---------------------------------
    blocks = property(lambda self: self.intake.blocks, doc='Good blocks accepted.')
    dropped = property(lambda self: self.intake.dropped, doc='Blocks refused or dropped.')
    lost = property(lambda self: self.intake.lost, doc='Blocks sent but never received.')
    resets = property(lambda self: self.intake.resets, doc='Window restarts after a fault.')
    last_block = property(lambda self: self.intake.last_block,
                          doc='Monotonic time of the last good block [s], or None.')
    last_stamp_s = property(lambda self: self.intake.last_stamp_s,
                            doc='Stamp of the last sample received [s].')
    checker = property(lambda self: self.intake.checker, doc="The stream's time-base check.")

    analyzer = property(lambda self: self.pipeline.analyzer, doc='The window analyzer.')
    friction = property(lambda self: self.pipeline.friction,
                        doc='The μ estimator (own thread), or None when it is off.')
    machine = property(lambda self: self.pipeline.machine, doc='The machine description.')
    analysis_s = property(lambda self: self.pipeline.analysis_s,
                          doc='CPU time spent in the DSP pipeline [s].')

    @property
    def starting_since(self) -> Optional[float]:
        """
        Monotonic time the compilation of the analysis code started, while it runs.

        The node sets it around :meth:`warm_up`; None once the detector listens.
        """
        return self.publication.starting_since

    @starting_since.setter
    def starting_since(self, value: Optional[float]) -> None:
        self.publication.starting_since = value

    # -- configuration -----------------------------------------------------------------
    def _build_windows(self, cfg: DetectorConfig, rate_hz: float) -> None:
        self.windows = SlidingWindows(cfg.window, rate_hz,
                                      max_gap_factor=1.0 + cfg.max_gap_samples)
        self.range_check = RangeCheck(cfg.probe_linear_range_m)

    def _build(self, cfg: DetectorConfig, rate_hz: float) -> None:
        self.pipeline.build(cfg, rate_hz)
        self._build_windows(cfg, rate_hz)
        self.intake.rebuild(rate_hz, cfg.max_gap_samples)

    def reconfigure(self, cfg: DetectorConfig) -> None:
        """
        Apply a new configuration (run-time parameter change); the window restarts.

        The verdict stays until the first window analysed with the new configuration: new
        settings are no evidence that the machine's state changed.

        Parameters
        ----------
        cfg : DetectorConfig
            Validated configuration; start-up-only fields must equal the current ones.

        """
        self.cfg = self.publication.cfg = cfg
        self.faults.hold_s, self.faults.log_throttle_s = cfg.fault_hold_s, cfg.log_throttle_s
        self.status.dry_whip_windows = cfg.dry_whip_windows
        self.status.stale_timeout_s = cfg.stale_timeout_s
        self._build(cfg, cfg.sample_rate_hz)
        self.status.hold('the parameter change')

    # -- input ---------------------------------------------------------------------------
    def _fault(self, kind: str, detail: str, now: float) -> None:
        self.intake.fault(kind, detail, now)

    def _restart(self) -> None:
        # The verdict stays until the next window (status.hold): no window spans a hole,
        # but a hole in the data is no evidence that the machine's state changed.
        self.windows.reset()
        self.status.hold()

    def on_probes(self, msg: Any, info: Optional[Mapping[str, Any]] = None) -> int:
        """
        Take one probe-stream message.

        Parameters
        ----------
        msg : sensor_msgs.msg.PointCloud2
            The message (anything else is reported as malformed).
        info : mapping, optional
            rclpy's message info; its ``publication_sequence_number`` (per publisher)
            counts the blocks lost on the way exactly.  Without it they are estimated
            from stamp gaps.

        Returns
        -------
        int
            Number of windows analysed from it.

        """
        now = self.clock()
        blk, exact_loss = self.intake.decode(msg, info, self.cfg.max_block_size, now)
        if blk is None:
            self._maybe_publish(now)
            return 0
        return self.take_block(blk, now, exact_loss=exact_loss)

    def take_block(self, blk: ProbeBlock, now: float, exact_loss: bool = False) -> int:
        """
        Take one decoded probe block: check its time base, then analyse what it completes.

        Parameters
        ----------
        blk : ProbeBlock
            The block.
        now : float
            Monotonic time it arrived [s].
        exact_loss : bool
            Whether lost blocks are counted from sequence numbers (else from stamp gaps).

        Returns
        -------
        int
            Number of windows analysed from it.

        """
        admission = self.intake.admit(blk, now, exact_loss)
        if not admission.accept:
            if admission.restarts:
                self._restart()
            self._maybe_publish(now)
            return 0
        if admission.new_rate_hz is not None:
            self._rebuild_rate(admission.new_rate_hz, now)
        if admission.restarts:
            self._restart()
        self.intake.take(blk)
        self.rerun.log_block(blk.t, blk.x, blk.y, blk.phase)
        n = 0
        clipped = self.range_check.check(blk)
        if clipped is not None:  # no window holds a clipped sample: none classifies them
            self._fault(clipped.kind, clipped.detail, now)
            self._restart()
        else:
            # Integer-ns stamps and offsets: float epoch seconds cannot resolve the sample
            # step of a fast stream (about 0.2 µs near 1.75e9 s).
            for w in self.windows.push_block(blk.stamp_ns, blk.t_offset, blk.x, blk.y,
                                             blk.phase):
                self._analyse(w, now)
                n += 1
        # The block's time is when it was taken in: a long analysis (or a first compile)
        # holds the executor, while the blocks behind it wait in the queue, not missing.
        self.intake.last_block = self.clock()
        self._maybe_publish(self.last_block)
        return n

    def _rebuild_rate(self, rate_hz: float, now: float) -> None:
        try:
            cfg = self.cfg.replace(sample_rate_hz=rate_hz)
            self._build(cfg, rate_hz)
        except (ValueError, ConfigError) as exc:
            self._fault('analysis_error', f'cannot analyse at {rate_hz:g} Hz: {exc}', now)

    def on_rotor_state(self, msg: Any) -> None:
        """Take one ``rotor_state`` message (speed for the status; faults reported)."""
        self.intake.on_rotor_state(msg, self.clock())

    # -- analysis ------------------------------------------------------------------------
    def _analyse(self, w: Any, now: float) -> None:
        try:
            report = self.pipeline.analyse(w)
        except Exception as exc:  # noqa: B902 - a monitor reports a bad window, not dies
            # ValueError is the analyzer's documented refusal of invalid data; anything
            # else is a bug in the analysis, reported the same way with its type.
            text = str(exc) if isinstance(exc, ValueError) else f'{type(exc).__name__}: {exc}'
            self._fault('analysis_error', text, now)
            self.status.hold()
            return
        self.status.update(report)
        if self.cfg.publish_spectrum and self.wants('full_spectrum'):
            self.publish('full_spectrum', Spectrum(report.window_stamp_ns, report.freqs_hz,
                                                   report.amp_m))
        if self.cfg.publish_whirl and self.wants('whirl'):
            self.publish('whirl', whirl_status(report, f'{self.node_name}: whirl',
                                               self.cfg.machine_name))
        if self.rerun.enabled:
            level, why = self.status.regime_level()
            self.rerun.log_window(self.pipeline.view(report, level_name(level), why))

    # -- status --------------------------------------------------------------------------
    def current_status(self, now: Optional[float] = None) -> Status:
        """Return the machine's status now."""
        return self.publication.current(self.clock() if now is None else now,
                                        self.last_block)

    def _maybe_publish(self, now: float, force: bool = False) -> None:
        self.publication.maybe_publish(now, self.last_block, self.last_stamp_s, force)

    def tick(self) -> None:
        """Timer: check the publishers, detect a stale stream, publish the status."""
        now = self.clock()
        if self.publishers is not None:
            self.intake.watch_publishers(tuple(self.publishers()), now)
        if self.intake.check_stale(now, self.cfg.stale_timeout_s):
            self.status.reset()
            self.windows.reset()
        self.publication.watch_viewer(now)
        self._maybe_publish(now)

    def warm_up(self) -> None:
        """
        Compile, or load from numba's cache, the analysis code before the stream comes.

        A throwaway core of the same configuration (Rerun off, outputs dropped) takes a
        synthetic stream through the same path as the real one (checks, windows, DSP,
        report, status): :func:`warm_up_blocks`, a stick–slip rub in full contact, then a
        synchronous orbit without contact; then the Rerun logger's kernels, if it logs.
        Nothing of this core's state changes, so the node may run it in a thread while
        its executor publishes the starting status.
        """
        # Without the friction estimator: its columns are computed in its own thread
        # when needed, and a throwaway one would only start (and leave) threads.
        cfg = self.cfg.replace(rerun_mode='off', friction_estimation=False)
        core = DetectorCore(cfg, lambda topic, payload: None, lambda level, text: None,
                            rerun=RerunLogger('off'), clock=self.clock,
                            wants=lambda topic: False)
        try:
            for blk in warm_up_blocks(cfg):
                core.take_block(blk, self.clock())
        finally:
            core.close()
        self.rerun.warm_up()

    def started(self) -> None:
        """End the starting phase (the node listens now): publish the status at once."""
        self.starting_since = None
        self._maybe_publish(self.clock(), force=True)

    def close(self) -> None:
        """Stop the friction estimator; flush and close the Rerun recording."""
        self.pipeline.close()
        self.rerun.close()


#: The parameter a Rerun mode reads, named when the logger cannot start in that mode.
RERUN_MODE_PARAM = {'save': 'rerun_path', 'connect': 'rerun_address',
                    'serve': 'rerun_web_port'}
