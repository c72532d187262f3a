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
from typing import Any, Callable, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.friction import (friction_values, friction_view, FrictionSetup,
                                             FrictionTracker, mu_choice)
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.report import build_report, whirl_status, window_view
from rotor_monitor.detector.status import StatusBuilder
from rotor_monitor.detector.stream_checks import RangeCheck, StreamChecker
from rotor_monitor.dsp import SlidingWindows, WindowAnalyzer
from rotor_monitor.dsp.regime import analytic_check
from rotor_monitor.dsp.synthetic import rubbing_orbit
from rotor_monitor.interface.diagnostics import (DiagnosticsReport, fmt, level_name, OK,
                                                 Status, WARN)
from rotor_monitor.interface.probe_stream import (decode_block, decode_rotor_state, FRAME_ID,
                                                  ProbeBlock, StreamError)
from rotor_monitor.interface.spectrum import Spectrum
from rotor_monitor.params.spec import ConfigError
from rotor_monitor.viz import RerunLogger


#: Interval [s] of the repeated warning while the viewer of mode 'connect' is unreachable.
VIEWER_WARN_PERIOD_S = 30.0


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
        self.blocks = 0            #: good blocks accepted
        self.dropped = 0           #: blocks refused or dropped
        self.lost = 0              #: blocks sent but never received (sequence or stamp gap)
        self.resets = 0            #: window restarts after a fault
        #: Monotonic time the compilation of the analysis code started, while it runs
        #: (the node sets it around :meth:`warm_up`); None once the detector listens.
        self.starting_since: Optional[float] = None
        self.probe_publishers: Tuple[str, ...] = ()   # from the graph, at each tick
        self._last_sequence: Optional[int] = None
        self.analysis_s = 0.0      #: CPU time spent in the DSP pipeline [s]
        self.last_block: Optional[float] = None   # monotonic time of the last good block
        self.last_stamp_s: float = 0.0
        self.rotor_state_rpm = math.nan
        self._stale = True
        self._published_level: Optional[int] = None
        self._published_regime: Optional[str] = None
        self._next_publish = -math.inf   # when the period makes the next status due
        self._logged_kin_until = -math.inf
        self._runout_key: Optional[tuple] = None
        # The node logs the start-up warning; the tick repeats it while it holds.
        self._viewer_problem = self.rerun.viewer_problem()
        self._viewer_warned = self.clock()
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
        self.range_check = RangeCheck(cfg.probe_linear_range_m)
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
        # The verdict stays until the next window (status.hold): no window spans a hole,
        # but a hole in the data is no evidence that the machine's state changed.
        self.windows.reset()
        self.status.hold()
        self.resets += 1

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
        sequence = None if info is None else info.get('publication_sequence_number')
        if sequence is not None:
            self._count_lost(int(sequence))
        try:
            blk = decode_block(msg, max_block_size=self.cfg.max_block_size,
                               expected_frame_id=FRAME_ID)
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
        return self.take_block(blk, now, exact_loss=sequence is not None)

    def _count_lost(self, sequence: int) -> None:
        # A publisher numbers its messages 1, 2, ...: a jump forward is messages lost on
        # the way (in DDS or in the full subscription queue), whatever the stamps say; a
        # step back is a restarted publisher. Two publishers interleave their numbers, so
        # nothing is counted then, and the count starts afresh after them.
        if len(self.probe_publishers) > 1:
            self._last_sequence = None
            return
        last, self._last_sequence = self._last_sequence, sequence
        if last is not None and sequence > last + 1:
            self.lost += sequence - last - 1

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
        if self._stale:
            # First block after start-up or a stale stream: resynchronise, no gap fault.
            if self.last_block is not None:
                self.log(OK, 'probe stream resumed; resynchronised')
                self.rerun.log_event(blk.stamp_ns * 1e-9, 'probe stream resumed', 'OK')
            self.checker.reset()
            self._restart()
            self._stale = False
        elif len(self.probe_publishers) > 1 and not self.checker.continues(blk):
            # Two drivers interleave two streams: analyse the one already followed.
            self.dropped += 1
            self._fault('multiple_publishers', f'{self._publishers_text()}; a block that '
                        'does not continue the analysed stream was dropped', now)
            self._maybe_publish(now)
            return 0
        fault = self.checker.check(blk)
        if fault is not None:
            self._fault(fault.kind, fault.detail, now)
            if fault.drop:
                self.dropped += 1
                self._maybe_publish(now)
                return 0
            if fault.new_rate_hz is not None:
                self._rebuild_rate(fault.new_rate_hz, now)
            if not exact_loss:
                self.lost += int(round(fault.missing_blocks))
            self._restart()
        self.blocks += 1
        self.last_stamp_s = float(blk.t[-1])
        self.rerun.log_block(blk.t, blk.x, blk.y, blk.phase)
        n = 0
        clipped = self.range_check.check(blk)
        if clipped is not None:  # no window holds a clipped sample: none classifies them
            self._fault(clipped.kind, clipped.detail, now)
            self._restart()
            ready: Any = ()
        else:
            # Integer-ns stamps and offsets: float epoch seconds cannot resolve the sample
            # step of a fast stream (about 0.2 µs near 1.75e9 s).
            ready = self.windows.push_block(blk.stamp_ns, blk.t_offset, blk.x, blk.y,
                                            blk.phase)
        for w in ready:
            self._analyse(w, now)
            n += 1
        # The block's time is when it was taken in: a long analysis (or a first compile)
        # holds the executor, while the blocks behind it wait in the queue, not missing.
        self.last_block = self.clock()
        self._maybe_publish(self.last_block)
        return n

    def _publishers_text(self) -> str:
        names = ', '.join(self.probe_publishers)
        return f'{len(self.probe_publishers)} publishers on probes ({names})'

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
            self.status.hold()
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
            ('blocks_lost', str(self.lost)),
            ('probe_publishers', str(len(self.probe_publishers))),
            ('window_restarts', str(self.resets)),
            ('input_faults', str(self.faults.total())),
            ('sample_rate_hz', fmt(self.rate_hz)),
            ('rotor_state_speed_rpm', fmt(self.rotor_state_rpm)),
        ]
        if self.starting_since is not None:
            return self.status.starting(now - self.starting_since, extra)
        if self.cfg.rerun_mode == 'connect':
            extra.append(('rerun_viewer', self._viewer_problem or 'reachable'))
        warnings: List[str] = []
        if self.friction is not None:
            values, warning = friction_values(self.friction.latest)
            extra.extend(values)
            if warning:
                warnings.append(warning)
        return self.status.status(now, self.last_block, self.faults.active(now), extra,
                                  warnings)

    def _warnings(self) -> List[str]:
        """Status clauses at WARN besides faults: a typed μ far outside the estimate."""
        if self.friction is None:
            return []
        chk = self.friction.latest.check
        return [chk.text] if chk is not None and chk.flagged else []

    def _maybe_publish(self, now: float, force: bool = False) -> None:
        last = self.status.last
        regime = last.regime.value if last is not None else ''
        changed = regime != self._published_regime
        period = self.cfg.diagnostics_period_s
        due = now >= self._next_publish
        if not (force or changed or due):
            # Cheap check first: only a change of the level forces a publication (while
            # stale or starting the level stays; the period applies).
            if self.starting_since is not None or self._published_level == self.status.level(
                    now, self.last_block, self.faults.active(now), self._warnings()):
                return
        st = self.current_status(now)
        # On a grid of the period, so that a timer tick a little early costs no period;
        # a publication out of turn (a change) starts the grid afresh.
        on_grid = due and now - self._next_publish < period
        self._next_publish = (self._next_publish if on_grid else now) + period
        if st.level != self._published_level and self._published_level is not None:
            self.log(st.level if st.level != OK else OK,
                     f'status {level_name(self._published_level)} -> '
                     f'{level_name(st.level)}: {st.message}')
        # The published status is the recording's level series: with input faults and
        # STALE; its level changes are the events (one line each), so a regime change
        # at the same level is the only other line.
        self.rerun.log_status(self.last_stamp_s, level_name(st.level), st.message,
                              last.speed_rpm if last is not None else math.nan)
        if regime != self._published_regime and last is not None and \
                st.level == self._published_level:
            self.rerun.log_event(last.stamp_s, f'{level_name(st.level)}: {st.message}',
                                 level_name(st.level))
        self._published_level = st.level
        self._published_regime = regime
        self.publish('diagnostics', DiagnosticsReport(self.stamp_clock(), [st]))

    def tick(self) -> None:
        """Timer: check the publishers, detect a stale stream, publish the status."""
        now = self.clock()
        if self.publishers is not None:
            self.probe_publishers = tuple(self.publishers())
            if len(self.probe_publishers) > 1 and not any(
                    f.kind == 'multiple_publishers' for f in self.faults.active(now)):
                # The graph alone (no block needed): once per hold time while it lasts.
                self._fault('multiple_publishers', self._publishers_text(), now)
        age = math.inf if self.last_block is None else now - self.last_block
        if age > self.cfg.stale_timeout_s and not self._stale:
            self._stale = True
            self.status.reset()
            self.windows.reset()
            msg = f'probe stream stale: no block for {age:.1f} s'
            self.log(WARN, msg)
            self.rerun.log_event(self.last_stamp_s, msg, 'STALE')
        self._watch_viewer(now)
        self._maybe_publish(now)

    def warm_up(self) -> None:
        """
        Compile, or load from numba's cache, the analysis code before the stream comes.

        A throwaway core of the same configuration (Rerun off, outputs dropped) takes a
        synthetic stream through the same path as the real one (checks, windows, DSP,
        report, status): :func:`warm_up_blocks`, a stick–slip rub in full contact, then a
        synchronous orbit without contact.  Nothing of this core's state changes, so the
        node may run it in a thread while its executor publishes the starting status.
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

    def started(self) -> None:
        """End the starting phase (the node listens now): publish the status at once."""
        self.starting_since = None
        self._maybe_publish(self.clock(), force=True)

    def _watch_viewer(self, now: float) -> None:
        """Log that the viewer of mode 'connect' is unreachable: on change, then every 30 s."""
        problem = self.rerun.viewer_problem()
        if problem is not None and (problem != self._viewer_problem
                                    or now - self._viewer_warned >= VIEWER_WARN_PERIOD_S):
            self.log(WARN, f'Rerun: {problem}')
            self._viewer_warned = now
        elif problem is None and self._viewer_problem is not None:
            self.log(OK, f'Rerun: the viewer at {self.cfg.rerun_address} listens; streaming')
        self._viewer_problem = problem

    def close(self) -> None:
        """Stop the friction estimator; flush and close the Rerun recording."""
        if self.friction is not None:
            self.friction.close()
            self.friction = None
        self.rerun.close()


#: The parameter a Rerun mode reads, named when the logger cannot start in that mode.
RERUN_MODE_PARAM = {'save': 'rerun_path', 'connect': 'rerun_address',
                    'serve': 'rerun_web_port'}


def warm_up_blocks(cfg: DetectorConfig) -> Iterator[ProbeBlock]:
    """
    Yield a synthetic probe stream for :meth:`DetectorCore.warm_up`: two windows each.

    First a stick–slip rub in full contact on the rolling radius (sticking on half of
    each relative turn: the folded sticking analysis), then a forward 1X circle inside
    the clearance (no contact), read by the configured probes at the configured rate,
    with a little noise.
    """
    fs, n = cfg.sample_rate_hz, cfg.window_length
    block = max(1, min(cfg.max_block_size, n))
    omega = 0.4
    radius = max(float(rolling_radius(omega, cfg.beta, cfg.r0, cfg.rd)), 1.05 * cfg.r0)

    def stick_slip(psi: np.ndarray) -> np.ndarray:
        q = np.mod(psi, 2.0 * math.pi)
        return np.where(q < math.pi, 0.5 * q ** 2 * (math.pi - q), 0.0)

    rub = rubbing_orbit(2 * n, fs, omega, radius, stick_slip, rd=cfg.rd, scale=cfg.scale)
    t = np.arange(4 * n) / fs
    w_rotor = omega * cfg.omega2
    z = np.concatenate([rub.x_m + 1j * rub.y_m,
                        0.5 * cfg.clearance_m * np.exp(1j * w_rotor * t[2 * n:])])
    z = z + 5e-3 * cfg.clearance_m * np.random.default_rng(0).standard_normal(t.size)
    px, py = cfg.probes.to_probes(z.real, z.imag)
    phase = np.concatenate([rub.phase, np.mod(w_rotor * t[2 * n:], 2.0 * math.pi)])
    for i0 in range(0, t.size - block + 1, block):
        sl = slice(i0, i0 + block)
        t_offset = t[sl] - t[i0]
        stamp_ns = int(round(t[i0] * 1e9))
        yield ProbeBlock(stamp_ns=stamp_ns, t_offset=t_offset, t=stamp_ns * 1e-9 + t_offset,
                         x=px[sl], y=py[sl], phase=phase[sl])
