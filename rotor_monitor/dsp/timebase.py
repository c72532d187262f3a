"""
Sample times without float64 epoch seconds.

A float64 near 1.75e9 s (an epoch stamp) resolves only ~0.24 µs, so at 40 kHz and above
the steps between epoch-second sample times are no longer uniform to 1 %; at the
highest rate the detector accepts (1e7 Hz, a 100 ns step) they are meaningless.  Times
are therefore kept as an integer nanosecond stamp plus float offsets from it (seconds
after the stamp, small numbers resolved to ~1e-16 relative), and compared in that form.
These pure functions serve the analyzer and the node's stream checker alike.
"""

from __future__ import annotations

import math
from typing import Optional

import numba as nb
import numpy as np

#: Slack [s] for times rounded to whole nanoseconds (a stamp is within 0.5 ns).
NS_ROUNDING_S = 1e-9


def offsets_from_ns(stamps_ns: np.ndarray) -> np.ndarray:
    """Return float seconds after the first of integer nanosecond stamps (exact diffs)."""
    s = np.asarray(stamps_ns)
    return (s - s[0]).astype(np.float64) * 1e-9


@nb.njit(cache=True, nogil=True)
def _step_error(t, dt):  # pragma: no cover - compiled
    """Return max |t[i+1] − t[i] − dt| over a 1-D array of at least 2 times."""
    err = abs((t[1] - t[0]) - dt)
    for i in range(1, t.size - 1):
        e = abs((t[i + 1] - t[i]) - dt)
        if e > err:
            err = e
    return err


def step_error(t_rel: np.ndarray, dt: float) -> float:
    """Return max |t[i+1] − t[i] − dt| [s] of times relative to a stamp (nan if < 2)."""
    t_rel = np.ascontiguousarray(t_rel, dtype=float)
    if t_rel.size < 2:
        return math.nan
    return float(_step_error(t_rel, float(dt)))


def check_uniform(t_rel: np.ndarray, rate_hz: float, tolerance: float,
                  slack_s: float = 0.0) -> Optional[str]:
    """
    Check that times relative to a stamp step by 1 / rate_hz.

    Parameters
    ----------
    t_rel : numpy.ndarray
        Sample times after a stamp [s] (not epoch seconds).
    rate_hz : float
        Expected sample rate [Hz].
    tolerance : float
        Largest relative deviation of a step from 1 / rate_hz.
    slack_s : float
        Extra absolute tolerance [s], e.g. :data:`NS_ROUNDING_S` for nanosecond stamps.

    Returns
    -------
    str or None
        None when uniform; else a one-line description of the problem.

    """
    dt = 1.0 / rate_hz
    err = step_error(t_rel, dt)
    if math.isnan(err) or err <= tolerance * dt + slack_s:
        return None
    steps = np.diff(np.asarray(t_rel, dtype=float))
    return (f'sample times are not uniform at {rate_hz:g} Hz (intervals {steps.min():.6g} '
            f'to {steps.max():.6g} s): a gap, a wrong rate or unordered samples')


def stamp_deviation_samples(prev_stamp_ns: int, prev_last_offset_s: float,
                            stamp_ns: int, rate_hz: float) -> float:
    """
    Deviation of a block stamp from the sample time expected after the previous block.

    Parameters
    ----------
    prev_stamp_ns : int
        Stamp of the previous block [ns].
    prev_last_offset_s : float
        t_offset of the previous block's last sample [s].
    stamp_ns : int
        Stamp of the new block [ns] (its first sample, t_offset 0).
    rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    float
        (stamp − expected) in sample periods: 0 for a seamless continuation, > 0 for
        a gap, < 0 for a repeat or a step back.  The stamps are subtracted as integers,
        so the result is exact to the nanosecond at any rate with epoch stamps.

    """
    diff_s = (int(stamp_ns) - int(prev_stamp_ns)) * 1e-9 - float(prev_last_offset_s)
    return diff_s * float(rate_hz) - 1.0
