"""
Sticking (τ_rel) from a window folded over the relative angle ψ = θ − φ.

:func:`fold_time_sticking` (used by the kinematics) folds the sample *times* over ψ
and differentiates the averaged profile (equivalent-time sampling, resolution
independent of the sample rate, noise measured from the even/odd turns);
:func:`fold_sticking` folds per-sample V_rel (kept for callers that have V_rel only).
Both find the stick intervals in the profile with :func:`_fold_profile`.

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

import numba as nb
import numpy as np

TWO_PI = 2.0 * math.pi

# The folded estimator's per-bin logic, compiled: the same scalar operations in the same
# order as the plain-Python reference (:func:`_runs_circular`, :func:`_edge`), so the
# results are bit-identical, at a few microseconds instead of ~60 per window.
_jit = nb.njit(cache=True, nogil=True)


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
        hysteresis · T1: an excursion of the profile must reach it to count as a slip.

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
    psi = np.ascontiguousarray(psi, dtype=float)
    vrel = np.ascontiguousarray(vrel, dtype=float)
    # Shift by whole turns so that ψ ≥ 0 and truncation is the floor.
    base = TWO_PI * math.floor(float(psi.min()) / TWO_PI)
    b, counts, sums, counts_odd, sums_odd = _bin_profile(psi, vrel, int(bins), base)
    if counts.min() == 0:
        return None
    prof = sums / counts
    # Σ (v − v̄_bin)² = Σ v² − Σ_bins count · v̄², without gathering v̄ per sample.
    rss = max(0.0, float(np.dot(vrel, vrel)) - float(np.dot(counts, prof * prof)))
    # A steep profile varies inside its own bins: for a locally linear profile that
    # adds slope² / 12 (bin widths) to the spread about the bin mean, which is no
    # sign of an unsteady motion.
    slope = 0.5 * (np.roll(prof, -1) - np.roll(prof, 1))
    within = float(np.dot(counts, slope * slope)) / (12.0 * vrel.size)
    expected = sigma_v * sigma_v + within
    ratio = math.sqrt(rss / vrel.size / expected) if expected > 0 else math.inf
    if turns is None:
        turns = float(abs(psi[-1] - psi[0]) / TWO_PI)
    # The noise of the bin means, measured from the even/odd-turn profiles: the slope
    # fit's noise is correlated along a pass through a bin (its mean over a pass only
    # depends on the angle at the pass's ends), so σ_V / sqrt(count) would overstate
    # it.  The propagated σ_V is the fallback with too few turns of each parity.
    s_bin = _bin_noise(counts, sums, counts_odd, sums_odd)
    if not math.isfinite(s_bin) or s_bin <= 0:
        s_bin = sigma_v
    t1 = k_sigma * s_bin * math.sqrt(bins / vrel.size)  # s / sqrt(mean count)
    cover, iv, crossings = _fold_profile(prof, float(t1), float(hysteresis),
                                         float(level_ratio), float(departure_exponent))
    intervals = [(lo, hi) for lo, hi in iv.tolist()]
    tau_rel = float(np.dot(counts, cover) / counts.sum())
    return FoldedSticking(prof, counts, cover, intervals, tau_rel, len(intervals), crossings,
                          t1, ratio, turns, b, hysteresis * t1)


@_jit
def _fold_time(psi, r, h, bins):  # pragma: no cover - compiled
    """
    Fold the sample times and radii over ψ (equivalent-time sampling).

    ψ (unwrapped, increasing) of sample i at τ_i = i h.  τ = a ψ + s(ψ) with a the
    least-squares slope (1 / mean ψ rate) and s periodic in ψ for a steady motion.
    Returns (bin of each sample, counts, mean s, mean ψ offset within the turn [rad],
    mean R per bin, a, the variance of s per sample seen by the bin means from the
    even/odd-turn difference, the same from the early/late-half difference).
    """
    n = psi.size
    mp = 0.0
    pmin = psi[0]
    for i in range(n):
        mp += psi[i]
        if psi[i] < pmin:
            pmin = psi[i]
    mp /= n
    mt = 0.5 * (n - 1) * h
    cov = 0.0
    var = 0.0
    for i in range(n):
        d = psi[i] - mp
        cov += d * (i * h - mt)
        var += d * d
    a = cov / var
    base = TWO_PI * math.floor(pmin / TWO_PI)
    scale = bins / TWO_PI
    b = np.empty(n, np.intp)
    odd = np.empty(n, np.bool_)
    uin = np.empty(n)   # ψ within its turn [rad]
    sval = np.empty(n)  # s of the sample
    cnt = np.zeros(bins, np.intp)
    ss = np.zeros(bins)
    sp = np.zeros(bins)
    sr = np.zeros(bins)
    for i in range(n):
        u = psi[i] - base
        q = int(u * scale)
        turn = q // bins
        j = q - turn * bins
        b[i] = j
        odd[i] = turn % 2 == 1
        ui = u - TWO_PI * turn
        uin[i] = ui
        si = i * h - a * (psi[i] - mp)
        sval[i] = si
        cnt[j] += 1
        ss[j] += si
        sp[j] += ui
        sr[j] += r[i]
    for j in range(bins):
        if cnt[j] > 0:
            ss[j] /= cnt[j]
            sp[j] /= cnt[j]
            sr[j] /= cnt[j]
    # Local slope of s per bin (central, with the bins' mean positions), then the
    # residual of every sample about its bin's line: noise (and unsteadiness) only.
    slope = np.zeros(bins)
    for j in range(bins):
        jm = j - 1 if j > 0 else bins - 1
        jp = j + 1 if j < bins - 1 else 0
        pm = sp[jm] - (TWO_PI if j == 0 else 0.0)
        pp = sp[jp] + (TWO_PI if j == bins - 1 else 0.0)
        if cnt[jm] > 0 and cnt[jp] > 0 and pp > pm:
            slope[j] = (ss[jp] - ss[jm]) / (pp - pm)
    # Residual of every sample about its bin's line (the deterministic shape inside a
    # bin is the same in every turn), summed per bin separately for the odd turns and
    # for the second half of the window: even − odd measures the noise of the bin
    # means, early − late (also) any drift of the motion.
    res_odd = np.zeros(bins)
    cnt_odd = np.zeros(bins, np.intp)
    res_late = np.zeros(bins)
    cnt_late = np.zeros(bins, np.intp)
    res_all = np.zeros(bins)
    half = n // 2
    for i in range(n):
        j = b[i]
        d = sval[i] - (ss[j] + slope[j] * (uin[i] - sp[j]))
        res_all[j] += d
        if odd[i]:
            res_odd[j] += d
            cnt_odd[j] += 1
        if i >= half:
            res_late[j] += d
            cnt_late[j] += 1
    # A slightly wrong slope a (its least-squares estimate is biased by s itself)
    # shifts every bin alike between the parities and between the halves: remove the
    # mean difference, keep what differs from bin to bin.
    d_eo = np.zeros(bins)
    w_eo = np.zeros(bins)
    d_hl = np.zeros(bins)
    w_hl = np.zeros(bins)
    for j in range(bins):
        c = cnt[j]
        co = cnt_odd[j]
        ce = c - co
        if ce > 0 and co > 0:
            d_eo[j] = (res_all[j] - res_odd[j]) / ce - res_odd[j] / co
            w_eo[j] = ce * co / c
        cl = cnt_late[j]
        cf = c - cl
        if cf > 0 and cl > 0:
            d_hl[j] = (res_all[j] - res_late[j]) / cf - res_late[j] / cl
            w_hl[j] = cf * cl / c
    noise = np.empty(bins)
    drift = np.empty(bins)
    m1 = 0
    m2 = 0
    if w_eo.sum() > 0 and w_hl.sum() > 0:
        off_eo = np.dot(d_eo, w_eo) / w_eo.sum()
        off_hl = np.dot(d_hl, w_hl) / w_hl.sum()
        for j in range(bins):
            if w_eo[j] > 0:
                d = d_eo[j] - off_eo
                noise[m1] = d * d * w_eo[j]
                m1 += 1
            if w_hl[j] > 0:
                d = d_hl[j] - off_hl
                drift[m2] = d * d * w_hl[j]
                m2 += 1
    # s² per sample as the bin means see it (median of χ²₁ is 0.4549).
    s2_noise = np.median(noise[:m1]) / 0.4549364231195724 if m1 >= 8 else math.nan
    s2_drift = np.median(drift[:m2]) / 0.4549364231195724 if m2 >= 8 else math.nan
    return b, cnt, ss, sp, sr, a, s2_noise, s2_drift


@_jit
def _time_profile(pos, s, rbin, cnt, a, s2, s2_drift, omega, rd, sgn, sigma, k_sigma,
                  target_rel, smooth_bins, max_smooth_bins, noise_excess,
                  floor_rel):  # pragma: no cover
    """
    V_rel profile, time weights, band T1 and steadiness of a time fold (compiled).

    Nearly commensurate sampling (samples per ψ turn close to a ratio of small
    integers) leaves bins empty: the profile is built on the filled ones (their mean ψ
    positions form the grid) and interpolated onto all bins.  The difference of s spans
    ±m filled bins: as few as the noise allows (sharp stick edges), more while the band
    T1 would exceed target_rel · Ω Rd (its noise falls as 1/m), at most
    max_smooth_bins; a target of 0 fixes m = smooth_bins.
    Returns (ok, profile, dτ/dψ per bin, T1, steadiness ratio); ok is False when ψ
    does not advance monotonically.
    """
    bins = cnt.size
    nv = 0
    for j in range(bins):
        nv += cnt[j] > 0
    pv = np.empty(nv)
    sv = np.empty(nv)
    rv = np.empty(nv)
    cv = np.empty(nv)
    q = 0
    rsum = 0.0
    for j in range(bins):
        if cnt[j] > 0:
            pv[q] = pos[j]
            sv[q] = s[j]
            rv[q] = rbin[j]
            cv[q] = cnt[j]
            rsum += rbin[j]
            q += 1
    # Noise of s from the even/odd turns, never below what the probe noise explains
    # (σ_ψ = σ / R); steadiness: the halves differ by no more than the noise, and the
    # turns agree to within noise_excess times the probe noise.
    expected2 = (a * sigma / max(rsum / nv, 1e-12)) ** 2
    sig_s2 = max(s2, expected2)
    # Noise-free data still differ from turn to turn by where the samples fall in a
    # bin: the steadiness test allows 1e-3 of a bin's duration on top of the noise.
    expected2 += (1e-3 * a * TWO_PI / bins) ** 2
    r1 = math.sqrt(s2_drift / sig_s2) if math.isfinite(s2_drift) else math.inf
    r2 = math.sqrt(sig_s2 / expected2) / noise_excess if expected2 > 0 else math.inf
    ratio = max(r1, r2)
    target = target_rel * abs(omega) * rd
    if target <= 0:
        m = max(1, smooth_bins)
        m_max = m
    else:
        m = 1
        m_max = max(1, max_smooth_bins)
    dtau_v = np.empty(nv)
    prof_v = np.empty(nv)
    while True:
        ok = True
        acc = 0.0
        for i in range(nv):
            ip = i + m
            im = i - m
            pp = pv[ip % nv] + (TWO_PI if ip >= nv else 0.0)
            pm = pv[im % nv] - (TWO_PI if im < 0 else 0.0)
            dp = pp - pm
            d = a + (sv[ip % nv] - sv[im % nv]) / dp
            if not d > 0:
                ok = False
                break
            rate = 1.0 / d
            dtau_v[i] = d
            prof_v[i] = omega * rd + (omega - sgn * rate) * rv[i]
            sv_i = rv[i] * rate * rate * math.sqrt(
                sig_s2 * (1.0 / cv[ip % nv] + 1.0 / cv[im % nv])) / dp
            acc += sv_i * sv_i
        if not ok:
            return False, np.zeros(bins), np.ones(bins), math.nan, ratio
        # The band never falls below floor_rel · Ω Rd: the bin means carry a
        # deterministic error (the profile's curvature inside a bin, the sampling
        # pattern) that is the same in every turn, so the turns cannot measure it.
        t1 = max(k_sigma * math.sqrt(acc / nv), floor_rel * abs(omega) * rd)
        if t1 <= target or m >= m_max or 2 * (m + 1) + 2 > nv:
            break
        m += 1
    if nv == bins:
        return True, prof_v, dtau_v, t1, ratio
    prof = np.empty(bins)
    dtau = np.empty(bins)
    k = 0
    for j in range(bins):
        c = (j + 0.5) * (TWO_PI / bins)
        # circular linear interpolation on the filled bins' positions
        while k < nv and pv[k] < c:
            k += 1
        hi = k % nv
        lo = (k - 1) % nv
        plo = pv[lo] - (TWO_PI if k == 0 else 0.0)
        phi_ = pv[hi] + (TWO_PI if k == nv else 0.0)
        w = (c - plo) / (phi_ - plo) if phi_ > plo else 0.0
        prof[j] = prof_v[lo] + w * (prof_v[hi] - prof_v[lo])
        dtau[j] = dtau_v[lo] + w * (dtau_v[hi] - dtau_v[lo])
    return True, prof, dtau, t1, ratio


def fold_time_sticking(psi: np.ndarray, r: np.ndarray, h: float, omega: float, rd: float,
                       sigma: float, bins: int = 64, k_sigma: float = 4.0,
                       hysteresis: float = 3.0, level_ratio: float = 8.0,
                       departure_exponent: float = 1.5, smooth_bins: int = 2,
                       noise_excess: float = 10.0, target_rel: float = 0.005,
                       max_smooth_bins: int = 4, floor_rel: float = 2e-4
                       ) -> Optional[FoldedSticking]:
    """
    Sticking of a steady window from the time folded over ψ (no per-sample derivative).

    In a steady (period-1) motion ψ is a periodic function of time plus a drift, so the
    time of every sample folded over ψ, τ = a ψ + s(ψ), gives dτ/dψ = a + s'(ψ) on a
    grid far finer than the sample step (the samples of successive turns fall at
    different ψ: equivalent-time sampling), averaged before it is differentiated.
    Then ψ' = 1 / (dτ/dψ) and V_rel = Ω Rd + (Ω − ψ') R per bin; the stick intervals
    come from :func:`_fold_profile` as in :func:`fold_sticking`.

    Parameters
    ----------
    psi : numpy.ndarray
        Unwrapped ψ = θ − φ per sample [rad] (increasing or decreasing).
    r : numpy.ndarray
        R per sample.
    h : float
        Sample spacing in τ.
    omega : float
        Mean rotor speed Ω of the window.
    rd : float
        Rd.
    sigma : float
        Probe noise σ (nondimensional, per axis): sets the expected spread of ψ.
    bins, k_sigma, hysteresis, level_ratio, departure_exponent
        As in :func:`fold_sticking`.
    smooth_bins : int
        Half-width [bins] of the central difference of s when ``target_rel`` is 0.
    target_rel : float
        The half-width grows from 1 bin up to ``max_smooth_bins`` while the band T1
        exceeds target_rel · Ω Rd (noise-adaptive resolution); 0 fixes it at
        ``smooth_bins``.
    max_smooth_bins : int
        Largest adaptive half-width [bins].
    floor_rel : float
        Smallest band T1 as a fraction of Ω Rd (the profile's deterministic error).
    noise_excess : float
        How many times the spread the probe noise explains the turns may disagree
        (runout residuals, quantisation) before the window counts as unsteady; the
        ratio is scaled so that the steadiness limit applies to ``residual_ratio``.

    Returns
    -------
    FoldedSticking or None
        None when a bin is empty or ψ does not turn.  ``residual_ratio`` compares the
        early and the late half of the window with the noise (≈ 1 when steady).

    """
    psi = np.ascontiguousarray(psi, dtype=float)
    sgn = 1.0 if psi[-1] >= psi[0] else -1.0
    if sgn < 0:
        psi = -psi
    n = psi.size
    if n < 4 * bins or psi[-1] - psi[0] <= 0:
        return None
    b, cnt, s, pos, rbin, a, s2, s2_drift = _fold_time(
        psi, np.ascontiguousarray(r, dtype=float), float(h), int(bins))
    nv = int(np.count_nonzero(cnt))
    if nv < max(8, bins // 4) or not (a > 0) or not math.isfinite(s2):
        return None
    ok, prof, dtau, t1, ratio = _time_profile(
        pos, s, rbin, cnt, a, s2, s2_drift, float(omega), float(rd), float(sgn),
        float(sigma), float(k_sigma), float(target_rel), int(smooth_bins),
        int(max_smooth_bins), float(noise_excess), float(floor_rel))
    if not ok:
        return None  # ψ does not advance monotonically: not a steady rub
    cover, iv, crossings = _fold_profile(prof, t1, float(hysteresis), float(level_ratio),
                                         float(departure_exponent))
    intervals = [(lo, hi) for lo, hi in iv.tolist()]
    # Time weight of each bin: dτ/dψ (exact, whatever the sampling pattern).
    # (exactly 1 when every bin sticks, exactly 0 when none does)
    tau_rel = 1.0 if cover.min() >= 1.0 else min(1.0, max(
        0.0, float(np.dot(dtau, cover) / dtau.sum())))
    turns = float((psi[-1] - psi[0]) / TWO_PI)
    return FoldedSticking(prof, cnt, cover, intervals, tau_rel, len(intervals), crossings,
                          t1, ratio, turns, b, hysteresis * t1)
