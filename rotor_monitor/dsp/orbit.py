"""
Shaft orbits: the 1X-filtered orbit, its ellipse, and the radius against the clearance.

The 1X orbit comes from synchronous demodulation with the keyphasor angle; the
unfiltered orbit's radius is compared with the clearance circle.

The 1X orbit is z1(t) = c + a_f exp(iθ(t)) + a_b exp(−iθ(t)), θ the keyphasor (rotor)
angle of every sample: a forward circle of radius |a_f| and a backward circle of radius
|a_b|, both turning once per revolution.  Using the per-sample θ (not a fixed frequency)
keeps the filter locked to the rotor through speed changes inside a window.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numba as nb
import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.dsp._records import fast_init

#: Forward and backward radii closer than this fraction of their sum count as a
#: line (straight) orbit with no precession direction.
LINE_ORBIT_TOL = 1e-3


@fast_init
@dataclass(frozen=True)
class Ellipse1X:
    """
    The 1X ellipse from its forward and backward circle phasors.

    Attributes
    ----------
    forward : complex
        a_f, forward 1X phasor (0-pk radius |a_f|, angle at θ = 0), unit of the orbit.
    backward : complex
        a_b, backward 1X phasor.
    offset : complex
        c, mean orbit position (the DC term of the fit).

    """

    forward: complex
    backward: complex
    offset: complex = 0j

    @property
    def forward_radius(self) -> float:
        """Radius of the forward 1X circle, |a_f| (0-pk)."""
        return abs(self.forward)

    @property
    def backward_radius(self) -> float:
        """Radius of the backward 1X circle, |a_b| (0-pk)."""
        return abs(self.backward)

    @property
    def semi_major(self) -> float:
        """Semi-major axis |a_f| + |a_b| (0-pk); the pk-pk major axis is twice this."""
        return abs(self.forward) + abs(self.backward)

    @property
    def semi_minor(self) -> float:
        """Semi-minor axis ||a_f| − |a_b|| (0-pk)."""
        return abs(abs(self.forward) - abs(self.backward))

    @property
    def inclination_rad(self) -> float:
        """Angle of the major axis from the frame's +x axis, counterclockwise, in [0, π)."""
        ang = float(0.5 * (np.angle(self.forward) + np.angle(self.backward)) % math.pi)
        return 0.0 if ang > math.pi - 1e-12 else ang  # round-off just below π is 0

    @property
    def precession(self) -> str:
        """'forward' (|a_f| > |a_b|), 'backward', or 'line' (a straight-line orbit)."""
        rf, rb = abs(self.forward), abs(self.backward)
        if not (math.isfinite(rf) and math.isfinite(rb)) or rf + rb == 0.0:
            return 'line'
        if abs(rf - rb) <= LINE_ORBIT_TOL * (rf + rb):
            return 'line'
        return 'forward' if rf > rb else 'backward'

    @property
    def backward_to_forward(self) -> float:
        """|a_b| / |a_f| (inf if the forward circle vanishes)."""
        rf = abs(self.forward)
        return abs(self.backward) / rf if rf > 0.0 else math.inf

    def orbit(self, phase: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """Return the 1X-filtered shaft position x, y at the given rotor angles [rad]."""
        u = np.exp(1j * np.asarray(phase, dtype=float))
        z = self.offset + self.forward * u + self.backward * np.conj(u)
        return z.real, z.imag

    def outline(self, n: int = 73) -> Tuple[np.ndarray, np.ndarray]:
        """Return n points (closed: first = last) of the ellipse over one turn, to draw."""
        return self.orbit(np.linspace(0.0, 2.0 * math.pi, n))


def demodulate_1x(x: ArrayLike, y: ArrayLike, phase: ArrayLike,
                  weights: Optional[ArrayLike] = None) -> Ellipse1X:
    """
    Fit the 1X ellipse to an orbit by weighted least squares on the keyphasor angle.

    Solves z ≈ c + a_f exp(iθ) + a_b exp(−iθ) for (a_f, a_b, c), z = x + i y, with the
    sample weights w (e.g. a Hann window, which suppresses the leakage of other whirl
    lines).  Exact for a noiseless 1X orbit whatever the number of revolutions.

    Parameters
    ----------
    x, y : array_like
        Shaft orbit samples (same length), any length unit.
    phase : array_like
        Rotor angle θ of every sample [rad] (wrapped or not).
    weights : array_like, optional
        Non-negative sample weights (default: all ones).

    Returns
    -------
    Ellipse1X
        The fit; NaN phasors if the samples span too little rotation (less than about
        a quarter revolution) to separate the forward and backward circles.

    Raises
    ------
    ValueError
        On mismatched shapes, non-finite samples or negative weights.

    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    th = np.asarray(phase, dtype=float)
    if not (x.ndim == 1 and x.shape == y.shape == th.shape):
        raise ValueError(f'demodulate_1x: x, y and phase must be 1-D of equal length, got '
                         f'{x.shape}, {y.shape}, {th.shape}')
    if x.size == 0:
        raise ValueError('demodulate_1x: no samples')
    if not (np.isfinite(x).all() and np.isfinite(y).all() and np.isfinite(th).all()):
        raise ValueError('demodulate_1x: x, y or phase contains NaN or inf')
    w = np.ones_like(x) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != x.shape or not np.isfinite(w).all() or (w < 0).any() or w.sum() <= 0:
        raise ValueError('demodulate_1x: weights must be finite, >= 0, not all 0, and of '
                         'the same length as x')
    return _demodulate(x, y, np.cos(th), np.sin(th), w)


def _demodulate(x: np.ndarray, y: np.ndarray, c: np.ndarray, s: np.ndarray, w: np.ndarray
                ) -> Ellipse1X:
    """
    Weighted LS fit of z ≈ a_f u + a_b conj(u) + c, u = cos θ + i sin θ; inputs validated.

    The sums are taken in real arithmetic (dot products), avoiding complex temporaries;
    c and s may be float32 (the analyzer's cheap basis), the sums are float64.
    """
    return _ellipse(*_demod_solve(x, y, c, s, w))


def _ellipse(ok: bool, af: complex, ab: complex, c0: complex) -> Ellipse1X:
    """Return the ellipse of a solved 1X fit (:func:`_demod_solve`), nan if not ``ok``."""
    if not ok:
        return Ellipse1X(complex(math.nan, math.nan), complex(math.nan, math.nan),
                         complex(math.nan, math.nan))
    return Ellipse1X(af, ab, c0)


#: The 1X fit's twelve sums before the first sample (see :func:`demod_add`).
DEMOD_ZERO = (0.0,) * 12


@nb.njit(cache=True, nogil=True, inline='always')
def demod_add(acc, wi, ci, si, xi, yi):  # pragma: no cover - compiled
    """
    Return the 1X fit's sums ``acc`` with one sample added (weight, cos θ, sin θ, x, y).

    The sums, in order: Σw, Σw cos, Σw sin, Σw cos², Σw sin², Σw cos sin, Σw cos x,
    Σw sin y, Σw cos y, Σw sin x, Σw x, Σw y.  Inlined into the loops that take a window's
    samples (here and the analyzer's fused orbit pass), so the sums stay in registers.
    """
    s0, sc, ss, scc, sss, scs, xc, ys_, yc, xs, wx, wy = acc
    wc = wi * ci
    ws = wi * si
    return (s0 + wi, sc + wc, ss + ws, scc + wc * ci, sss + ws * si, scs + wc * si,
            xc + wc * xi, ys_ + ws * yi, yc + wc * yi, xs + ws * xi, wx + wi * xi,
            wy + wi * yi)


@nb.njit(cache=True, nogil=True)
def _demod_sums(x, y, c, s, w):  # pragma: no cover - compiled
    """Return the weighted sums of the 1X fit in one pass (see :func:`_demodulate`)."""
    acc = DEMOD_ZERO
    for i in range(x.size):
        acc = demod_add(acc, w[i], np.float64(c[i]), np.float64(s[i]), x[i], y[i])
    return acc


@nb.njit(cache=True, nogil=True)
def _det3(g00, g01, g02, g10, g11, g12, g20, g21, g22):  # pragma: no cover - compiled
    """Return the determinant of the 3×3 matrix ((g00, g01, g02), ...)."""
    return (g00 * (g11 * g22 - g12 * g21)
            - g01 * (g10 * g22 - g12 * g20)
            + g02 * (g10 * g21 - g11 * g20))


@nb.njit(cache=True, nogil=True)
def _demod_solve(x, y, c, s, w):  # pragma: no cover - compiled
    """
    Return (ok, a_f, a_b, c) of the 1X fit: its sums and normal equations (compiled).

    The normal equations G p = r for p = (a_f, a_b, c), G_jk = Σ w conj(b_j) b_k, are
    solved by Cramer's rule (a 3×3 system); ok is False when the samples span too
    little rotation (u nearly constant): the normalised determinant of the Gram matrix,
    1 for a uniform spread, goes to 0.
    """
    (s0, sc, ss, scc, sss, scs, xc, ys_, yc, xs, wx, wy) = _demod_sums(x, y, c, s, w)
    return _demod_from_sums(s0, sc, ss, scc, sss, scs, xc, ys_, yc, xs, wx, wy)


@nb.njit(cache=True, nogil=True)
def _demod_from_sums(s0, sc, ss, scc, sss, scs, xc, ys_, yc, xs, wx, wy):  # pragma: no cover
    """Return :func:`_demod_solve` from the sums of :func:`_demod_sums` (compiled)."""
    g0 = complex(s0, 0.0)
    s1 = complex(sc, ss)                                   # Σ w u
    s2 = complex(scc - sss, 2.0 * scs)                     # Σ w u²
    s1c = s1.conjugate()
    s2c = s2.conjugate()
    r0 = complex(xc + ys_, yc - xs)                        # Σ w z conj(u)
    r1 = complex(xc - ys_, yc + xs)                        # Σ w z u
    r2 = complex(wx, wy)                                   # Σ w z
    det = _det3(g0, s2c, s1c, s2, g0, s1, s1, s1c, g0)
    if not abs(det) >= 1e-10 * s0 ** 3:
        nan = complex(math.nan, math.nan)
        return False, nan, nan, nan
    af = _det3(r0, s2c, s1c, r1, g0, s1, r2, s1c, g0) / det
    ab = _det3(g0, r0, s1c, s2, r1, s1, s1, r2, g0) / det
    c0 = _det3(g0, s2c, r0, s2, g0, r1, s1, s1c, r2) / det
    return True, af, ab, c0


@fast_init
@dataclass(frozen=True)
class OrbitStats:
    """
    Radius of the unfiltered orbit against the clearance circle.

    Attributes
    ----------
    radius_min, radius_mean, radius_max : float
        Orbit radius |z| statistics, unit of the orbit (measured from the stator centre).
    clearance : float
        Radial clearance r0, same unit.
    max_over_clearance : float
        radius_max / clearance (≥ 1 means the shaft reached the stator).
    fraction_outside : float
        Fraction of the samples with radius ≥ clearance.

    """

    radius_min: float
    radius_mean: float
    radius_max: float
    clearance: float
    max_over_clearance: float
    fraction_outside: float


def orbit_stats(x: ArrayLike, y: ArrayLike, clearance: float) -> OrbitStats:
    """
    Radius statistics of the orbit (x, y) against a clearance circle of radius r0.

    Raises
    ------
    ValueError
        On mismatched or empty input, non-finite samples, or clearance ≤ 0.

    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.size == 0:
        raise ValueError(f'orbit_stats: x and y must be non-empty and equal in shape, got '
                         f'{x.shape} and {y.shape}')
    if not (math.isfinite(clearance) and clearance > 0):
        raise ValueError(f'orbit_stats: clearance must be finite and > 0, got {clearance!r}')
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ValueError('orbit_stats: x or y contains NaN or inf')
    return _orbit_stats(x, y, float(clearance))


def _orbit_stats(x: np.ndarray, y: np.ndarray, clearance: float) -> OrbitStats:
    """Radius statistics of validated finite samples."""
    with np.errstate(over='ignore'):
        r = np.sqrt(x * x + y * y)
    if not math.isfinite(float(r.sum())):
        r = np.hypot(x, y)  # x² overflowed: hypot does not
    return radius_stats(r, clearance)


def radius_stats(r: np.ndarray, clearance: float) -> OrbitStats:
    """
    Radius statistics of finite orbit radii r (≥ 0) against a clearance circle r0 > 0.

    Parameters
    ----------
    r : numpy.ndarray
        Orbit radii, non-empty.
    clearance : float
        Radial clearance, same unit.

    Returns
    -------
    OrbitStats

    """
    rmin, rmax, n_out = _min_max_count(np.ravel(r), float(clearance))
    rmin, rmax = float(rmin), float(rmax)
    return OrbitStats(rmin, float(r.mean()), rmax, float(clearance),
                      rmax / clearance, n_out / r.size)


@nb.njit(cache=True, nogil=True)
def _min_max_count(r, clearance):  # pragma: no cover - compiled
    """Return min(r), max(r) and the count of r ≥ clearance in one pass (r non-empty)."""
    rmin = r[0]
    rmax = r[0]
    count = 0
    for v in r:
        if v < rmin:
            rmin = v
        if v > rmax:
            rmax = v
        count += v >= clearance
    return rmin, rmax, count


def probe_pkpk(x: np.ndarray, y: np.ndarray, angles_rad: Tuple[float, float]
               ) -> Tuple[float, float]:
    """
    Peak-to-peak of the orbit (x, y) projected on each of two probe axes, one pass.

    Parameters
    ----------
    x, y : numpy.ndarray
        Orbit samples (float64, same length, non-empty).
    angles_rad : tuple of float
        Mounting angles of the two probes [rad] from the x axis.

    Returns
    -------
    tuple of float
        The direct pk-pk each probe would read, in the unit of x and y.

    """
    a, b = angles_rad
    p = _projected_pkpk(np.ascontiguousarray(x, dtype=np.float64),
                        np.ascontiguousarray(y, dtype=np.float64),
                        math.cos(a), math.sin(a), math.cos(b), math.sin(b))
    return float(p[0]), float(p[1])


@nb.njit(cache=True, nogil=True)
def _projected_pkpk(x, y, ca, sa, cb, sb):  # pragma: no cover - compiled
    """Return the ranges of ca·x + sa·y and cb·x + sb·y (x, y non-empty)."""
    lo_a = hi_a = ca * x[0] + sa * y[0]
    lo_b = hi_b = cb * x[0] + sb * y[0]
    for i in range(1, x.size):
        da = ca * x[i] + sa * y[i]
        db = cb * x[i] + sb * y[i]
        lo_a = min(lo_a, da)
        hi_a = max(hi_a, da)
        lo_b = min(lo_b, db)
        hi_b = max(hi_b, db)
    return hi_a - lo_a, hi_b - lo_b
