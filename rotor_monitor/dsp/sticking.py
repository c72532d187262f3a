"""
Sticking (τ_rel) from V_rel folded over the relative angle ψ = θ − φ.

In steady contact the rub repeats with ψ: the forcing acts through sin/cos(θ − φ), so a
period-1 stick–slip orbit is a function of ψ alone, and the paper's τ_rel is the sticking
fraction of one ψ period.  Averaging V_rel over all the periods in a window, in ψ bins
(synchronous averaging), cuts the noise by sqrt(periods per window) — about 8 for 4096
samples — and keeps every bin's time weight (its sample count).

In the averaged profile a stick is a run of bins with |V̄| inside a noise band.  The
band's edges are biased (V_rel leaves 0 gradually), so each stick interval is
extrapolated from the level crossings of the profile at two levels T1 (the band) and T2:

* arrival (V_rel falls into the stick): V_rel reaches Σ transversally, V ≈ b (ψ1 − ψ);
  linear extrapolation to V = 0;
* departure (V_rel leaves the stick): at ∂Σs, L_F1H = 0 so V' = 0; the profile grows
  like (ψ − ψ0)^p; p = 1.5 is the empirical exponent of the Savitzky–Golay-filtered
  profiles of the simulator's stick–slip cases (p = 2 for the bare quadratic
  departure overestimates the extrapolation once the derivative filter has rounded it).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

import numpy as np

TWO_PI = 2.0 * math.pi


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
        RMS of V_rel minus its bin's mean over the expected noise σ_V: ≈ 1 for a
        periodic (steady) motion, large when the motion is not periodic in ψ.
    turns : float
        ψ turns covered by the window.
    bin_index : numpy.ndarray
        ψ bin of every sample.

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


def fold_sticking(vrel: np.ndarray, psi: np.ndarray, sigma_v: float, bins: int = 64,
                  k_sigma: float = 4.0, hysteresis: float = 3.0, level_ratio: float = 8.0,
                  departure_exponent: float = 1.5, turns: Optional[float] = None
                  ) -> Optional[FoldedSticking]:
    """
    Estimate the sticking fraction of a steady window by folding V_rel over ψ.

    Parameters
    ----------
    vrel : numpy.ndarray
        V_rel per sample (all samples in contact).
    psi : numpy.ndarray
        Relative angle ψ = θ − φ per sample [rad], unwrapped or wrapped.
    sigma_v : float
        Noise σ_V of one V_rel sample.
    bins : int
        Number of ψ bins per turn.
    k_sigma : float
        The band T1 is k_sigma times the per-bin noise σ_V / sqrt(mean count).
    hysteresis : float
        Excursions out of the band that never reach hysteresis · T1 count as noise
        (they join the band).
    level_ratio : float
        Second level T2 = level_ratio · T1 (at most 0.7 × the excursion's peak).
    departure_exponent : float
        Exponent p of the departure extrapolation, V ∝ (ψ − ψ0)^p.
    turns : float, optional
        ψ turns in the window; by default |ψ[-1] − ψ[0]| / 2π (ψ must then be unwrapped).

    Returns
    -------
    FoldedSticking or None
        None when a bin holds no sample (too few turns in the window).

    """
    psi = np.asarray(psi, dtype=float)
    # Shift by whole turns so that ψ ≥ 0 and truncation is the floor.
    base = TWO_PI * math.floor(float(psi.min()) / TWO_PI)
    b = ((psi - base) * (bins / TWO_PI)).astype(np.intp)
    if bins & (bins - 1) == 0:
        b &= bins - 1  # power of two: cheaper than %
    else:
        b %= bins
    counts = np.bincount(b, minlength=bins)
    if counts.min() == 0:
        return None
    prof = np.bincount(b, vrel, minlength=bins) / counts
    # Σ (v − v̄_bin)² = Σ v² − Σ_bins count · v̄², without gathering v̄ per sample.
    rss = max(0.0, float(np.dot(vrel, vrel)) - float(np.dot(counts, prof * prof)))
    ratio = math.sqrt(rss / vrel.size) / sigma_v if sigma_v > 0 else math.inf
    if turns is None:
        turns = float(abs(psi[-1] - psi[0]) / TWO_PI)
    t1 = k_sigma * sigma_v * math.sqrt(bins / vrel.size)  # σ_V / sqrt(mean count)
    p = prof.tolist()
    band = [abs(v) <= t1 for v in p]
    if any(band) and not all(band):
        for s, e in _runs_circular([not v for v in band]):
            if max(abs(p[k % bins]) for k in range(s, e)) < hysteresis * t1:
                for k in range(s, e):
                    band[k % bins] = True
    cover = [0.0] * bins
    intervals: List[Tuple[float, float]] = []
    crossings = 0
    sign = [0.0 if bd else math.copysign(1.0, v) for v, bd in zip(p, band)]
    if all(band):
        cover = [1.0] * bins
        intervals.append((0.0, TWO_PI))
    else:
        # Direct sign changes between adjacent excursion bins (crossings within a bin).
        crossings += sum(1 for k in range(bins) if sign[k] * sign[k - 1] < 0)
    if any(band) and not all(band):
        for s, e in _runs_circular(band):
            mid = 0.5 * (s + e - 1)
            sl = sign[(s - 1) % bins]
            sr = sign[e % bins]
            left = _edge(p, band, s, -1, sl, t1, level_ratio)
            right = _edge(p, band, e - 1, +1, sr, t1, level_ratio)
            if left is None or right is None:
                continue
            p1, p2, lt1, lt2 = left
            if math.isnan(p2) or p1 == p2:
                psi1 = p1
            else:  # linear arrival: extrapolate the two crossings to V = 0
                psi1 = max(p1 + lt1 * (p1 - p2) / (lt2 - lt1), p2)
            psi1 = min(psi1, mid + 0.5)
            q1, q2, rt1, rt2 = right
            if math.isnan(q2) or q1 == q2:
                psi0 = q1
            else:  # departure ∝ (ψ − ψ0)^p
                inv = 1.0 / departure_exponent
                psi0 = min(q1 - (q2 - q1) / (rt2 ** inv - rt1 ** inv) * rt1 ** inv, q2)
            psi0 = max(psi0, mid + 0.5)
            if psi0 > psi1:
                # Bin-centre coordinates (centre of bin j at j) to bin edges (j + 0.5).
                lo, hi = psi1 + 0.5, psi0 + 0.5
                first, last = math.floor(lo), math.ceil(hi) - 1
                if first == last:
                    cover[first % bins] += hi - lo
                else:
                    cover[first % bins] += first + 1 - lo
                    cover[last % bins] += hi - last
                    for j in range(first + 1, last):
                        cover[j % bins] += 1.0
                scale = TWO_PI / bins
                intervals.append(((lo % bins) * scale, (lo % bins + hi - lo) * scale))
            elif sl != sr:
                crossings += 1
    cover = np.minimum(np.asarray(cover), 1.0)
    tau_rel = float(np.dot(counts, cover) / counts.sum())
    return FoldedSticking(prof, counts, cover, intervals, tau_rel, len(intervals), crossings,
                          t1, ratio, turns, b)
