"""Analysis windows: window functions and a streaming sliding-window buffer."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional

import numpy as np
from numpy.typing import ArrayLike

#: Cosine-sum coefficients a_k of w[n] = sum_k (-1)^k a_k cos(2 pi k n / N), the values
#: scipy.signal.windows uses.  Written out because importing scipy.signal costs ~0.7 s
#: of every detector and ``analyze`` start, for one call per configuration; the test
#: checks them against scipy.signal.get_window.
COSINE_SUMS = {
    'rect': (1.0,),
    'hann': (0.5, 0.5),
    'hamming': (0.54, 0.46),
    'blackman': (0.42, 0.50, 0.08),
    'blackmanharris': (0.35875, 0.48829, 0.14128, 0.01168),
    'flattop': (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368),
}

#: Window functions accepted by name (scipy.signal.get_window names; 'rect' = boxcar).
WINDOW_NAMES = tuple(COSINE_SUMS)


def make_window(name: str, length: int) -> np.ndarray:
    """
    Return a periodic (DFT-even) window of the given name and length.

    Parameters
    ----------
    name : str
        One of :data:`WINDOW_NAMES`.
    length : int
        Number of samples, ≥ 1.

    Returns
    -------
    numpy.ndarray
        The window, float64, shape (length,).

    Raises
    ------
    ValueError
        On an unknown name or a length < 1.

    """
    if name not in WINDOW_NAMES:
        raise ValueError(f'unknown window {name!r}; choose one of {", ".join(WINDOW_NAMES)}')
    if isinstance(length, bool) or not isinstance(length, (int, np.integer)) or length < 1:
        raise ValueError(f'window length must be an integer >= 1, got {length!r}')
    if length == 1:
        return np.ones(1)   # as scipy: a one-sample window is 1, whatever its name
    phase = 2.0 * math.pi * np.arange(int(length)) / int(length)   # periodic: N, not N - 1
    w = np.zeros(int(length))
    for k, a in enumerate(COSINE_SUMS[name]):
        w += (-1.0) ** k * a * np.cos(k * phase)
    return w


@dataclass(frozen=True)
class WindowSpec:
    """
    Length, overlap and window function of the sliding analysis windows.

    Parameters
    ----------
    length : int
        Samples per window (≥ 16).  4096 at 10 kHz is 0.41 s.
    overlap : float
        Fraction of a window shared with the next one, in [0, 1).
    window : str
        Window function for the spectrum (and the 1X demodulation), see
        :data:`WINDOW_NAMES`.

    """

    length: int = 4096
    overlap: float = 0.5
    window: str = 'hann'

    def __post_init__(self) -> None:
        if isinstance(self.length, bool) or not isinstance(self.length, (int, np.integer)) \
                or self.length < 16:
            raise ValueError(f'window length must be an integer >= 16, got {self.length!r}')
        object.__setattr__(self, 'length', int(self.length))
        if isinstance(self.overlap, bool) or not isinstance(self.overlap, (int, float)) or \
                not (math.isfinite(self.overlap) and 0.0 <= self.overlap < 1.0):
            raise ValueError(f'window overlap must be a fraction in [0, 1), got '
                             f'{self.overlap!r}')
        object.__setattr__(self, 'overlap', float(self.overlap))
        if self.window not in WINDOW_NAMES:
            raise ValueError(f'unknown window {self.window!r}; choose one of '
                             f'{", ".join(WINDOW_NAMES)}')

    @property
    def hop(self) -> int:
        """Return the samples between the starts of consecutive windows (≥ 1)."""
        return max(1, int(round(self.length * (1.0 - self.overlap))))


def window_starts(n_samples: int, spec: WindowSpec) -> np.ndarray:
    """Start indices of the complete windows that fit in ``n_samples`` samples."""
    if n_samples < spec.length:
        return np.zeros(0, dtype=int)
    return np.arange(0, n_samples - spec.length + 1, spec.hop)


@dataclass
class SampleWindow:
    """
    One analysis window of raw samples.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s] (absolute, e.g. header stamp + t_offset) as float64: for epoch
        stamps its resolution is ~0.2 µs, too coarse for a sample step above ~40 kHz;
        use ``t0_ns`` and ``t_rel``.
    probe_x, probe_y : numpy.ndarray
        Readings of the X and Y probes [m].
    phase : numpy.ndarray
        Keyphasor (rotor) angle [rad], in [0, 2π).
    t0_ns : int or None
        Time of the first sample [ns], exact (integer).
    t_rel : numpy.ndarray or None
        Sample times after ``t0_ns`` [s] (t_rel[0] ≈ 0; float64 resolves them to
        ~1e-16 relative, far below any sample step).

    """

    t: np.ndarray
    probe_x: np.ndarray
    probe_y: np.ndarray
    phase: np.ndarray
    t0_ns: Optional[int] = None
    t_rel: Optional[np.ndarray] = None


class SlidingWindows:
    """
    Accumulate streamed sample blocks and cut them into overlapping windows.

    Parameters
    ----------
    spec : WindowSpec
        Window length and overlap.
    sample_rate_hz : float
        Nominal sample rate [Hz]; used to detect gaps.
    max_gap_factor : float
        A jump between consecutive sample times larger than this many sample periods
        (or a step backwards in time) discards the buffered samples, so that no window
        spans a gap.

    Notes
    -----
    :meth:`push_block` (integer nanosecond stamp + offsets) and :meth:`push` (float
    times) return the windows completed by the new block, oldest first.  Times are kept
    as an integer nanosecond base plus float offsets from it, so the time base stays
    exact at any sample rate with epoch stamps (~1.75e18 ns).

    """

    def __init__(self, spec: WindowSpec, sample_rate_hz: float,
                 max_gap_factor: float = 1.5) -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f'sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}')
        if not (math.isfinite(max_gap_factor) and max_gap_factor > 1.0):
            raise ValueError(f'max_gap_factor must be > 1, got {max_gap_factor!r}')
        self.spec = spec
        self.dt = 1.0 / float(sample_rate_hz)
        self.max_gap = max_gap_factor * self.dt
        self._buf = np.zeros((4, 0))  # rows: time after _base_ns [s], x, y, phase
        self._base_ns = 0
        self.gaps = 0  #: number of gaps (or time reversals) seen so far

    @property
    def pending(self) -> int:
        """Return the number of buffered samples not yet used by a complete window."""
        return self._buf.shape[1]

    def reset(self) -> None:
        """Drop all buffered samples."""
        self._buf = np.zeros((4, 0))

    def push(self, t: ArrayLike, probe_x: ArrayLike, probe_y: ArrayLike,
             phase: ArrayLike) -> List[SampleWindow]:
        """
        Append one block of samples with float times and return the windows it completes.

        Parameters
        ----------
        t, probe_x, probe_y, phase : array_like
            1-D arrays of equal length: times [s], probe readings [m], rotor angle [rad].
            Float epoch seconds cannot resolve steps below ~0.2 µs: prefer
            :meth:`push_block`.

        Returns
        -------
        list of SampleWindow
            Complete windows, oldest first (possibly empty).

        Raises
        ------
        ValueError
            If the arrays are not 1-D of equal length.

        """
        # Float times are kept as they are (offsets from stamp 0): the windows' ``t`` is
        # exactly the input, with its float64 resolution.
        return self._push(0, t, probe_x, probe_y, phase, rebase=False)

    def push_block(self, stamp_ns: int, t_offset: ArrayLike, probe_x: ArrayLike,
                   probe_y: ArrayLike, phase: ArrayLike) -> List[SampleWindow]:
        """
        Append one block stamped in integer nanoseconds; return the windows it completes.

        Parameters
        ----------
        stamp_ns : int
            Time of the block's reference (``header.stamp``) [ns].
        t_offset : array_like
            Sample times after ``stamp_ns`` [s], 1-D.
        probe_x, probe_y, phase : array_like
            Probe readings [m] and rotor angle [rad], same length as ``t_offset``.

        Returns
        -------
        list of SampleWindow
            Complete windows, oldest first, with exact ``t0_ns`` and ``t_rel``.

        Raises
        ------
        ValueError
            If the arrays are not 1-D of equal length.

        """
        return self._push(stamp_ns, t_offset, probe_x, probe_y, phase, rebase=True)

    def _push(self, stamp_ns: int, t_offset: ArrayLike, probe_x: ArrayLike,
              probe_y: ArrayLike, phase: ArrayLike, rebase: bool) -> List[SampleWindow]:
        cols = [np.asarray(a, dtype=float) for a in (t_offset, probe_x, probe_y, phase)]
        n = cols[0].shape
        if any(c.ndim != 1 or c.shape != n for c in cols):
            raise ValueError('t, probe_x, probe_y and phase must be 1-D arrays of equal '
                             f'length; got shapes {[c.shape for c in cols]}')
        if cols[0].shape[0] == 0:
            return []
        stamp_ns = int(stamp_ns)
        if self._buf.shape[1]:
            cols[0] = cols[0] + (stamp_ns - self._base_ns) * 1e-9
            step = cols[0][0] - self._buf[0, -1]
            if not (0.0 < step <= self.max_gap):
                self.gaps += 1
                self.reset()
        if not self._buf.shape[1]:
            self._base_ns = stamp_ns
            cols[0] = np.asarray(t_offset, dtype=float)
        block = np.vstack(cols)
        self._buf = np.concatenate([self._buf, block], axis=1)
        out: List[SampleWindow] = []
        length, hop = self.spec.length, self.spec.hop
        start = 0
        while self._buf.shape[1] - start >= length:
            w = self._buf[:, start:start + length].copy()
            shift_ns = int(round(float(w[0, 0]) * 1e9))
            t0_ns = self._base_ns + shift_ns
            t_rel = w[0] - shift_ns * 1e-9
            t_abs = self._base_ns * 1e-9 + w[0] if self._base_ns else w[0]
            out.append(SampleWindow(t_abs, w[1], w[2], w[3], t0_ns, t_rel))
            start += hop
        if start:
            self._buf = self._buf[:, min(start, self._buf.shape[1]):]
            if rebase and self._buf.shape[1]:  # re-base: keep the offsets small
                shift_ns = int(round(float(self._buf[0, 0]) * 1e9))
                self._base_ns += shift_ns
                self._buf[0] -= shift_ns * 1e-9
        return out


def frame(a: ArrayLike, spec: WindowSpec) -> np.ndarray:
    """
    Cut a long 1-D record into overlapping windows (a read-only strided view copy).

    Parameters
    ----------
    a : array_like
        1-D record.
    spec : WindowSpec
        Window length and overlap.

    Returns
    -------
    numpy.ndarray
        Shape (n_windows, spec.length).

    """
    a = np.asarray(a)
    if a.ndim != 1:
        raise ValueError(f'frame() needs a 1-D array, got shape {a.shape}')
    starts = window_starts(a.shape[0], spec)
    if starts.size == 0:
        return np.zeros((0, spec.length), dtype=a.dtype)
    return np.lib.stride_tricks.sliding_window_view(a, spec.length)[starts].copy()
