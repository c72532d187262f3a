"""
numpy's pairwise summation, compiled bit for bit, for sums inside compiled passes.

``np.add.reduce`` of a contiguous float64 array adds blocks of 8 in eight accumulators
and splits longer arrays in halves (pairwise); a compiled loop that adds in sample order
rounds differently.  These kernels add in numpy's order, so a mean taken inside a
compiled pass equals the numpy expression it replaces.
"""

from __future__ import annotations

import numba as nb
import numpy as np

# Compiled with the same scalar operations in the same order as the numpy expressions
# they replace (no fast-math, so no reassociation or fused multiply-adds).
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _pairwise_block(a, lo, n):  # pragma: no cover - compiled
    """Return numpy's pairwise sum of a block a[lo:lo + n], n <= 128 (8 accumulators)."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0 = a[lo]
    r1 = a[lo + 1]
    r2 = a[lo + 2]
    r3 = a[lo + 3]
    r4 = a[lo + 4]
    r5 = a[lo + 5]
    r6 = a[lo + 6]
    r7 = a[lo + 7]
    m = n - n % 8
    for i in range(lo + 8, lo + m, 8):
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    for i in range(lo + m, lo + n):
        res += a[i]
    return res


@_jit
def _pairwise(a, lo, n):  # pragma: no cover - compiled
    """
    Return numpy's pairwise sum of a[lo:lo + n] (its blocks of 8 and 128, its order).

    numpy halves a range of more than 128 values (the first half a multiple of 8) and
    adds the two halves' sums; the recursion is unrolled onto an explicit stack here
    (a recursive compiled function segfaults when numba loads it from its cache).
    """
    if n <= 128:
        return _pairwise_block(a, lo, n)
    s_lo = np.empty(64, np.intp)
    s_n = np.empty(64, np.intp)
    s_stage = np.empty(64, np.intp)  # 0: new, 1: left half done, 2: right half done
    s_left = np.empty(64)
    d = 0
    s_lo[0] = lo
    s_n[0] = n
    s_stage[0] = 0
    ret = 0.0
    while True:
        cn = s_n[d]
        if cn <= 128:
            ret = _pairwise_block(a, s_lo[d], cn)
            d -= 1
        else:
            n2 = cn // 2
            n2 -= n2 % 8
            if s_stage[d] == 0:
                s_stage[d] = 1
                s_lo[d + 1] = s_lo[d]
                s_n[d + 1] = n2
                s_stage[d + 1] = 0
                d += 1
                continue
            if s_stage[d] == 1:
                s_left[d] = ret
                s_stage[d] = 2
                s_lo[d + 1] = s_lo[d] + n2
                s_n[d + 1] = cn - n2
                s_stage[d + 1] = 0
                d += 1
                continue
            ret = s_left[d] + ret
            d -= 1
        if d < 0:
            return ret


@_jit
def _np_sum(a):  # pragma: no cover - compiled
    """
    Return ``np.add.reduce(a)`` of a contiguous 1-D float64 array, bit for bit (compiled).

    numpy adds a contiguous array pairwise onto the identity 0.0; the same additions
    here, without a numpy call's ~1 µs from Python.
    """
    return 0.0 + _pairwise(a, 0, a.size)
