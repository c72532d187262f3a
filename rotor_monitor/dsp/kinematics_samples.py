"""
The per-sample arithmetic of the contact kinematics, and the stick-run masks.

:class:`rotor_monitor.dsp.kinematics.KinematicsEstimator` calls the compiled kernels
here (the angles' pass, the slope fit's span, the whole per-sample pass) and the run
cleaning and crossing count of the ``'threshold'`` sticking estimator; :func:`unwrap` is
the plain numpy counterpart of the angles' unwrapping.  The kernels they call live in
:mod:`~rotor_monitor.dsp.angle_steps` (the whirl angle's steps),
:mod:`~rotor_monitor.dsp.noise` (the noise σ from fourth differences) and
:mod:`~rotor_monitor.dsp.numpy_sums` (numpy's pairwise sum, compiled).
"""

from __future__ import annotations

import math
from typing import Tuple

import numba as nb
import numpy as np

from rotor_monitor.dsp.angle_steps import _angle_steps
from rotor_monitor.dsp.noise import _mad4
from rotor_monitor.dsp.numpy_sums import _np_sum


TWO_PI = 2.0 * math.pi

# The per-sample arithmetic of a window, compiled into one pass: the same scalar
# operations in the same order as the numpy expressions they replace (no fast-math, so
# no reassociation or fused multiply-adds), hence bit-identical results.  Reductions
# whose numpy order (pairwise sums, BLAS dots) matters for the results stay in numpy.
_jit = nb.njit(cache=True, nogil=True)
_INV_TWO_PI = 1.0 / TWO_PI

#: The rows of the per-sample array of :func:`_per_sample_span`.
_ROWS = ('omega', 'r', 'dphi', 'vrel', 'psi', 'r_raw')


@_jit
def _angles(th, xy, psi, cum):  # pragma: no cover - compiled
    """
    Return the whirl angle's and θ's wrapped steps; fill ψ and the running sum of φ's.

    The steps of φ come from consecutive samples (:func:`_angle_steps`, float64, one
    vectorised pass), φ itself only at the first sample.  The running sums (Σ dθ, Σ dφ
    into ``cum``, and the unwrapped ψ = θ − φ into ``psi``) are sequential chains of
    additions in a second pass.  Returns (dth, dphi_steps, Σ dth, Σ dphi_steps, Σ ψ,
    min ψ) (the last two in sample order, as the time fold takes them); ``cum[i]`` = Σ
    of the first i steps of φ.
    """
    n = th.size
    dth = np.empty(n - 1)
    dps = np.empty(n - 1)
    _angle_steps(xy, dps)
    s_th = 0.0
    s_ps = 0.0
    p = th[0] - math.atan2(xy[1, 0], xy[0, 0])
    psi[0] = p
    p_sum = 0.0 + p
    p_min = p
    cum[0] = 0.0
    for i in range(n - 1):
        d = th[i + 1] - th[i]
        d -= TWO_PI * np.rint(d * _INV_TWO_PI)
        dth[i] = d
        s_th += d
        e = dps[i]
        s_ps += e
        cum[i + 1] = s_ps
        # ψ = θ − φ, unwrapped (from the wrapped steps of both angles).
        p = p + d - e
        psi[i + 1] = p
        p_sum += p
        if p < p_min:
            p_min = p
    return dth, dps, s_th, s_ps, p_sum, p_min


