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
        The band T1 = k_sigma · median per-bin noise of the profile.
    residual_ratio : float
        RMS of V_rel minus its bin's mean over the expected noise σ_V: ≈ 1 for a
        periodic (steady) motion, large when the motion is not periodic in ψ.
    turns : float
        ψ turns covered by the window.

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


def _runs_circular(mask: np.ndarray) -> List[Tuple[int, int]]:
    """
    Return the runs of True in a circular bool array as (start, end) with end exclusive.

    Indices may run past len(mask) (they wrap); an all-True or all-False mask is the
    caller's concern.
    """
    n = mask.size
    r0 = int(np.flatnonzero(~mask)[0])  # start the scan at a False entry
    rolled = mask[(np.arange(n) + r0) % n].astype(np.int8)
    d = np.diff(np.concatenate(([0], rolled, [0])))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return [(int(s) + r0, int(e) + r0) for s, e in zip(starts, ends)]


def _crossing(vals: np.ndarray, level: float) -> Optional[float]:
    """Fractional index where vals (walking away from index 0) first reaches ``level``."""
    hit = np.flatnonzero(vals >= level)
    if hit.size == 0:
        return None
    j = int(hit[0])
    if j == 0:
        return 0.0
    a, b = vals[j - 1], vals[j]
    return (j - 1) + ((level - a) / (b - a) if b != a else 0.0)


def _edge(ext: np.ndarray, band3: np.ndarray, origin: int, step: int, sign: float,
          t1: float, level_ratio: float) -> Optional[Tuple[float, float, float, float]]:
    """
    Level crossings of one excursion next to a band run.

    Walks from bin ``origin`` (the last band bin) in direction ``step`` over the
    excursion of the given sign (up to the next band bin).  Returns (p1, p2, T1, T2):
    the fractional bin-centre positions where the signed profile first reaches T1 and
    T2, or None if it never exceeds T1.
    """
    b = ext.size // 3
    idx = origin + step * np.arange(0, b // 2 + 1) + b
    inside = band3[idx]
    inside[0] = False
    end = int(np.argmax(inside)) if inside.any() else idx.size
    vals = sign * ext[idx[:end]]
    peak = float(vals.max())
    if peak <= t1:
        return None
    t2 = min(level_ratio * t1, 0.7 * peak)
    k1 = _crossing(vals, t1)
    k2 = _crossing(vals, t2) if t2 > t1 else None
    if k1 is None:
        return None
    p1 = origin + step * k1
    p2 = None if k2 is None else origin + step * k2
    return p1, (math.nan if p2 is None else p2), t1, t2


def fold_sticking(vrel: np.ndarray, psi: np.ndarray, sigma_v: float, bins: int = 64,
                  k_sigma: float = 4.0, hysteresis: float = 3.0, level_ratio: float = 8.0,
                  departure_exponent: float = 1.5) -> Optional[FoldedSticking]:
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
        The band T1 is k_sigma times the median per-bin noise σ_V / sqrt(count).
    hysteresis : float
        Excursions out of the band that never reach hysteresis · T1 count as noise
        (they join the band).
    level_ratio : float
        Second level T2 = level_ratio · T1 (at most 0.7 × the excursion's peak).
    departure_exponent : float
        Exponent p of the departure extrapolation, V ∝ (ψ − ψ0)^p.

    Returns
    -------
    FoldedSticking or None
        None when a bin holds no sample (too few turns in the window).

    """
    b = (np.floor((np.asarray(psi) % TWO_PI) * (bins / TWO_PI)).astype(np.intp)) % bins
    counts = np.bincount(b, minlength=bins)
    if counts.min() == 0:
        return None
    prof = np.bincount(b, vrel, minlength=bins) / counts
    resid = vrel - prof[b]
    ratio = float(np.sqrt(np.mean(resid * resid)) / sigma_v) if sigma_v > 0 else math.inf
    turns = float(abs(psi[-1] - psi[0]) / TWO_PI)
    t1 = k_sigma * float(np.median(sigma_v / np.sqrt(counts)))
    band = np.abs(prof) <= t1
    if band.any() and not band.all():
        for s, e in _runs_circular(~band):
            idx = np.arange(s, e) % bins
            if np.abs(prof[idx]).max() < hysteresis * t1:
                band[idx] = True
    cover = np.zeros(bins)
    intervals: List[Tuple[float, float]] = []
    crossings = 0
    if band.all():
        cover[:] = 1.0
        intervals.append((0.0, TWO_PI))
    elif not band.any():
        sg = np.sign(prof)
        crossings = int(np.count_nonzero(sg != np.roll(sg, 1)))
    else:
        ext = np.concatenate([prof, prof, prof])
        band3 = np.concatenate([band, band, band])
        # Direct sign changes between adjacent excursion bins (crossings faster than a bin).
        sg = np.where(band, 0.0, np.sign(prof))
        crossings += int(np.count_nonzero(sg * np.roll(sg, 1) < 0))
        for s, e in _runs_circular(band):
            mid = 0.5 * (s + e - 1)
            sl = float(np.sign(ext[bins + s - 1]))
            sr = float(np.sign(ext[bins + e]))
            left = _edge(ext, band3, s, -1, sl, t1, level_ratio)
            right = _edge(ext, band3, e - 1, +1, sr, t1, level_ratio)
            if left is None or right is None:
                continue
            p1, p2, lt1, lt2 = left
            psi1 = p1 if math.isnan(p2) or p1 == p2 else p1 + lt1 * (p1 - p2) / (lt2 - lt1)
            psi1 = min(max(psi1, p1 if math.isnan(p2) else p2), mid + 0.5)
            q1, q2, rt1, rt2 = right
            if math.isnan(q2) or q1 == q2:
                psi0 = q1
            else:
                inv = 1.0 / departure_exponent
                c = (q2 - q1) / (rt2 ** inv - rt1 ** inv)
                psi0 = q1 - c * rt1 ** inv
            psi0 = max(min(psi0, q1 if math.isnan(q2) else q2), mid + 0.5)
            if psi0 > psi1:
                # Bin-centre coordinates (centre of bin j at j) to bin edges (j + 0.5).
                lo, hi = psi1 + 0.5, psi0 + 0.5
                j = np.arange(math.floor(lo), math.ceil(hi))
                ov = np.clip(np.minimum(hi, j + 1) - np.maximum(lo, j), 0.0, 1.0)
                np.add.at(cover, j % bins, ov)
                scale = TWO_PI / bins
                intervals.append(((lo % bins) * scale, (lo % bins + hi - lo) * scale))
            elif sl != sr:
                crossings += 1
        np.clip(cover, 0.0, 1.0, out=cover)
    tau_rel = float(np.dot(counts, cover) / counts.sum())
    return FoldedSticking(prof, counts, cover, intervals, tau_rel, len(intervals), crossings,
                          t1, ratio, turns)
