"""
The ``stamp`` timeline and the queue of scalar series sent as columns.

Every series is queued and sent with one ``send_columns`` call per entity: the SDK's
per-call cost is then paid once per flush, not once per sample or window.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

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

    def column(self, t_s: np.ndarray) -> Any:
        """Time column of stamps ``t_s`` [s]."""
        rr = sdk.rr()
        ns = np.round(np.asarray(t_s, dtype=float) * 1e9).astype(np.int64)
        if self._decide(int(ns[0]) if ns.size else 0):
            return rr.TimeColumn(TIMELINE, timestamp=ns.astype('datetime64[ns]'))
        return rr.TimeColumn(TIMELINE, duration=ns.astype('timedelta64[ns]'))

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

    ``add`` takes blocks of samples (traces); ``point`` takes one value per window, which
    also goes on the :data:`RPM_TIMELINE` when the window's speed is known.
    """

    def __init__(self) -> None:
        """Start empty."""
        self._blocks: Dict[str, List[Tuple[np.ndarray, np.ndarray]]] = {}
        self._points: Dict[str, List[Tuple[float, float, float]]] = {}
        self.queued = 0  #: values queued since the last flush

    def add(self, path: str, t_s: np.ndarray, values: np.ndarray) -> None:
        """Queue samples (values of shape (n,) or (n, k): k series in one entity)."""
        if len(t_s):
            self._blocks.setdefault(path, []).append((t_s, values))
            self.queued += len(t_s)

    def point(self, path: str, stamp: float, value: float, rpm: float) -> None:
        """Queue one per-window value at ``stamp`` [s] and speed ``rpm`` (NaN: unknown)."""
        self._points.setdefault(path, []).append((stamp, value, rpm))
        self.queued += 1

    def flush(self, rec: Any, timeline: StampTimeline) -> None:
        """Send everything queued, one ``send_columns`` call per entity."""
        scalars = sdk.rr().Scalars
        for path, parts in self._blocks.items():
            t = np.concatenate([p[0] for p in parts])
            v = np.concatenate([p[1] for p in parts])
            rec.send_columns(path, indexes=[timeline.column(t)],
                             columns=scalars.columns(scalars=np.asarray(v, np.float64)))
        rr = sdk.rr()
        for path, pts in self._points.items():
            tv = np.array(pts, dtype=float)
            known = np.isfinite(tv[:, 2])
            for sel, with_rpm in ((known, True), (~known, False)):
                if not sel.any():
                    continue
                indexes = [timeline.column(tv[sel, 0])]
                if with_rpm:
                    indexes.append(rr.TimeColumn(
                        RPM_TIMELINE, sequence=np.round(tv[sel, 2]).astype(np.int64)))
                rec.send_columns(path, indexes=indexes,
                                 columns=scalars.columns(scalars=tv[sel, 1]))
        self.clear()

    def clear(self) -> None:
        """Drop everything queued."""
        self._blocks = {}
        self._points = {}
        self.queued = 0
