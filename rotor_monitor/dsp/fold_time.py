"""
The compiled kernels of fold-time sticking (:func:`rotor_monitor.dsp.sticking.fold_time_sticking`).

The sample times are folded over ψ (equivalent-time sampling, :func:`_fold_time`), the
folded time's slope is differentiated into the per-bin ψ rate and V_rel profile with a
noise band (:func:`_time_profile`), and :func:`_fold_time_driver` runs both and the stick
intervals (:func:`rotor_monitor.dsp.folded_profile._fold_profile`) in one compiled call
for every window.
"""

import math

import numpy as np
from rotor_monitor.dsp.folded_profile import _fold_profile, _jit, _stick_mask, TWO_PI
from rotor_monitor.dsp.numpy_sums import _np_sum


@_jit
def _fold_time(psi, r, h, bins, psi_sum, psi_min, have_stats):  # pragma: no cover
    """
    Fold the sample times and radii over ψ (equivalent-time sampling).

    ψ (unwrapped, increasing) of sample i at τ_i = i h.  τ = a ψ + s(ψ) with a the
    least-squares slope (1 / mean ψ rate) and s periodic in ψ for a steady motion.
    Returns (bin of each sample, counts, mean s, mean ψ offset within the turn [rad],
    mean R per bin, a, the variance of s per sample seen by the bin means from the
    even/odd-turn difference, the same from the early/late-half difference).  With
    ``have_stats`` the sum Σ ψ (from 0.0, in sample order) and min ψ are given (the
    kinematics pass takes them on the way: a pass less here).
    """
    n = psi.size
    if have_stats:
        mp = psi_sum
        pmin = psi_min
    else:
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
    # A power-of-two bin count (the default 64) takes the floor division and the
    # parity by shifts and masks (equal to // and % for any sign): a 64-bit integer
    # division per sample was a third of this pass.
    shift = -1
    if bins & (bins - 1) == 0:
        shift = 0
        while (1 << shift) < bins:
            shift += 1
    for i in range(n):
        u = psi[i] - base
        q = int(u * scale)
        if shift >= 0:
            turn = q >> shift
        else:
            turn = q // bins
        j = q - turn * bins
        b[i] = j
        odd[i] = (turn & 1) == 1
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


@_jit
def _sticking_plateau(prof, t1, level):  # pragma: no cover - compiled
    """
    Return the level of the profile's sticking plateau within ±level of 0 (0.0: none).

    In a stick V_rel is exactly 0, and the profile is flat there.  A common error g of
    the probes' scale factor (or of the stated e) scales every measured radius by 1 + g,
    which turns the profile V = ΩRd + (Ω − ψ')R into (1 + g) V − g ΩRd: the plateau
    moves to −g ΩRd, outside the band T1 about 0 once g exceeds T1 / ΩRd (0.1 % and
    less on clean data), and the sticks would vanish.  The plateau is the level
    with the most bins inside ±T1 of it, among the bins' own values within ±level; it
    is taken (and then refined to the mean of those bins) only when it holds more than
    twice the bins of the band about 0, and two more: the band about 0 then misses most
    of the plateau.  A plateau at 0 is left as it is, even a short one whose slow
    departure ramp puts a few more bins near some level just above 0.
    """
    bins = prof.size
    n0 = 0
    for k in range(bins):
        n0 += abs(prof[k]) <= t1
    best = 0.0
    best_n = n0
    for j in range(bins):
        c = prof[j]
        if not abs(c) <= level:
            continue
        nc = 0
        for k in range(bins):
            nc += abs(prof[k] - c) <= t1
        if nc > best_n or (nc == best_n and abs(c) < abs(best)):
            best = c
            best_n = nc
    if best_n < 2 * n0 + 2:
        return 0.0
    acc = 0.0
    m = 0
    for k in range(bins):
        if abs(prof[k] - best) <= t1:
            acc += prof[k]
            m += 1
    return acc / m


@_jit
def _unscale(v, c, roll):  # pragma: no cover - compiled
    """
    Return V_rel (a profile or samples) with a sticking plateau at c mapped back to 0.

    A common scale error g of the radii turns V into (1 + g) V − g Ω Rd, which puts the
    sticks at c = −g Ω Rd (``roll`` = Ω Rd); the exact inverse is (V − c) / (1 − c / Ω Rd).
    Used by the folded estimator (in its driver) and the per-sample one alike.
    """
    return (v - c) / (1.0 - c / roll)


