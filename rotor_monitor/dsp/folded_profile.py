"""
The folded ψ profile: its binning and the stick intervals found in it (compiled kernels).

:func:`rotor_monitor.dsp.sticking.fold_sticking` and
:func:`rotor_monitor.dsp.sticking.fold_time_sticking` build an averaged V_rel profile
over ψ = θ − φ; this module holds the result record :class:`FoldedSticking`, the
angle-fold binning and :func:`_fold_profile`, which extrapolates each stick interval
from the level crossings of the profile (the method is described in
:mod:`rotor_monitor.dsp.sticking`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

import numba as nb
import numpy as np

from rotor_monitor.dsp._records import fast_init


TWO_PI = 2.0 * math.pi

# The folded estimator's per-bin logic, compiled: the same scalar operations in the same
# order as the plain-Python reference (:func:`_runs_circular`, :func:`_edge`), so the
# results are bit-identical, at a few microseconds instead of ~60 per window.
_jit = nb.njit(cache=True, nogil=True)


@fast_init
@dataclass(frozen=True)
class FoldedSticking:
    """
    Sticking statistics of one window from the ψ-folded V_rel profile.

    Attributes
    ----------
    profile : numpy.ndarray
        Mean V_rel in each of the ``bins`` ψ bins (bin j covers ψ in [j, j+1) · 2π/bins).
    counts : numpy.ndarray
        Samples per bin (the bins' time weights).
    cover : numpy.ndarray
        Stuck fraction of each bin, in [0, 1].
    intervals : list of (float, float)
        (arrival, departure) ψ of each stick per turn [rad]; departure may exceed 2π.
    tau_rel : float
        Σ counts · cover / Σ counts: the sticking fraction of the window.
    sticks_per_turn, crossings_per_turn : int
        Stick intervals and V_rel zero crossings without sticking in one ψ turn.
    threshold : float
        The band T1 = k_sigma · σ_V / sqrt(mean samples per bin).
    residual_ratio : float
        RMS of V_rel minus its bin's mean over the expected spread (σ_V and the
        profile's own variation inside a bin): ≈ 1 for a periodic (steady) motion,
        large when the motion is not periodic in ψ.
    turns : float
        ψ turns covered by the window.
    bin_index : numpy.ndarray
        ψ bin of every sample.
    detection_limit : float
        hysteresis · T1: an excursion of the profile must reach it to count as a slip
        (when every bin sticks, at least the scale tolerance · Ω Rd).
    scale_error : float
        The common scale error g of the radii that the sticking plateau showed (it sat
        at −g Ω Rd; the profile is corrected for it); 0 when none was seen or looked for.

    """

    profile: np.ndarray
    counts: np.ndarray
    cover: np.ndarray
    intervals: List[Tuple[float, float]]
    tau_rel: float
    sticks_per_turn: int
    crossings_per_turn: int
    threshold: float
    residual_ratio: float
    turns: float
    bin_index: np.ndarray
    detection_limit: float = math.nan
    scale_error: float = 0.0


def _runs_circular(mask: List[bool]) -> List[Tuple[int, int]]:
    """
    Return the runs of True in a circular list of bools as (start, end), end exclusive.

    Indices may run past len(mask) (they wrap).  The profile has only ``bins`` entries,
    so plain Python is cheaper here than numpy's per-call overhead.  An all-True mask is
    one run (0, n).
    """
    n = len(mask)
    if all(mask):
        return [(0, n)]
    r0 = mask.index(False)  # start the scan at a False entry
    runs = []
    start = None
    for k in range(r0, r0 + n + 1):
        v = mask[k % n] if k < r0 + n else False
        if v and start is None:
            start = k
        elif not v and start is not None:
            runs.append((start, k))
            start = None
    return runs


def _edge(prof: List[float], band: List[bool], origin: int, step: int, sign: float,
          t1: float, level_ratio: float) -> Optional[Tuple[float, float, float, float]]:
    """
    Level crossings of one excursion next to a band run.

    Walks from bin ``origin`` (the last band bin) in direction ``step`` over the
    excursion of the given sign (up to the next band bin).  Returns (p1, p2, T1, T2):
    the fractional bin-centre positions where the signed profile first reaches T1 and
    T2 (p2 nan if T2 is not reached), or None if the excursion never exceeds T1.
    """
    n = len(prof)
    vals = [sign * prof[origin % n]]
    for k in range(1, n // 2 + 1):
        j = (origin + step * k) % n
        if band[j]:
            break
        vals.append(sign * prof[j])
    peak = max(vals)
    if peak <= t1:
        return None
    t2 = min(level_ratio * t1, 0.7 * peak)

    def crossing(level: float) -> float:
        for k in range(1, len(vals)):
            if vals[k] >= level:
                a, b = vals[k - 1], vals[k]
                return (k - 1) + ((level - a) / (b - a) if b != a else 0.0)
        return math.nan

    k1 = 0.0 if vals[0] >= t1 else crossing(t1)
    if math.isnan(k1):
        return None
    k2 = crossing(t2) if t2 > t1 else math.nan
    return origin + step * k1, origin + step * k2, t1, t2


@_jit
def _bin_profile(psi, vrel, bins, base):  # pragma: no cover - compiled
    """
    Return the ψ bin, counts and V_rel sums per bin, all and over the odd ψ turns.

    The bin is ``((psi - base) * (bins / 2π)).astype(intp) % bins``; the odd-turn sums
    let the caller compare the profiles of the even and the odd turns (their
    difference holds the noise of the bin means, whatever its correlation in time).
    """
    n = psi.size
    scale = bins / TWO_PI
    b = np.empty(n, np.intp)
    counts = np.zeros(bins, np.intp)
    sums = np.zeros(bins)
    counts_odd = np.zeros(bins, np.intp)
    sums_odd = np.zeros(bins)
    for i in range(n):
        q = int((psi[i] - base) * scale)
        j = q % bins
        b[i] = j
        counts[j] += 1
        sums[j] += vrel[i]
        if (q // bins) % 2 == 1:
            counts_odd[j] += 1
            sums_odd[j] += vrel[i]
    return b, counts, sums, counts_odd, sums_odd


@_jit
def _bin_noise(counts, sums, counts_odd, sums_odd):  # pragma: no cover - compiled
    """
    Return the noise s of one V_rel sample as seen by the bin means.

    Per bin, d = mean(even turns) − mean(odd turns) has variance s² (1/c_e + 1/c_o)
    for uncorrelated turns; s² is estimated robustly as the median of
    d² c_e c_o / (c_e + c_o) over the bins divided by 0.4549 (the median of χ²₁).
    nan when fewer than 8 bins hold samples of both parities.
    """
    bins = counts.size
    vals = np.empty(bins)
    m = 0
    for j in range(bins):
        co = counts_odd[j]
        ce = counts[j] - co
        if ce > 0 and co > 0:
            d = (sums[j] - sums_odd[j]) / ce - sums_odd[j] / co
            vals[m] = d * d * ce * co / (ce + co)
            m += 1
    if m < 8:
        return math.nan
    return math.sqrt(np.median(vals[:m]) / 0.4549364231195724)


@_jit
def _runs_circular_nb(mask):  # pragma: no cover - compiled
    """Return :func:`_runs_circular` of a bool array as an (m, 2) int array."""
    n = mask.size
    runs = np.empty((n // 2 + 1, 2), np.int64)
    r0 = -1
    for k in range(n):
        if not mask[k]:
            r0 = k
            break
    if r0 < 0:
        runs[0, 0] = 0
        runs[0, 1] = n
        return runs[:1]
    m = 0
    start = -1
    for k in range(r0, r0 + n + 1):
        v = mask[k % n] if k < r0 + n else False
        if v and start < 0:
            start = k
        elif not v and start >= 0:
            runs[m, 0] = start
            runs[m, 1] = k
            m += 1
            start = -1
    return runs[:m]


@_jit
def _crossing_nb(vals, m, level):  # pragma: no cover - compiled
    """Return the fractional index where vals[:m] first reaches level (nan if never)."""
    for k in range(1, m):
        if vals[k] >= level:
            a = vals[k - 1]
            b = vals[k]
            return (k - 1) + ((level - a) / (b - a) if b != a else 0.0)
    return math.nan


@_jit
def _edge_nb(prof, band, origin, step, sign, t1, level_ratio, vals):  # pragma: no cover
    """Return :func:`_edge` as (found, p1, p2, T1, T2); ``vals`` is scratch space."""
    n = prof.size
    vals[0] = sign * prof[origin % n]
    m = 1
    for k in range(1, n // 2 + 1):
        j = (origin + step * k) % n
        if band[j]:
            break
        vals[m] = sign * prof[j]
        m += 1
    peak = vals[0]
    for k in range(1, m):
        if vals[k] > peak:
            peak = vals[k]
    if peak <= t1:
        return False, math.nan, math.nan, t1, math.nan
    t2 = level_ratio * t1
    if 0.7 * peak < t2:
        t2 = 0.7 * peak
    k1 = 0.0 if vals[0] >= t1 else _crossing_nb(vals, m, t1)
    if math.isnan(k1):
        return False, math.nan, math.nan, t1, t2
    k2 = _crossing_nb(vals, m, t2) if t2 > t1 else math.nan
    return True, origin + step * k1, origin + step * k2, t1, t2


@_jit
def _fold_profile(prof, t1, hysteresis, level_ratio, departure_exponent):  # pragma: no cover
    """
    Stick cover per bin, stick intervals and crossings of a folded profile.

    The compiled body of :func:`fold_sticking` after the binning.  Returns (cover
    clipped to 1, intervals as an (m, 2) array, crossings).
    """
    bins = prof.size
    band = np.empty(bins, np.bool_)
    for k in range(bins):
        band[k] = abs(prof[k]) <= t1
    if band.any() and not band.all():
        runs = _runs_circular_nb(~band)
        for r in range(runs.shape[0]):
            s = runs[r, 0]
            e = runs[r, 1]
            mx = abs(prof[s % bins])
            for k in range(s + 1, e):
                if abs(prof[k % bins]) > mx:
                    mx = abs(prof[k % bins])
            if mx < hysteresis * t1:
                for k in range(s, e):
                    band[k % bins] = True
    any_band = band.any()
    all_band = band.all()
    cover = np.zeros(bins)
    intervals = np.empty((bins // 2 + 1, 2))
    n_int = 0
    crossings = 0
    sign = np.empty(bins)
    for k in range(bins):
        sign[k] = 0.0 if band[k] else math.copysign(1.0, prof[k])
    if all_band:
        cover[:] = 1.0
        intervals[0, 0] = 0.0
        intervals[0, 1] = TWO_PI
        n_int = 1
    else:
        # Direct sign changes between adjacent excursion bins (crossings within a bin).
        for k in range(bins):
            if sign[k] * sign[k - 1 if k > 0 else bins - 1] < 0:
                crossings += 1
    if any_band and not all_band:
        vals = np.empty(bins // 2 + 2)
        runs = _runs_circular_nb(band)
        for r in range(runs.shape[0]):
            s = runs[r, 0]
            e = runs[r, 1]
            mid = 0.5 * (s + e - 1)
            sl = sign[(s - 1) % bins]
            sr = sign[e % bins]
            okl, p1, p2, lt1, lt2 = _edge_nb(prof, band, s, -1, sl, t1, level_ratio, vals)
            okr, q1, q2, rt1, rt2 = _edge_nb(prof, band, e - 1, 1, sr, t1, level_ratio,
                                             vals)
            if not (okl and okr):
                continue
            if math.isnan(p2) or p1 == p2:
                psi1 = p1
            else:  # linear arrival: extrapolate the two crossings to V = 0
                psi1 = p1 + lt1 * (p1 - p2) / (lt2 - lt1)
                if p2 > psi1:
                    psi1 = p2
            if mid + 0.5 < psi1:
                psi1 = mid + 0.5
            if math.isnan(q2) or q1 == q2:
                psi0 = q1
            else:  # departure ∝ (ψ − ψ0)^p
                inv = 1.0 / departure_exponent
                psi0 = q1 - (q2 - q1) / (rt2 ** inv - rt1 ** inv) * rt1 ** inv
                if q2 < psi0:
                    psi0 = q2
            if mid + 0.5 > psi0:
                psi0 = mid + 0.5
            if psi0 > psi1:
                # Bin-centre coordinates (centre of bin j at j) to bin edges (j + 0.5).
                lo = psi1 + 0.5
                hi = psi0 + 0.5
                first = math.floor(lo)
                last = math.ceil(hi) - 1
                if first == last:
                    cover[first % bins] += hi - lo
                else:
                    cover[first % bins] += first + 1 - lo
                    cover[last % bins] += hi - last
                    for j in range(first + 1, last):
                        cover[j % bins] += 1.0
                scale = TWO_PI / bins
                intervals[n_int, 0] = (lo % bins) * scale
                intervals[n_int, 1] = (lo % bins + hi - lo) * scale
                n_int += 1
            elif sl != sr:
                crossings += 1
    for k in range(bins):
        if cover[k] > 1.0:
            cover[k] = 1.0
    return cover, intervals[:n_int], crossings


@_jit
def _stick_mask(cover, bin_index):  # pragma: no cover - compiled
    """Return the per-sample stick mask cover[bin_index] ≥ 0.5 of a folded estimate."""
    out = np.empty(bin_index.size, np.bool_)
    for i in range(bin_index.size):
        out[i] = cover[bin_index[i]] >= 0.5
    return out
