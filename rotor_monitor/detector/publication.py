"""
When the detector's status goes out, what it says, and the lines its changes log.

:class:`StatusPublisher` composes the status of the machine now (the
:class:`~rotor_monitor.detector.status.StatusBuilder`'s verdict with the stream's
key/values, the μ estimate and the viewer's reachability), publishes it on a grid of
``diagnostics_period_s`` and at once on a change of level or regime, and logs each
change once (a log line and a Rerun event).  It also watches the viewer of Rerun mode
'connect'.
"""

from __future__ import annotations

import math
from typing import Any, Callable, List, Optional, Tuple

from rotor_monitor.detector.faults import FaultTracker
from rotor_monitor.detector.friction import friction_values, FrictionTracker
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.detector.status import StatusBuilder
from rotor_monitor.interface.diagnostics import DiagnosticsReport, level_name, OK, Status, WARN

#: Interval [s] of the repeated warning while the viewer of mode 'connect' is unreachable.
VIEWER_WARN_PERIOD_S = 30.0


class StatusPublisher:
    """
    The detector's published status: composition, schedule, change log.

    Parameters
    ----------
    cfg : DetectorConfig
        Configuration (replace :attr:`cfg` on a reconfiguration).
    status : StatusBuilder
        The machine's verdict.
    faults : FaultTracker
        The input faults.
    rerun : RerunLogger
        Where the status series and its events are recorded.
    publish, log : callable
        As for :class:`~rotor_monitor.detector.core.DetectorCore`.
    stamp_clock : callable
        Current time [ns] for the /diagnostics header.
    values : callable
        ``values()``: the stream's key/values (counters, rate, speed), in order.
    friction : callable
        ``friction()``: the μ estimator in force, or None.
    now : float
        Monotonic time now [s] (the viewer warning's throttle starts there).

    """

    def __init__(self, cfg: DetectorConfig, status: StatusBuilder, faults: FaultTracker,
                 rerun: Any, publish: Callable[[str, Any], None],
                 log: Callable[[int, str], None], stamp_clock: Callable[[], int],
                 values: Callable[[], List[Tuple[str, str]]],
                 friction: Callable[[], Optional[FrictionTracker]], now: float) -> None:
        """Start with nothing published; the next check publishes."""
        self.cfg = cfg
        self.status = status
        self.faults = faults
        self.rerun = rerun
        self.publish = publish
        self.log = log
        self.stamp_clock = stamp_clock
        self.values = values
        self.friction = friction
        #: Monotonic time the compilation of the analysis code started, while it runs;
        #: None once the detector listens.
        self.starting_since: Optional[float] = None
        self._published_level: Optional[int] = None
        self._published_verdict: Optional[Tuple[str, bool]] = None  # (regime, dry whip)
        self._next_publish = -math.inf   # when the period makes the next status due
        # The node logs the start-up warning; the tick repeats it while it holds.
        self._viewer_problem = rerun.viewer_problem()
        self._viewer_warned = now

    def current(self, now: float, last_block: Optional[float]) -> Status:
        """Return the machine's status at ``now`` (last good block at ``last_block``)."""
        extra = self.values()
        if self.starting_since is not None:
            return self.status.starting(now - self.starting_since, extra)
        if self.cfg.rerun_mode == 'connect':
            extra.append(('rerun_viewer', self._viewer_problem or 'reachable'))
        friction = self.friction()
        if friction is not None:
            extra.extend(friction_values(friction.latest))
        return self.status.status(now, last_block, self.faults.active(now), extra,
                                  self._warnings())

    def _warnings(self) -> List[str]:
        """Status clauses at WARN besides faults: a mirrored probe layout, a typed μ."""
        out = []
        layout = self.status.layout_warning
        if layout is not None:
            out.append(layout)
        friction = self.friction()
        chk = friction.latest.check if friction is not None else None
        if chk is not None and chk.flagged:
            out.append(chk.text)
        return out

    def maybe_publish(self, now: float, last_block: Optional[float], last_stamp_s: float,
                      force: bool = False) -> None:
        """
        Publish the status if it is due, its level or regime changed, or ``force``.

        Parameters
        ----------
        now : float
            Monotonic time now [s].
        last_block : float or None
            Monotonic time of the last good block [s].
        last_stamp_s : float
            Stamp of the last sample received [s] (the time of the Rerun entries).
        force : bool
            Publish regardless.

        """
        last = self.status.last
        # The verdict: the regime, and whether a pure rolling has lasted into a dry whip.
        verdict = (last.regime.value if last is not None else '', self.status.dry_whip)
        changed = verdict != self._published_verdict
        period = self.cfg.diagnostics_period_s
        due = now >= self._next_publish
        if not (force or changed or due):
            # Cheap check first: only a change of the level forces a publication (while
            # stale or starting the level stays; the period applies).
            if self.starting_since is not None or self._published_level == self.status.level(
                    now, last_block, self.faults.active(now), self._warnings()):
                return
        st = self.current(now, last_block)
        # On a grid of the period, so that a timer tick a little early costs no period;
        # a publication out of turn (a change) starts the grid afresh.
        on_grid = due and now - self._next_publish < period
        self._next_publish = (self._next_publish if on_grid else now) + period
        if st.level != self._published_level and self._published_level is not None:
            self.log(st.level if st.level != OK else OK,
                     f'status {level_name(self._published_level)} -> '
                     f'{level_name(st.level)}: {st.message}')
        # The published status is the recording's level series: with input faults and
        # STALE; its level changes are the events (one line each), so a change of the
        # verdict at the same level (e.g. intermittent rub → dry whip while an orbit over
        # Danger holds ERROR) is the only other line, in the log and in the recording.
        if last_block is not None:  # before the first block there is no stamp to log at
            self.rerun.log_status(last_stamp_s, level_name(st.level), st.message,
                                  last.speed_rpm if last is not None else math.nan)
        if verdict != self._published_verdict and last is not None and \
                st.level == self._published_level:
            self.log(st.level, f'status {level_name(st.level)}: {st.message}')
            self.rerun.log_event(last.stamp_s, f'{level_name(st.level)}: {st.message}',
                                 level_name(st.level))
        self._published_level = st.level
        self._published_verdict = verdict
        self.publish('diagnostics', DiagnosticsReport(self.stamp_clock(), [st]))

    def watch_viewer(self, now: float) -> None:
        """Log that the viewer of mode 'connect' is unreachable: on change, then every 30 s."""
        problem = self.rerun.viewer_problem()
        if problem is not None and (problem != self._viewer_problem
                                    or now - self._viewer_warned >= VIEWER_WARN_PERIOD_S):
            self.log(WARN, f'Rerun: {problem}')
            self._viewer_warned = now
        elif problem is None and self._viewer_problem is not None:
            self.log(OK, f'Rerun: the viewer at {self.cfg.rerun_address} listens; streaming')
        self._viewer_problem = problem