@_jit
def _tau_rel(dtau, cover, all_stuck):  # pragma: no cover - compiled
    """
    Return the sticking fraction: the bins' cover weighted by their time dτ/dψ.

    Exact, whatever the sampling pattern; exactly 1 when every bin sticks and exactly
    0 when none does.  The same operations as numpy's ``min(1.0, max(0.0, float(
    np.dot(dtau, cover) / dtau.sum())))`` (numba's ``np.dot`` calls the same BLAS dot,
    :func:`_np_sum` is numpy's sum), with Python's min/max order.
    """
    if all_stuck:
        return 1.0
    v = np.dot(dtau, cover) / _np_sum(dtau)
    m = v if v > 0.0 else 0.0
    return m if m < 1.0 else 1.0


@_jit
def _no_fold():  # pragma: no cover - compiled
    """Return :func:`_fold_time_driver`'s result without an estimate (ok False, empty)."""
    e_i = np.empty(0, np.intp)
    return (False, e_i, e_i, np.empty((3, 0)), math.nan, math.nan, np.empty((0, 2)), 0, False,
            math.nan, np.empty(0, np.bool_), 0.0, 0.0)


@_jit
def _fold_time_driver(psi, r, h, omega, rd, sigma, bins, k_sigma, hysteresis, level_ratio,
                      departure_exponent, smooth_bins, noise_excess, target_rel,
                      max_smooth_bins, floor_rel, scale_tolerance, psi_sum, psi_min,
                      have_stats):  # pragma: no cover
    """
    Run :func:`fold_time_sticking` up to its numpy reductions in one compiled call.

    :func:`_fold_time`, :func:`_time_profile`, the scale correction of
    :func:`_sticking_plateau`, :func:`_fold_profile` and the per-sample stick mask, with
    the checks between them.  Returns (ok, bin of each sample, counts, the profile, dτ/dψ
    per bin and the cover as the rows of one (3, bins) array (each array handed back to
    Python costs ~0.5 µs), T1, steadiness ratio, intervals, crossings, whether every bin
    is fully stuck, turns, stick mask, the scale error g the plateau showed, τ_rel
    (:func:`_tau_rel`)); ok False: no estimate (None).  ``have_stats``: Σ ψ and min ψ of
    the samples are given (see :func:`_fold_time`; used only for an increasing ψ).
    """
    n = psi.size
    sgn = 1.0 if psi[n - 1] >= psi[0] else -1.0
    if sgn < 0:
        psi = -psi
        have_stats = False
    if n < 4 * bins or psi[n - 1] - psi[0] <= 0:
        return _no_fold()
    b, cnt, s, pos, rbin, a, s2, s2_drift = _fold_time(psi, r, h, bins, psi_sum, psi_min,
                                                       have_stats)
    nv = 0
    for j in range(bins):
        nv += cnt[j] != 0
    if nv < max(8, bins // 4) or not (a > 0) or not math.isfinite(s2):
        return _no_fold()
    ok, prof, dtau, t1, ratio = _time_profile(
        pos, s, rbin, cnt, a, s2, s2_drift, omega, rd, sgn, sigma, k_sigma, target_rel,
        smooth_bins, max_smooth_bins, noise_excess, floor_rel)
    if not ok:  # ψ does not advance monotonically: not a steady rub
        return _no_fold()
    # The sticks' plateau off 0 (a scale error within the tolerance): the profile is
    # mapped back, V = (V_meas − c) / (1 − c / ΩRd), exact for a common scale error.
    roll = omega * rd
    c = _sticking_plateau(prof, t1, scale_tolerance * abs(roll)) if scale_tolerance > 0 \
        else 0.0
    if c != 0.0:
        prof = _unscale(prof, c, roll)
    cover, iv, crossings = _fold_profile(prof, t1, hysteresis, level_ratio,
                                         departure_exponent)
    all_stuck = True
    for j in range(bins):
        if not cover[j] >= 1.0:
            all_stuck = False
    turns = (psi[n - 1] - psi[0]) / TWO_PI
    rows = np.empty((3, bins))
    rows[0] = prof
    rows[1] = dtau
    rows[2] = cover
    return (True, b, cnt, rows, t1, ratio, iv, crossings, all_stuck, turns,
            _stick_mask(cover, b), -c / roll if c != 0.0 else 0.0,
            _tau_rel(rows[1], rows[2], all_stuck))