@_jit
def _per_sample_span(xs, ys, dth, dps, cum, k, h, rd, r0, rows):  # pragma: no cover
    """
    Fill the per-sample kinematics of one window with a derivative half-span k.

    φ' is the least-squares slope of the unwrapped whirl angle over the 2k + 1 samples
    centred on each sample (a first-order Savitzky–Golay derivative of the angle, which
    is nearly linear in time: no bias from the whirl itself, only from its
    modulation), R the mean radius over the same samples; the span shrinks
    symmetrically at the window's ends (one-sided steps at the first and last sample).
    ``cum`` is the running sum of the steps of φ (:func:`_angles`).  Fills the rows
    omega, r, dphi, vrel and raw R of ``rows`` (a (6, n) array, rows in the order of
    :data:`_ROWS`; ψ is filled by :func:`_angles`: one array to hand back to Python
    instead of six, each returned array costs ~0.5 µs).  Returns (contact, n_contact,
    finite, mean φ'², mean Ω, mean V_rel, min R, max R, mean R as numpy's
    ``np.add.reduce(r) / n``).
    """
    n = xs.size
    omega = rows[0]
    r = rows[1]
    dphi = rows[2]
    vrel = rows[3]
    rraw = rows[5]
    for i in range(n):
        rraw[i] = math.sqrt(xs[i] * xs[i] + ys[i] * ys[i])
    contact = np.empty(n, np.bool_)
    half_h = 0.5 / h
    # The samples with the full span (k <= i < n - k) share the fit's denominator and
    # need no end handling.  Their sums over the span are accumulated one offset j at a
    # time over all of them (the same additions, in the same order j = 1 ... k, as a
    # sum per sample), so that every pass here is a loop over independent samples that
    # the compiler vectorises; the running sums follow in one sequential pass below.
    den_k = h * (k * (k + 1) * (2 * k + 1) / 3.0)
    w_k = float(2 * k + 1)
    lo = min(k, n)
    hi = max(n - k, lo)
    # (Views from the first interior sample: indices counted from 0 need no check for
    # negative indices, which would keep the loops scalar.)
    m = hi - lo
    num_v = dphi[lo:hi]
    rs_v = r[lo:hi]
    raw_v = rraw[lo:hi]
    for q in range(m):
        num_v[q] = 0.0
        rs_v[q] = raw_v[q]
    for j in range(1, k + 1):
        cp = cum[lo + j:hi + j]
        cm = cum[lo - j:hi - j]
        rp = rraw[lo + j:hi + j]
        rm = rraw[lo - j:hi - j]
        for q in range(m):
            num_v[q] += j * (cp[q] - cm[q])
            rs_v[q] += rp[q] + rm[q]
    if m > 0:
        d_prev = dth[lo - 1:hi - 1]
        d_next = dth[lo:hi]
        om_v = omega[lo:hi]
        v_v = vrel[lo:hi]
        c_v = contact[lo:hi]
        for q in range(m):
            om = (d_prev[q] + d_next[q]) * half_h
            d = num_v[q] / den_k
            rs = rs_v[q] / w_k
            om_v[q] = om
            num_v[q] = d
            rs_v[q] = rs
            v_v[q] = om * rd + d * rs
            c_v[q] = rs >= r0
    # The samples near the ends (i < lo, i >= hi): the span shrinks.
    for e in range(lo + n - hi):
        i = e if e < lo else hi + (e - lo)
        if i == 0:
            om = dth[0] / h
        elif i == n - 1:
            om = dth[n - 2] / h
        else:
            om = (dth[i - 1] + dth[i]) * half_h
        kk = k
        if i < kk:
            kk = i
        if n - 1 - i < kk:
            kk = n - 1 - i
        if kk == 0:
            d = (dps[0] if i == 0 else dps[n - 2]) / h
            rs = rraw[i]
        else:
            num = 0.0
            rs = rraw[i]
            for j in range(1, kk + 1):
                num += j * (cum[i + j] - cum[i - j])
                rs += rraw[i + j] + rraw[i - j]
            d = num / (h * (kk * (kk + 1) * (2 * kk + 1) / 3.0))
            rs /= 2 * kk + 1
        omega[i] = om
        dphi[i] = d
        r[i] = rs
        vrel[i] = om * rd + d * rs
        contact[i] = rs >= r0
    # The running sums and the extremes of R, in sample order.
    n_contact = 0
    r_sum = 0.0
    v_sum = 0.0
    om_sum = 0.0
    d2 = 0.0
    r_min = r[0]
    r_max = r[0]
    for i in range(n):
        d = dphi[i]
        d2 += d * d
        n_contact += contact[i]
        ri = r[i]
        r_sum += ri
        v_sum += vrel[i]
        om_sum += omega[i]
        if i > 0:
            if ri < r_min:
                r_min = ri
            elif ri > r_max:
                r_max = ri
    finite = math.isfinite(r_sum) and math.isfinite(v_sum)
    return (contact, n_contact, finite, d2 / n, om_sum / n, v_sum / n, r_min, r_max,
            _np_sum(r) / n)


@_jit
def _half_span(psi_rate, span_bins, fold_bins, h, max_half_span):  # pragma: no cover
    """
    Return the adaptive slope-fit half-span k for a mean ψ rate (compiled).

    See :meth:`rotor_monitor.dsp.kinematics.KinematicsEstimator.half_span`.
    """
    rate = max(abs(psi_rate), 1.0) if math.isfinite(psi_rate) else 1.0
    k = int(np.rint(span_bins * math.pi / (fold_bins * rate * h)))
    return min(max(k, 1), max_half_span)


