"""The whirl angle's steps between consecutive samples of an orbit, in one vectorised pass."""

from __future__ import annotations

import math

import numba as nb

#: Taylor coefficients of atan(u)/u in u² (1, −1/3, 1/5, …), 12 terms: on |u| ≤ tan(π/8)
#: the first omitted term, u²⁵/25, is below 1.2e-11 rad.
_ATAN_TERMS = tuple((-1.0) ** k / (2 * k + 1) for k in range(12))
_TAN_PI_8 = math.tan(math.pi / 8.0)
_PI_4 = 0.25 * math.pi
_PI_2 = 0.5 * math.pi


# error_model='numpy': no zero-division check (the divisor is kept > 0 here), whose branch
# would keep the loop from vectorising.
@nb.njit(cache=True, nogil=True, error_model='numpy')
def _angle_steps(xy, out):  # pragma: no cover - compiled
    """
    Fill ``out[i]`` with the angle from sample i to i + 1 of the (2, n) orbit, in [−π, π].

    atan2(X_i Y_{i+1} − Y_i X_{i+1}, X_i X_{i+1} + Y_i Y_{i+1}): the wrapped step of the
    whirl angle straight from the two samples, in float64.  atan2 is written out with
    selects instead of branches (octant reduction to |u| ≤ tan(π/8), then the series,
    error < 1e-10 rad) so that the loop vectorises: libm's scalar atan2f of every sample
    cost about as much as the window's FFT.  A sample at the origin gives a step of 0.
    """
    n = out.size
    x = xy[0]
    y = xy[1]
    c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11 = _ATAN_TERMS
    for i in range(n):
        c = x[i] * y[i + 1] - y[i] * x[i + 1]
        d = x[i] * x[i + 1] + y[i] * y[i + 1]
        a = abs(c)
        b = abs(d)
        swap = a > b
        lo = b if swap else a
        big = a if swap else b
        big = big if big > 1e-300 else 1e-300
        t = lo / big
        hi = t > _TAN_PI_8
        num = t - 1.0 if hi else t
        den = t + 1.0 if hi else 1.0
        u = num / den
        z = u * u
        p = c11 * z + c10   # Horner, highest term first
        p = p * z + c9
        p = p * z + c8
        p = p * z + c7
        p = p * z + c6
        p = p * z + c5
        p = p * z + c4
        p = p * z + c3
        p = p * z + c2
        p = p * z + c1
        p = p * z + c0
        r = u * p + (_PI_4 if hi else 0.0)
        r = _PI_2 - r if swap else r
        r = math.pi - r if d < 0.0 else r
        out[i] = -r if c < 0.0 else r
