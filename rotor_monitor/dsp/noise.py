"""
The probe noise σ of a window: the median absolute fourth difference (MAD), scaled.

A smooth, well-sampled orbit contributes almost nothing to a fourth difference, white
noise of σ gives a MAD of σ sqrt(70) / 1.4826; isolated kinks and spikes barely move a
median.  :func:`_mad4` is the compiled kernel of the window's pass, :func:`noise_sigma`
the numpy function with the same result.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

#: Factor from the MAD of a 4th difference of white noise to its σ: 1.4826 / sqrt(70).
_MAD4_TO_SIGMA = 1.482602218505602 / math.sqrt(70.0)

# Compiled with the same scalar operations in the same order as the numpy expressions
# they replace (no fast-math, so no reassociation or fused multiply-adds).
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _kth_smallest(a, k):  # pragma: no cover - compiled
    """
    Return the k-th smallest value (0-based) of a NaN-free 1-D array, reordering it.

    Quickselect with branch-free partitions (a median-of-three pivot; the values below
    it moved to the front by a conditional increment instead of a branch, then the
    values equal to it): the same value as ``np.partition(a, k)[k]``, which a NaN-free
    array's order statistic fixes.  On new data in every window the branches of a
    classic (Hoare) partition mispredict about every other comparison, which cost 3x
    the partition's own work.
    """
    lo = 0
    hi = a.size - 1
    while hi > lo:
        x = a[lo]
        y = a[(lo + hi) >> 1]
        z = a[hi]
        pivot = max(min(x, y), min(max(x, y), z))
        j = lo
        for i in range(lo, hi + 1):
            v = a[i]
            a[i] = a[j]
            a[j] = v
            j += v < pivot
        if k < j:
            hi = j - 1
            continue
        # a[j:hi + 1] >= pivot, and the pivot is one of them: the values equal to it
        # next (at least one, so every round makes progress).
        e = j
        for i in range(j, hi + 1):
            v = a[i]
            a[i] = a[e]
            a[e] = v
            e += v <= pivot
        if k < e:
            return pivot
        lo = e
    return a[k]


@_jit
def _mad4(a, stride):  # pragma: no cover - compiled
    """Return the middle order statistic of |Δ⁴a| (every stride-th) per row of a 2-D a."""
    rows, n = a.shape
    m = (n - 4 + stride - 1) // stride
    out = np.empty(rows)
    d4 = np.empty(m)
    for j in range(rows):
        nan = False
        for i in range(m):
            k = i * stride
            v = abs(a[j, k + 4] - 4.0 * a[j, k + 3] + 6.0 * a[j, k + 2]
                    - 4.0 * a[j, k + 1] + a[j, k])
            d4[i] = v
            nan |= v != v
        if nan:  # (overflowing input) numpy's order of NaNs
            out[j] = np.partition(d4, m // 2)[m // 2]
        else:
            out[j] = _kth_smallest(d4, m // 2)
    return out


def noise_sigma(a: np.ndarray, stride: int = 1) -> np.ndarray:
    """
    Robust σ of white noise on a smooth, well-sampled signal (MAD of 4th differences).

    A sinusoid with P samples per cycle and amplitude A contributes about A (2π/P)⁴ to a
    4th difference, far below the noise for P ≳ 20; isolated kinks and spikes barely move
    the median.

    Parameters
    ----------
    a : numpy.ndarray
        Samples along the last axis, shape (..., n).
    stride : int
        Use every ``stride``-th fourth difference for the median (cheaper; the MAD of
        n / stride values is still within a few per cent for n / stride ≳ 500).

    Returns
    -------
    numpy.ndarray or float
        σ per row (0 for fewer than 5 samples).

    """
    a = np.asarray(a, dtype=float)
    if a.shape[-1] < 5:
        return np.zeros(a.shape[:-1]) if a.ndim > 1 else 0.0
    n = a.shape[-1]
    s = slice(0, n - 4, stride)

    def at(k: int) -> np.ndarray:
        return a[..., k:n - 4 + k:stride]

    d4 = np.abs(at(4) - 4.0 * at(3) + 6.0 * at(2) - 4.0 * at(1) + a[..., s])
    # The middle order statistic (np.partition is much cheaper than np.median here).
    k = d4.shape[-1] // 2
    out = _MAD4_TO_SIGMA * np.partition(d4, k, axis=-1)[..., k]
    return float(out) if a.ndim == 1 else out