@_jit
def _kinematics_pass(th, xy, h, rd, r0, fixed_k, span_bins, fold_bins, max_half_span,
                     stride):  # pragma: no cover - compiled
    """
    Run the per-sample kinematics of one window in one compiled call.

    The whirl angle φ and its steps (:func:`_angles`), the half-span of
    :meth:`rotor_monitor.dsp.kinematics.KinematicsEstimator.half_span` (``fixed_k`` ≥ 1
    fixes it), :func:`_per_sample_span` and the MAD of the fourth differences of X and
    Y (:func:`_mad4`, every ``stride``-th).  Returns (k, Σ dθ, Σ dφ, (the (6, n)
    per-sample rows, then the outputs of :func:`_per_sample_span`), MAD4 of X, MAD4 of
    Y, min R, max R, mean R (numpy's sum), Σ ψ and min ψ (in sample order)).
    """
    n = th.size
    rows = np.empty((6, n))
    cum = np.empty(n)
    dth, dps, s_th, swept, psi_sum, psi_min = _angles(th, xy, rows[4], cum)
    if fixed_k >= 1:
        k = fixed_k
    else:
        duration = (n - 1) * h
        k = _half_span((s_th - swept) / duration if duration > 0 else math.nan, span_bins,
                       fold_bins, h, max_half_span)
    (contact, n_contact, finite, d2, om_mean, v_mean, r_min, r_max,
     r_mean) = _per_sample_span(xy[0], xy[1], dth, dps, cum, k, h, rd, r0, rows)
    mad = _mad4(xy, stride) if n >= 5 else np.zeros(2)
    return (k, s_th, swept, (rows, contact, n_contact, finite, d2, om_mean, v_mean),
            mad[0], mad[1], r_min, r_max, r_mean, psi_sum, psi_min)


def unwrap(p: np.ndarray) -> np.ndarray:
    """
    Unwrap an angle sequence (like numpy.unwrap with the default period 2π, but faster).

    Steps larger than π are taken as wraps of ±2π.
    """
    p = np.asarray(p, dtype=float)
    d = np.diff(p)
    d -= TWO_PI * np.round(d * (1.0 / TWO_PI))
    out = np.empty_like(p)
    out[0] = p[0]
    np.cumsum(d, out=out[1:])
    out[1:] += p[0]
    return out


def _runs(mask: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Start and end (exclusive) indices of the runs of True in a 1-D bool array."""
    d = np.diff(np.concatenate(([0], mask.view(np.int8), [0])))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def clean_runs(mask: np.ndarray, min_true: int, min_false: int) -> np.ndarray:
    """
    Fill short False gaps between True runs, then drop short True runs.

    Gaps shorter than ``min_false`` samples are filled, then True runs shorter than
    ``min_true`` are dropped.  Gaps at the ends of the array are kept.
    """
    mask = np.asarray(mask, dtype=bool).copy()
    if mask.size == 0:
        return mask
    if min_false > 1:
        starts, ends = _runs(~mask)
        for s, e in zip(starts, ends):
            if s > 0 and e < mask.size and e - s < min_false:
                mask[s:e] = True
    if min_true > 1:
        starts, ends = _runs(mask)
        for s, e in zip(starts, ends):
            if e - s < min_true:
                mask[s:e] = False
    return mask


def count_crossings(vrel: np.ndarray, band: float, stick: np.ndarray,
                    valid: np.ndarray) -> int:
    """
    Count zero crossings of V_rel that do not stick.

    A crossing is a change between V_rel > band and V_rel < −band with only samples
    inside the band (not sticking) between; passing through a stick run, or out of
    contact (``valid`` False), does not count.
    """
    lab = np.where(stick | ~valid, 2, np.where(vrel > band, 1, np.where(vrel < -band, -1, 0)))
    seq = lab[lab != 0]
    if seq.size < 2:
        return 0
    a, b = seq[:-1], seq[1:]
    return int(np.count_nonzero((a * b) == -1))


def sample_plateau(v: np.ndarray, band: float, level: float, min_gain: int) -> float:
    """
    Return the level of the samples' sticking plateau within ±level of 0 (0.0: none).

    The per-sample counterpart of the folded estimator's plateau (see
    :func:`rotor_monitor.dsp.fold_time._sticking_plateau`): the level c with the most
    samples of V_rel within ±band of it, among the samples' own values within ±level,
    taken (as the mean of those samples) only when it holds ``min_gain`` samples more
    than the band about 0 (the per-sample band is wide, k σ_V of single samples, and
    overlaps a displaced plateau: the folded estimator's stricter test would refuse it).

    Parameters
    ----------
    v : numpy.ndarray
        V_rel of the contact samples.
    band : float
        Half-width of the stick band.
    level : float
        Largest |c| (the scale tolerance · Ω Rd).
    min_gain : int
        Samples the plateau must hold beyond those of the band about 0.

    Returns
    -------
    float
        The plateau's level c, or 0.0.

    """
    if not (band > 0 and level > 0) or v.size == 0:
        return 0.0
    s = np.sort(v)
    lo = int(np.searchsorted(s, -level, side='left'))
    hi = int(np.searchsorted(s, level, side='right'))
    if hi <= lo:
        return 0.0
    cand = s[lo:hi]
    counts = np.searchsorted(s, cand + band, side='right') - np.searchsorted(
        s, cand - band, side='left')
    n0 = int(np.searchsorted(s, band, side='right') - np.searchsorted(s, -band, side='left'))
    best = int(counts.max())
    if best < n0 + min_gain:
        return 0.0
    tops = cand[counts == best]
    c = float(tops[np.argmin(np.abs(tops))])
    inside = s[(s >= c - band) & (s <= c + band)]
    return float(inside.mean())
