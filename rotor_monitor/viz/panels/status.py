"""
Alarms: the status level, the regime and the event log, one line per event.

Entities: ``status/level/*`` (the level series), ``regime/state``, ``events``.

The level is plotted as one point series per level (0 OK, 1 WARN, 2 ERROR, 3 STALE) with
fixed colours, so the legend reads as the alarm scale.  A level change is one event line,
``OLD -> NEW: reason``; when the detector reports the same change itself (an event at the
same stamp right after the window), the two are merged into that one line.
"""

from __future__ import annotations

from typing import Any, Optional, Tuple

from rotor_monitor.viz import sdk, style
from rotor_monitor.viz.columns import ColumnQueue, StampTimeline
from rotor_monitor.viz.view import WindowView


def level_value(level: str) -> int:
    """Return the plotted value of a level name (unknown names plot as STALE)."""
    return style.LEVELS.index(level) if level in style.LEVELS else len(style.LEVELS) - 1


class StatusPanel:
    """Status level, regime state and events."""

    def __init__(self) -> None:
        """Start before the first window."""
        self.level: Optional[str] = None
        self._regime: Optional[str] = None
        self._pending: Optional[Tuple[float, str, str, str]] = None  # stamp, old, new, why
        self._external = False

    def reset(self) -> None:
        """Log the regime state again with the next window (a new file starts)."""
        self._regime = None

    def log_static(self, rec: Any) -> None:
        """Series styles of the levels; fixed colours of the regime states (0.46)."""
        rr = sdk.rr()
        for i, name in enumerate(style.LEVELS):
            rec.log(f'status/level/{name}', rr.SeriesPoints(
                colors=[style.LEVEL_COLOURS[name]], names=[f'{i} {name}'],
                marker_sizes=[4.0]), static=True)
        if sdk.has_state_timeline():
            conf = sdk.state_configuration(
                [label for _, label, _ in style.REGIMES],
                [label for _, label, _ in style.REGIMES],
                [colour for _, _, colour in style.REGIMES])
            if conf is not None:
                rec.log('regime/state', conf, static=True)

    # -- per window ---------------------------------------------------------------------
    def window(self, rec: Any, timeline: StampTimeline, queue: ColumnQueue,
               view: WindowView, rpm: float) -> None:
        """Take one window: level point, level change, regime change."""
        self.flush_pending(rec, timeline)
        if not self._external:
            self._level_point(queue, view.stamp, view.level, rpm)
            if view.level != self.level:
                old = self.level or 'START'
                self._pending = (view.stamp, old, view.level, view.reason or view.regime)
                self.level = view.level
        if view.regime != self._regime:
            self._regime = view.regime
            timeline.set_time(rec, view.stamp)
            self._log_regime(rec, view.regime)

    def _level_point(self, queue: ColumnQueue, stamp: float, level: str, rpm: float) -> None:
        name = level if level in style.LEVELS else 'STALE'
        queue.point(f'status/level/{name}', float(stamp), (float(level_value(name)),), rpm)

    def _log_regime(self, rec: Any, regime: str) -> None:
        rr = sdk.rr()
        label = style.REGIME_LABELS.get(regime, regime)
        if sdk.has_state_timeline():
            rec.log('regime/state', rr.StateChange(state=label))
        else:
            rec.log('regime/state', rr.TextLog(label, level='INFO',
                                               color=style.REGIME_COLOURS.get(
                                                   regime, style.GRID)))

    # -- events ---------------------------------------------------------------------------
    def status(self, rec: Any, timeline: StampTimeline, queue: ColumnQueue, stamp: float,
               level: str, message: str, rpm: float) -> None:
        """
        Record the level the detector published (with faults and staleness: the truth).

        From the first call on, the window's own level is no longer plotted.
        """
        self._external = True
        self._pending = None
        self._level_point(queue, stamp, level, rpm)
        if level != self.level:
            old = self.level or 'START'
            self.level = level
            self._write(rec, timeline, stamp, f'{old} -> {level}: {message}', level)

    def event(self, rec: Any, timeline: StampTimeline, queue: ColumnQueue, stamp: float,
              text: str, level: str) -> None:
        """Log an event; merge it with a pending level change of the same stamp."""
        p = self._pending
        if p is not None and abs(p[0] - stamp) < 1e-9:
            self._pending = None
            why = text[len(level) + 2:] if text.startswith(f'{level}: ') else text
            self.level = level
            self._write(rec, timeline, stamp, f'{p[1]} -> {level}: {why}', level)
            return
        self.flush_pending(rec, timeline)
        if level == 'STALE' and self.level != 'STALE':
            # A stale stream is a level of its own: plotted, and the change is the event.
            old = self.level or 'START'
            self.level = 'STALE'
            if not self._external:  # otherwise log_status plots the published STALE
                self._level_point(queue, stamp, 'STALE', float('nan'))
            text = f'{old} -> STALE: {text}'
        self._write(rec, timeline, stamp, text, level)

    def flush_pending(self, rec: Any, timeline: StampTimeline) -> None:
        """Write a level change that no detector event came to merge with."""
        p, self._pending = self._pending, None
        if p is not None:
            self._write(rec, timeline, p[0], f'{p[1]} -> {p[2]}: {p[3]}', p[2])

    @staticmethod
    def _write(rec: Any, timeline: StampTimeline, stamp: float, text: str,
               level: str) -> None:
        timeline.set_time(rec, stamp)
        rec.log('events', sdk.rr().TextLog(text, level=level,
                                           color=style.level_colour(level)))
