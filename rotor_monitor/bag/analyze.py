"""
The detector's analysis of a recording: exactly the live node's, as fast as possible.

:class:`BagAnalysis` feeds the probe and rotor-state messages of a bag, in log-time
order, to the detector's ROS-free :class:`DetectorCore` (decode, stream checks, sliding
windows, DSP, status) -- the code the live node runs on each callback.  The core's clock
is the bag's log time (the receive time, which is what the live node's wall clock reads
at each callback), and its status timer is replayed on that clock at the node's period,
so fault holds, log throttling and staleness behave as they did live.  Faults are
therefore reported with the live node's kinds and texts: gaps, repeated or backward
stamps, two publishers interleaved on one topic (which the node sees as stamps going back
and forth), malformed messages; a message that does not even decode from its CDR bytes is
handed to the core as an undecodable message, which reports it as the node reports a
broken message (``malformed_type``).  Nothing stops the run.

Per analysed window it builds a :class:`~rotor_monitor.bag.report_row.WindowRow` (the
report's table) from the window view the core hands to its Rerun logger
(:class:`ReportTap` sits in front of the detector's :class:`RerunLogger`, which writes
the live blueprint's recording unless it is off).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from rotor_monitor.bag.commands import PROBES_TOPIC, ROTOR_STATE_TOPIC, TRUTH_TOPIC
from rotor_monitor.bag.project import (DetectorConfig, DetectorCore, level_name, Report,
                                       RerunLogger)
from rotor_monitor.bag.reader import BagMessage, qualified
from rotor_monitor.bag.report_row import friction_columns, phase_deg, probe_1x, WindowRow

#: The node whose analysis ``analyze`` replays (its name in status names and logs).
NODE_NAME = 'detector'

#: Longest wait [s] for the friction estimator's last windows and core columns at the
#: end (a column costs about 0.5 s; a run-up through many speed bins needs many).
FINAL_ESTIMATE_TIMEOUT_S = 300.0


class ReportTap:
    """
    The core's Rerun logger: takes a report row from each window view, forwards to Rerun.

    Parameters
    ----------
    row : callable
        ``row(view)``, called with each :class:`WindowView`.
    event : callable
        ``event(stamp, text, level)``, called with each event the core logs.
    rerun : RerunLogger or None
        The detector's logger to forward to (None: nothing is recorded).

    """

    def __init__(self, row: Callable[[Any], None], event: Callable[[float, str, str], None],
                 rerun: Optional[RerunLogger]) -> None:
        """Keep the callbacks."""
        self._row, self._event, self.rerun = row, event, rerun

    @property
    def enabled(self) -> bool:
        """Return True: the report needs every window's view."""
        return True

    def log_block(self, *args: Any) -> None:
        """Forward a block's traces."""
        if self.rerun is not None:
            self.rerun.log_block(*args)

    def log_window(self, view: Any) -> None:
        """Take the report row, then forward the view."""
        self._row(view)
        if self.rerun is not None:
            self.rerun.log_window(view)

    def log_event(self, stamp: float, text: str, level: str = 'WARN') -> None:
        """Keep and forward an event."""
        self._event(stamp, text, level)
        if self.rerun is not None:
            self.rerun.log_event(stamp, text, level)

    def log_status(self, *args: Any) -> None:
        """Forward a published status (the recorded status series)."""
        if self.rerun is not None:
            self.rerun.log_status(*args)

    def viewer_problem(self) -> Optional[str]:
        """Return why the viewer cannot be reached (None: a file needs no viewer)."""
        return None if self.rerun is None else self.rerun.viewer_problem()

    def close(self) -> None:
        """Close the recording."""
        if self.rerun is not None:
            self.rerun.close()


class Undecodable:
    """
    A message whose CDR bytes did not decode: every field access raises the error.

    The codec's first field access raises the decoding error (never an AttributeError,
    which would read as a message of another type), and the core reports it as it reports
    any message it cannot read: ``malformed_type: undecodable message: <error>``.
    """

    def __init__(self, error: Exception) -> None:
        """Keep the error."""
        self.__dict__['_error'] = error

    def __getattr__(self, name: str) -> Any:
        """Raise the decoding error."""
        error = self.__dict__['_error']
        raise error if not isinstance(error, AttributeError) else ValueError(repr(error))

    def __repr__(self) -> str:
        """Name the error."""
        return f'<undecodable message: {self.__dict__["_error"]!r}>'


