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

#: Raw samples of one entity after which its queue is decimated (and kept until the
#: flush): bounds the memory of raw samples, about 1.5 MB per entity.
COMPACT_ROWS = 1 << 16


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


def decimation_rows(t: np.ndarray, columns: Sequence[np.ndarray], bucket_s: float
                    ) -> Optional[np.ndarray]:
    """
    Return the rows (ascending indices) that keep each column's minimum and maximum per bucket.

    A line through the kept rows covers the same vertical extent per bucket as one
    through every row.  None (keep every row) if a bucket holds fewer than three samples.
    """
    n = len(t)
    if n < 3 or bucket_s <= 0:
        return None
    dt = (t[-1] - t[0]) / (n - 1)
    per = int(bucket_s / dt) if dt > 0 else 0
    if per < 3:
        return None
    m = (n // per) * per
    keep = np.zeros(n, dtype=bool)
    starts = np.arange(0, m, per)
    for col in columns:
        blocks = col[:m].reshape(-1, per)
        keep[starts + blocks.argmin(axis=1)] = True
        keep[starts + blocks.argmax(axis=1)] = True
    keep[m:] = True  # the tail shorter than a bucket is kept whole
    return np.flatnonzero(keep)


def min_max_decimate(t: np.ndarray, v: np.ndarray, bucket_s: float
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Keep the minimum and maximum of each ``bucket_s`` bucket, in time order.

    ``v`` is (n,) or (n, k) for k series sharing the time column; see
    :func:`decimation_rows`.
    """
    vv = v.reshape(len(t), -1)
    rows = decimation_rows(t, [vv[:, c] for c in range(vv.shape[1])], bucket_s)
    return (t, v) if rows is None else (t[rows], v[rows])


class ColumnQueue:
    """
    Queued samples of scalar series, sent as columns by :meth:`flush`.

    ``add`` takes blocks of samples (traces), kept as they come and decimated at the
    flush, once for everything queued; ``point`` takes one row of values per window,
    which also goes on the :data:`RPM_TIMELINE` when the window's speed is known.
    """

    def __init__(self) -> None:
        """Start empty."""
        self._blocks: Dict[str, List[Tuple[np.ndarray, Tuple[np.ndarray, ...]]]] = {}
        self._raw: Dict[str, int] = {}  # raw samples per entity since its last compaction
        self._ready: Dict[str, List[Tuple[np.ndarray, np.ndarray]]] = {}
        self._how: Dict[str, Tuple[float, float]] = {}
        self._points: Dict[str, List[tuple]] = {}
        self.queued = 0  #: values that will be sent at the next flush (estimate)

    def add(self, path: str, t_s: np.ndarray, columns: Sequence[np.ndarray],
            bucket_s: float = 0.0, keep_fraction: float = 1.0, scale: float = 1.0) -> None:
        """
        Queue samples of one or more series that share their times.

        Parameters
        ----------
        path : str
            Entity.
        t_s : numpy.ndarray
            Sample times [s].
        columns : sequence of numpy.ndarray
            One array per series, each as long as ``t_s`` (not modified afterwards).
        bucket_s : float
            Min/max decimation bucket applied at the flush (0: every sample is sent).
        keep_fraction : float
            Fraction of the samples the decimation keeps (for the flush threshold).
        scale : float
            Factor applied to the values when sent (e.g. metres to µm).

        """
        if len(t_s):
            self._blocks.setdefault(path, []).append((t_s, tuple(columns)))
            self._how[path] = (bucket_s, scale)
            self.queued += int(len(t_s) * keep_fraction) + 1
            self._raw[path] = self._raw.get(path, 0) + len(t_s)
            if self._raw[path] >= COMPACT_ROWS:
                self._compact(path)

    def _compact(self, path: str) -> None:
        """Decimate the raw samples of ``path`` into one block ready to send."""
        parts = self._blocks.pop(path, [])
        self._raw[path] = 0
        if not parts:
            return
        t = np.concatenate([p[0] for p in parts])
        cols = [np.concatenate([p[1][c] for p in parts]) for c in range(len(parts[0][1]))]
        bucket, scale = self._how[path]
        rows = decimation_rows(t, cols, bucket)
        if rows is not None:
            t = t[rows]
        # One float64 array (rows, series), filled in place: no intermediate copies.
        v = np.empty((len(t), len(cols)))
        for c, col in enumerate(cols):
            if rows is None:
                v[:, c] = col
            else:
                np.take(col, rows, out=v[:, c])
        if scale != 1.0:
            v *= scale
        if len(cols) == 1:
            v = v[:, 0]
        self._ready.setdefault(path, []).append((t, v))

    def point(self, path: str, stamp: float, values: tuple, rpm: float) -> None:
        """Queue one per-window row at ``stamp`` [s], speed ``rpm`` (NaN: unknown)."""
        self._points.setdefault(path, []).append((stamp, rpm) + tuple(values))
        self.queued += 1

    def flush(self, rec: Any, timeline: StampTimeline) -> None:
        """Send everything queued, one ``send_columns`` call per entity."""
        for path in list(self._blocks):
            self._compact(path)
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
        self._blocks = {}
        self._ready = {}
        self._raw = {}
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
