"""
The ``stamp`` timeline and the queue of scalar series sent as columns.

Every series is queued and sent with one ``send_columns`` call per entity: the SDK's
per-call cost is then paid once per flush, not once per sample or window.
"""

from __future__ import annotations

from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from rotor_monitor.viz import sdk

#: Name of the timeline that follows the message stamps.
TIMELINE = 'stamp'

#: Name of the sequence timeline of the per-window series: the rotor speed [rpm], so that
#: every trend can be shown against speed as well as time.
RPM_TIMELINE = 'rpm'

#: Stamps at or above this many seconds are taken for epoch time (2001-09-09).
EPOCH_THRESHOLD_S = 1.0e9


class StampTimeline:
    """
    The ``stamp`` timeline: a timestamp timeline for epoch stamps, a duration otherwise.

    The kind is decided by the first stamp seen (simulated time starts near 0).
    """

    def __init__(self) -> None:
        """Start undecided."""
        self.epoch: Optional[bool] = None

    def _decide(self, first_ns: int) -> bool:
        if self.epoch is None:
            self.epoch = first_ns >= EPOCH_THRESHOLD_S * 1e9
        return self.epoch

    def column(self, t_s: np.ndarray) -> Tuple[str, str, np.ndarray]:
        """Time column of stamps ``t_s`` [s]: (timeline, kind, ns) for sdk.send_scalars."""
        ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
        kind = 'timestamp' if self._decide(int(ns[0]) if ns.size else 0) else 'duration'
        return TIMELINE, kind, ns

    def set_time(self, rec: Any, t_s: float) -> None:
        """Set the stream's current time to ``t_s`` [s] (for ``log`` calls)."""
        ns = int(round(float(t_s) * 1e9))
        if self._decide(ns):
            rec.set_time(TIMELINE, timestamp=np.datetime64(ns, 'ns'))
        else:
            rec.set_time(TIMELINE, duration=np.timedelta64(ns, 'ns'))


class ColumnQueue:
    """
    Queued samples of scalar series, sent as columns by :meth:`flush`.

    ``add`` takes samples ready to send (a strip chart's decimated batch, marks);
    ``point`` takes one row of values per window, which also goes on the
    :data:`RPM_TIMELINE` when the window's speed is known.
    """

    def __init__(self) -> None:
        """Start empty."""
        self._ready: Dict[str, List[Tuple[np.ndarray, np.ndarray]]] = {}
        self._points: Dict[str, List[tuple]] = {}
        self.queued = 0  #: values that will be sent at the next flush

    def add(self, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
        """
        Queue samples of one entity: times [s] and values, (n,) or (n, series).

        The arrays are kept until the flush: the caller does not modify them afterwards.
        """
        if len(t_s):
            self._ready.setdefault(path, []).append((t_s, values))
            self.queued += len(t_s)

    def point(self, path: str, stamp: float, values: tuple, rpm: float) -> None:
        """Queue one per-window row at ``stamp`` [s], speed ``rpm`` (NaN: unknown)."""
        self._points.setdefault(path, []).append((stamp, rpm) + tuple(values))
        self.queued += 1

    def flush(self, rec: Any, timeline: StampTimeline) -> None:
        """Send everything queued, one ``send_columns`` call per entity."""
        for path, ready in self._ready.items():
            t = np.concatenate([r[0] for r in ready])
            v = np.concatenate([r[1] for r in ready])
            sdk.send_scalars(rec, path, [timeline.column(t)], v)
        for path, pts in self._points.items():
            self._send_rows(rec, timeline, path, np.array(pts, dtype=float))
        self.clear()

    @staticmethod
    def _send_rows(rec: Any, timeline: StampTimeline, path: str, tv: np.ndarray) -> None:
        """Send rows (stamp, rpm, values...) on the stamp and, where known, rpm timelines."""
        known = np.isfinite(tv[:, 1])
        values = tv[:, 2:] if tv.shape[1] > 3 else tv[:, 2]
        for sel, with_rpm in ((known, True), (~known, False)):
            if not sel.any():
                continue
            indexes = [timeline.column(tv[sel, 0])]
            if with_rpm:
                indexes.append((RPM_TIMELINE, 'sequence',
                                np.round(tv[sel, 1]).astype(np.int64)))
            sdk.send_scalars(rec, path, indexes, values[sel])

    def clear(self) -> None:
        """Drop everything queued."""
        self._ready = {}
        self._points = {}
        self.queued = 0


class WindowTable:
    """
    One row per window of every per-window series, split into entities at the flush.

    Parameters
    ----------
    layout : sequence of (path, width)
        Entities and how many value columns each takes, in row order.
    columns : callable, optional
        Turns the queued values (rows × values) into the layout's columns at the flush
        (default: the values are the columns).

    """

    def __init__(self, layout: Sequence[Tuple[str, int]],
                 columns: Optional[Callable[[np.ndarray], np.ndarray]] = None) -> None:
        """Start empty."""
        self.layout = list(layout)
        self.rows: List[tuple] = []
        self._columns = columns

    def add(self, stamp: float, rpm: float, values: tuple) -> None:
        """Queue one window: its stamp [s], speed [rpm] and its values."""
        self.rows.append((stamp, rpm) + values)

    def flush(self, rec: Any, timeline: StampTimeline) -> None:
        """Send each entity's rows (rows whose values are all NaN are left out)."""
        if not self.rows:
            return
        tbl = np.array(self.rows, dtype=float)
        self.rows = []
        if self._columns is not None:
            tbl = np.column_stack([tbl[:, :2], self._columns(tbl[:, 2:])])
        col = 2
        for path, width in self.layout:
            vals = tbl[:, col:col + width]
            col += width
            sel = np.isfinite(vals).any(axis=1)
            if sel.any():
                ColumnQueue._send_rows(rec, timeline, path,
                                       np.column_stack([tbl[sel, :2], vals[sel]]))