@dataclass
class LogLine:
    """A line the node would log: bag time [s from the first message], level, text."""

    t_s: float
    level: str
    text: str


class BagAnalysis:
    """
    Feed a bag's messages to the detector core on the bag's clock.

    Parameters
    ----------
    cfg : DetectorConfig
        The detector's configuration (its ``rerun_*`` settings apply to ``rerun``).
    on_row : callable
        Called with each :class:`WindowRow`.
    rerun : RerunLogger, optional
        Where to record (None: no recording).
    on_log : callable, optional
        Called with each :class:`LogLine` as it is logged.
    topics : (str, str, str)
        Probe, rotor-state and ground-truth topics.

    """

    def __init__(self, cfg: DetectorConfig, on_row: Callable[[WindowRow], None],
                 rerun: Optional[RerunLogger] = None,
                 on_log: Optional[Callable[[LogLine], None]] = None,
                 topics: Sequence[str] = (PROBES_TOPIC, ROTOR_STATE_TOPIC, TRUTH_TOPIC)
                 ) -> None:
        """Build the core."""
        self.cfg = cfg
        self.topics = tuple(qualified(t) for t in topics)
        self.on_row = on_row
        self.on_log = on_log
        self.now = 0.0  # the core's clock: log time [s]
        self.t0_ns: Optional[int] = None  # first log time
        self.first_stamp_s: Optional[float] = None
        self.windows = 0
        self.messages = 0
        self.undecodable = 0
        self.log_lines: List[LogLine] = []
        self.events: List[Tuple[float, str, str]] = []
        self.truth: List[Report] = []
        self.detector: List[Report] = []  #: one report per window (the segments table)
        self.published = 0  #: /diagnostics messages the node would have published
        #: The friction estimate of all windows, set by :meth:`close` (None: friction
        #: estimation off, no estimate, or not done in FINAL_ESTIMATE_TIMEOUT_S).
        self.final_friction: Optional[Any] = None
        self.final_friction_missing = ''   #: why there is none although estimation is on
        self.tap = ReportTap(self._row, self._event, rerun)
        self.core = DetectorCore(cfg, self._publish, self._log, NODE_NAME, rerun=self.tap,
                                 clock=lambda: self.now, wants=lambda topic: False,
                                 stamp_clock=self._stamp_ns)
        self.tick_period = min(0.1, max(cfg.diagnostics_period_s, 0.01))  # the node's timer
        self._next_tick: Optional[float] = None
        self._angles = (math.radians(cfg.probe_x_angle_deg),
                        math.radians(cfg.probe_y_angle_deg))

    # -- the node's callbacks on the bag's clock --------------------------------------
    def feed(self, msg: BagMessage) -> None:
        """Take one message of the bag (messages of other topics are ignored)."""
        if self.t0_ns is None:
            self.t0_ns = msg.log_time_ns
        t = (msg.log_time_ns - self.t0_ns) * 1e-9
        self._run_timer(t)
        self.now = max(self.now, t)  # a recorder's clock is monotonic
        self.messages += 1
        probes, state, truth = self.topics
        topic = qualified(msg.topic)
        if topic == probes:
            if self.first_stamp_s is None and msg.value is not None:
                self.first_stamp_s = _stamp_s(msg.value)
            self.core.on_probes(self._value(msg))
        elif topic == state:
            self.core.on_rotor_state(self._value(msg))
        elif topic == truth and msg.value is not None:
            self._truth(msg.value)

    def _value(self, msg: BagMessage) -> Any:
        if msg.error is None:
            return msg.value
        self.undecodable += 1
        return Undecodable(msg.error)

    def _run_timer(self, t: float) -> None:
        # The node's steady-clock timer: tick() at its period up to this message.  Once the
        # stream is stale (or before the first block) later ticks only repeat the same
        # status, so a long pause is crossed with one more tick at its end.
        if self._next_tick is None:
            self._next_tick = t
        while self._next_tick <= t:
            self.now = self._next_tick
            self.core.tick()
            self._next_tick += self.tick_period
            last = self.core.last_block
            if last is None or self.now - last > self.cfg.stale_timeout_s + self.tick_period:
                self._next_tick = max(self._next_tick, t)

    def close(self) -> None:
        """
        Close the recording (complete afterwards), after the final friction estimate.

        The rows hold the estimate as the live node's /diagnostics showed it then, which
        lags the windows (the estimator runs in its own thread); the final one waits for
        every window and core column (``final_friction``).
        """
        tracker = self.core.friction
        try:
            if tracker is not None:
                if tracker.sync(FINAL_ESTIMATE_TIMEOUT_S):
                    self.final_friction = tracker.latest.estimate
                else:
                    self.final_friction_missing = (
                        f'the friction estimator had not taken every window after '
                        f'{FINAL_ESTIMATE_TIMEOUT_S:g} s; the summary has no final estimate')
        except KeyboardInterrupt:
            self.final_friction_missing = ('interrupted while waiting for the friction '
                                           'estimator; the summary has no final estimate')
        finally:
            self.core.close()

    def _stamp_ns(self) -> int:
        # The node stamps /diagnostics with its clock: here the log time.
        return (self.t0_ns or 0) + int(round(self.now * 1e9))

    # -- what the core reports --------------------------------------------------------
    def _publish(self, topic: str, msg: Any) -> None:
        # Only /diagnostics is built (wants() refuses the per-window topics).
        self.published += 1

    def _log(self, level: int, text: str) -> None:
        line = LogLine(self.now, level_name(level), text)
        self.log_lines.append(line)
        if self.on_log is not None:
            self.on_log(line)

    def _event(self, stamp: float, text: str, level: str) -> None:
        self.events.append((stamp, text, level))

    def _row(self, view: Any) -> None:
        core = self.core
        s = core.status.last
        st = core.current_status(self.now)
        fwd = complex(view.fwd_1x) if view.fwd_1x is not None else complex(math.nan)
        bwd = complex(view.bwd_1x) if view.bwd_1x is not None else complex(math.nan)
        xa, xp = probe_1x(fwd, bwd, self._angles[0])
        ya, yp = probe_1x(fwd, bwd, self._angles[1])
        self.windows += 1
        row = WindowRow(
            stamp_s=float(view.stamp), t_s=float(view.stamp) - self.first_stamp_s,
            speed_rpm=s.speed_rpm, regime=s.regime.value, regime_reason=s.reason,
            confidence=s.confidence, tau_rel=s.tau_rel, contact_fraction=s.contact_fraction,
            whirl_frequency_hz=s.whirl_hz, whirl_direction=s.whirl_direction,
            backward_forward_ratio=s.backward_forward_ratio, backward_line_hz=s.backward_hz,
            forward_1x_m=abs(fwd), forward_1x_phase_deg=phase_deg(fwd),
            backward_1x_m=abs(bwd), backward_1x_phase_deg=phase_deg(bwd.conjugate()),
            probe_x_1x_m=xa, probe_x_1x_phase_deg=xp, probe_y_1x_m=ya,
            probe_y_1x_phase_deg=yp, omega_over_omega_c=s.omega_ratio,
            mu_used=s.mu_used, mu_source=s.mu_source,
            **friction_columns(None if core.friction is None else core.friction.latest,
                               self.cfg.scale),
            level=level_name(st.level), status=st.message)
        self.detector.append(Report(row.t_s, row.regime, row.speed_rpm, row.tau_rel))
        self.on_row(row)

    def _truth(self, status: Any) -> None:
        values = {kv.key: kv.value for kv in status.values}
        try:
            stamp_s = int(values['stamp_ns']) * 1e-9
        except (KeyError, ValueError):
            return
        base = self.first_stamp_s if self.first_stamp_s is not None else stamp_s
        self.truth.append(Report(stamp_s - base,
                                 values.get('regime', ''), _float(values.get('speed_rpm')),
                                 _float(values.get('stick_fraction'))))

    def faults(self) -> Dict[str, Dict[str, Any]]:
        """Every fault kind reported: occurrences, level and the last detail."""
        return {kind: {'count': r.count, 'level': level_name(r.level), 'detail': r.detail}
                for kind, r in sorted(self.core.faults.records.items())}


def _stamp_s(msg: Any) -> Optional[float]:
    try:
        return int(msg.header.stamp.sec) + int(msg.header.stamp.nanosec) * 1e-9
    except (AttributeError, TypeError, ValueError):
        return None


def _float(text: Optional[str]) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan
