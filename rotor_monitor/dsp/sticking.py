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

import math
from typing import Optional, Tuple

import numpy as np
from rotor_monitor.dsp.fold_time import _fold_time_driver
from rotor_monitor.dsp.folded_profile import (_bin_noise, _bin_profile, _fold_profile,
                                              FoldedSticking, TWO_PI)

#: Default second level T2 / T1 of :func:`fold_time_sticking`.
LEVEL_RATIO = 8.0
#: Default smallest band T1 / (Ω Rd) of :func:`fold_time_sticking`.
FLOOR_REL = 2e-4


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


def _fold_time_checked(psi: np.ndarray, r: np.ndarray, h: float, omega: float, rd: float,
                       sigma: float, bins: int, k_sigma: float, hysteresis: float,
                       level_ratio: float, departure_exponent: float, smooth_bins: int,
                       noise_excess: float, target_rel: float, max_smooth_bins: int,
                       floor_rel: float, scale_tolerance: float, psi_sum: float,
                       psi_min: float, have_stats: bool = True
                       ) -> Tuple[Optional[FoldedSticking], Optional[np.ndarray]]:
    """
    Run :func:`fold_time_sticking` (and its stick mask) on arguments of their types.

    C-contiguous float64 arrays, Python floats and ints (the kinematics' own values):
    the conversions cost ~2 µs a window.  ``psi_sum`` and ``psi_min``: Σ ψ (from 0.0,
    in sample order) and min ψ, which the kinematics pass takes on the way
    (``have_stats`` False: not given, the fold takes them).
    """
    (ok, b, cnt, rows, t1, ratio, iv, crossings, all_stuck, turns, stick, scale_error,
     tau_rel) = _fold_time_driver(psi, r, h, omega, rd, sigma, bins, k_sigma, hysteresis,
                                  level_ratio, departure_exponent, smooth_bins,
                                  noise_excess, target_rel, max_smooth_bins, floor_rel,
                                  scale_tolerance, psi_sum, psi_min, have_stats)
    if not ok:
        return None, None
    intervals = [(lo, hi) for lo, hi in iv.tolist()]
    limit = hysteresis * t1
    if all_stuck and scale_tolerance > 0:
        # Every bin on the plateau: a constant slip within the scale tolerance of 0
        # would read the same (only sticks between slips show where 0 is).
        limit = max(limit, scale_tolerance * abs(omega) * rd)
    # (the profile and the cover: rows of one array, see _fold_time_driver)
    return FoldedSticking(rows[0], cnt, rows[2], intervals, tau_rel, len(intervals),
                          crossings, t1, ratio, turns, b, limit, scale_error), stick


def fold_time_sticking(psi: np.ndarray, r: np.ndarray, h: float, omega: float, rd: float,
                       sigma: float, bins: int = 64, k_sigma: float = 4.0,
                       hysteresis: float = 3.0, level_ratio: float = LEVEL_RATIO,
                       departure_exponent: float = 1.5, smooth_bins: int = 2,
                       noise_excess: float = 10.0, target_rel: float = 0.005,
                       max_smooth_bins: int = 4, floor_rel: float = FLOOR_REL,
                       scale_tolerance: float = 0.0) -> Optional[FoldedSticking]:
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
    scale_tolerance : float
        Relative uncertainty of the radii's scale (the probes' scale factor, the
        stated e): a sticking plateau up to scale_tolerance · Ω Rd off 0 is taken as
        the sticks and the profile mapped back (exact for a common scale error; the
        error seen is ``scale_error``); 0 keeps the plateau at 0.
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
    return _fold_time_checked(
        np.ascontiguousarray(psi, dtype=float), np.ascontiguousarray(r, dtype=float),
        float(h), float(omega), float(rd), float(sigma), int(bins), float(k_sigma),
        float(hysteresis), float(level_ratio), float(departure_exponent), int(smooth_bins),
        float(noise_excess), float(target_rel), int(max_smooth_bins), float(floor_rel),
        float(scale_tolerance), 0.0, 0.0, False)[0]
