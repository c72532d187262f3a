"""
Min/max decimation of strip-chart samples, in batches of blocks.

A strip chart of ``w`` pixel columns cannot show more than the vertical extent of the
samples under each column: each bucket of ``per`` consecutive samples is sent as the rows
of its minimum and maximum (of every series sharing the time column), in time order.
:class:`StripBatch` holds the samples of a strip chart until tens of blocks are in;
:func:`decimate` then sends their full buckets (one compiled pass) and leaves the partial
last bucket for the next batch, so the buckets run on across batches as over the whole
stream.
"""

from __future__ import annotations

from typing import List, Optional, Tuple

import numba as nb
import numpy as np

#: Samples of one strip chart decimated at once: tens of blocks; per entity at most about
#: 2 MB of held blocks and as much in the batch's reused array.
COMPACT_ROWS = 1 << 16


@nb.njit(cache=True, nogil=True)
def _extreme_rows(v: np.ndarray, first: int, count: int, n: int, per: int,
                  rows: np.ndarray) -> int:  # pragma: no cover
    """
    Write into ``rows`` the ascending indices of each full bucket's extremes; return count.

    The series are rows ``first .. first + count - 1`` of ``v`` (one row per series),
    their first ``n`` samples.  Per bucket and series the first minimum and the first
    maximum (NumPy's argmin and argmax, NaN included: a NaN is the first extreme, as
    there), indices shared by several extremes once.
    """
    buf = np.empty(2 * count, dtype=np.int64)
    kept = 0
    for s in range(0, (n // per) * per, per):
        for c in range(count):
            col = v[first + c]
            lo = s
            hi = s
            vmin = col[s]
            vmax = vmin
            for i in range(s + 1, s + per):
                x = col[i]
                if x != x:  # NaN: the first one is both extremes, as in NumPy
                    if vmin == vmin:
                        vmin, lo = x, i
                    if vmax == vmax:
                        vmax, hi = x, i
                else:
                    if x < vmin:
                        vmin, lo = x, i
                    if x > vmax:
                        vmax, hi = x, i
            buf[2 * c] = lo
            buf[2 * c + 1] = hi
        # Insertion sort of at most 2 * count indices, then the distinct ones in order.
        for a in range(1, 2 * count):
            x = buf[a]
            b = a - 1
            while b >= 0 and buf[b] > x:
                buf[b + 1] = buf[b]
                b -= 1
            buf[b + 1] = x
        last = -1
        for a in range(2 * count):
            if buf[a] != last:
                rows[kept] = buf[a]
                kept += 1
                last = buf[a]
    return kept


def warm_up() -> None:
    """Compile :func:`extreme_rows`'s kernel for the arrays it gets (or load it)."""
    extreme_rows(np.zeros((3, 6)), 3, first=1, count=2)


def samples_per_bucket(t: np.ndarray, bucket_s: float) -> int:
    """Return the samples per ``bucket_s`` at the mean spacing of ``t`` (0: too few)."""
    n = len(t)
    if n < 2 or not bucket_s > 0:
        return 0
    dt = (float(t[-1]) - float(t[0])) / (n - 1)
    per = int(bucket_s / dt) if dt > 0 else 0
    return per if per >= 3 else 0


def extreme_rows(series: np.ndarray, per: int, first: int = 0, count: Optional[int] = None,
                 n: Optional[int] = None) -> np.ndarray:
    """
    Return the indices (ascending) of each full bucket's extremes.

    Parameters
    ----------
    series : numpy.ndarray
        One row per series, (k, samples), float64.
    per : int
        Samples per bucket (0: no buckets).
    first, count : int
        The series used: rows ``first`` to ``first + count - 1`` (default: all).
    n : int, optional
        Samples used (default: all); those past the last full bucket are not included.

    """
    v = np.ascontiguousarray(series, dtype=np.float64)
    count = v.shape[0] - first if count is None else count
    n = v.shape[1] if n is None else n
    if per <= 0 or n < per:
        return np.zeros(0, dtype=np.int64)
    rows = np.empty(2 * count * (n // per), dtype=np.int64)
    return rows[:_extreme_rows(v, first, count, n, per, rows)]


class StripBatch:
    """
    Samples of one strip chart (time and series), held until :data:`COMPACT_ROWS` are in.

    A block is held by reference (pushing costs a list append: the caller hands over
    arrays it does not modify afterwards) and :meth:`gather` copies the batch into one
    reused array, a row per quantity: each block costs no copy of its own, and no fresh
    megabyte arrays per batch, whose first touch costs more than the decimation itself.

    Parameters
    ----------
    quantities : int
        Arrays per block (times first).

    """

    def __init__(self, quantities: int) -> None:
        """Start empty."""
        self.data = np.empty((quantities, COMPACT_ROWS + 4096))  #: ``[:, :rows]`` gathered
        self.rows = 0  #: samples held
        self._gathered = 0  # samples already in ``data``
        self._blocks: List[Tuple[np.ndarray, ...]] = []

    def push(self, *arrays: np.ndarray) -> bool:
        """Hold one block; return whether the batch is full (time to decimate it)."""
        self._blocks.append(arrays)
        self.rows += len(arrays[0])
        return self.rows >= COMPACT_ROWS

    def gather(self) -> np.ndarray:
        """Copy the held blocks into :attr:`data`; return its held part (a view)."""
        if self._blocks:
            if self.rows > self.data.shape[1]:  # blocks longer than the headroom
                grown = np.empty((self.data.shape[0], 2 * self.rows))
                grown[:, :self._gathered] = self.data[:, :self._gathered]
                self.data = grown
            for q in range(self.data.shape[0]):
                np.concatenate([b[q] for b in self._blocks],
                               out=self.data[q, self._gathered:self.rows])
            self._blocks = []
            self._gathered = self.rows
        return self.data[:, :self.rows]

    def drop(self, upto: int) -> None:
        """Forget the gathered samples before ``upto``; the rest moves to the front."""
        self.gather()
        left = self.rows - upto
        if left > 0:
            self.data[:, :left] = self.data[:, upto:self.rows].copy()
        self.rows = self._gathered = max(0, left)


def decimate(batch: StripBatch, bucket_s: float, final: bool, first: int = 1,
             count: Optional[int] = None) -> Tuple[np.ndarray, int]:
    """
    Return the held samples to send (indices) and where the unsent tail starts.

    Full buckets are sent as the extremes of the series (rows ``first`` to ``first +
    count - 1`` of the batch); the samples after the last full bucket are sent whole if
    ``final``, else left for the next batch (tail start < rows), so that buckets run on
    across batches.  Without decimation every sample is sent.
    """
    n = batch.rows
    t = batch.gather()[0]
    per = samples_per_bucket(t, bucket_s)
    if per == 0:
        return np.arange(n), n
    full = (n // per) * per
    count = batch.data.shape[0] - first if count is None else count
    rows = extreme_rows(batch.data, per, first, count, full)
    if final:
        return np.concatenate((rows, np.arange(full, n))), n
    return rows, full


def min_max_decimate(t: np.ndarray, v: np.ndarray, bucket_s: float
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Keep the minimum and maximum of each ``bucket_s`` bucket, in time order, in one go.

    ``v`` is (n,) or (n, k) for k series sharing the time column; the samples after the
    last full bucket are kept whole (what the batches of the same stream send).
    """
    vv = np.asarray(v, dtype=float).reshape(len(t), -1)
    per = samples_per_bucket(t, bucket_s)
    if per == 0:
        return t, v
    rows = np.concatenate((extreme_rows(vv.T, per), np.arange((len(t) // per) * per, len(t))))
    return t[rows], np.asarray(v)[rows]
