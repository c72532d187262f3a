"""
A window's first pass, compiled: its input checks, then probes → orbit, FFT input, 1X sums.

:class:`rotor_monitor.dsp.analyzer.WindowAnalyzer` reads every sample of a window twice
here and nowhere else: once to check the readings and times (one pass instead of a
temporary array per test), once to turn the probe readings into the orbit with
everything the later stages read from it.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from rotor_monitor.dsp.orbit import _demod_from_sums, demod_add, DEMOD_ZERO

# The input checks, compiled: one pass instead of a temporary array per test.
_jit = nb.njit(cache=True, nogil=True)


@_jit
def _window_checks(dx, dy, th, t, dt):  # pragma: no cover - compiled
    """
    Check a window's samples and float times in one pass.

    Returns (whether the equal-length 1-D arrays dx, dy and th are all finite, min θ,
    max θ, whether the times t are all finite, max |t[i+1] − t[i] − dt| as
    :func:`rotor_monitor.dsp.timebase.step_error` (nan for fewer than 2 times)); an
    empty t (no times given) is finite.
    """
    ok = True
    th_min = th[0]
    th_max = th[0]
    for i in range(dx.size):
        if not (math.isfinite(dx[i]) and math.isfinite(dy[i]) and math.isfinite(th[i])):
            ok = False
        if th[i] < th_min:
            th_min = th[i]
        elif th[i] > th_max:
            th_max = th[i]
    t_ok = True
    for i in range(t.size):
        if not math.isfinite(t[i]):
            t_ok = False
    err = math.nan
    if t.size >= 2:
        err = abs((t[1] - t[0]) - dt)
        for i in range(1, t.size - 1):
            e = abs((t[i + 1] - t[i]) - dt)
            if e > err:
                err = e
    return ok, th_min, th_max, t_ok, err


@_jit
def _orbit_front(dx, dy, m, inv_e, fft_weights, c, s, w):  # pragma: no cover - compiled
    """
    Turn probe readings into the orbit and everything the stages read from it, in one pass.

    Returns (x, y [m], X and Y = (x, y) / e as a (2, n) array, the windowed complex
    orbit for the FFT (x + i y) · w, then the 1X fit (ok, a_f, a_b, c) of
    :func:`rotor_monitor.dsp.orbit._demod_solve` with the basis cos θ, sin θ (c, s)
    and the weights w): the same scalar operations as the numpy expressions and the
    kernels they replace, without their temporaries and passes.
    """
    n = dx.size
    x = np.empty(n)
    y = np.empty(n)
    xy = np.empty((2, n))
    zw = np.empty(n, np.complex128)
    m00 = m[0, 0]
    m01 = m[0, 1]
    m10 = m[1, 0]
    m11 = m[1, 1]
    acc = DEMOD_ZERO  # the sums of the 1X fit, as orbit._demod_sums
    for i in range(n):
        xi = m00 * dx[i] + m01 * dy[i]
        yi = m10 * dx[i] + m11 * dy[i]
        x[i] = xi
        y[i] = yi
        xy[0, i] = xi * inv_e
        xy[1, i] = yi * inv_e
        fi = fft_weights[i]
        zw[i] = complex(xi * fi, yi * fi)
        acc = demod_add(acc, w[i], np.float64(c[i]), np.float64(s[i]), xi, yi)
    ok, af, ab, c0 = _demod_from_sums(*acc)
    return x, y, xy, zw, ok, af, ab, c0
