"""
The convergence tests of the steady-state criterion, and the window statistics they judge.

Each test (:func:`_relative_period`, :func:`_section`, :func:`_stationary`,
:func:`_statistical`) judges the stretch of a run that reaches the present and returns a
:class:`_Verdict`; :func:`rotor_monitor.core.steady.classify` stops on the first that
passes.  The criterion is described in :mod:`rotor_monitor.core.steady`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Dict, Optional, Tuple

import numpy as np

from rotor_monitor.core import engine as eng
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import regime_from_stats
from rotor_monitor.core.run_record import (CK_DPHI, CK_DR, CK_INT_R, CK_INT_VREL, CK_MODE,
                                           CK_PHI, CK_R, CK_T, EV_T, RunRecord)

#: Fewest cycles (groups of k periods or returns) in a converged stretch.
MIN_CYCLES = 8
#: The stretch is at least this fraction of the elapsed time.
STRETCH = 0.25
#: Floor of the scale of τ_rel, contact fraction and φ' in the relative tolerance.
FLOOR = 1e-3
#: Blocks of the statistical test.
BLOCKS = 8


@dataclass
class _Verdict:
    """Outcome of one test: the statistics when it passed, else how far it missed."""

    stats: Optional[Dict[str, Any]] = None
    k: int = 0
    miss: float = math.inf
    detail: str = ''


_SCALED = ('tau_rel', 'contact_fraction', 'whirl', 'dphi')


def _closer(best: _Verdict, k: int, miss: float, detail: str) -> _Verdict:
    """Return the verdict that missed by less: ``best`` or this one."""
    return _Verdict(k=k, miss=miss, detail=detail) if miss < best.miss else best


def _ratio(num: float, den: float) -> float:
    """Return num / den as a miss ratio: 0 / 0 is 0, x / 0 is inf, NaN is inf."""
    if den > 0:
        r = num / den
    else:
        r = 0.0 if num == 0 else math.inf
    return math.inf if math.isnan(r) else r


def _spread(q: Dict[str, np.ndarray], tol: float) -> Tuple[float, str]:
    """Largest spread over the cycles relative to its tolerance, and which quantity."""
    worst, name = 0.0, ''
    for key, v in q.items():
        # np.mean and np.ptp written out as the reductions they are (the same floats):
        # on these short arrays the wrappers cost more than the arithmetic, and the
        # convergence tests run after every chunk of every core run.
        scale = float(np.add.reduce(np.abs(v))) / v.size
        if key in _SCALED:
            scale = max(scale, FLOOR)
        ratio = _ratio(float(v.max() - v.min()), tol * scale)
        if ratio > worst:
            worst, name = ratio, key
    return worst, name


def _fraction(value: float, changes: float) -> float:
    """
    Return a fraction of time, exact 0 or 1 when no event changed the state it counts.

    Durations summed between events can leave 1 − 1e-16; without a change the fraction
    is 0 or 1 by construction.
    """
    return float(round(value)) if changes == 0 else float(value)


def _finish(stats: Dict[str, Any], regime_tol: float) -> Dict[str, Any]:
    """Name the regime of window statistics (crossings, vrel and separations consumed)."""
    n_cross = stats.pop('_crossings_total')
    vrel = stats.pop('_vrel')
    stats['regime'] = regime_from_stats(stats['contact_fraction'], stats['tau_rel'],
                                        int(round(n_cross)), vrel, one_tol=regime_tol).value
    return stats


def _group_count(lengths: np.ndarray, span: float) -> int:
    """Count groups back from the last until they cover ``span`` (at least MIN_CYCLES)."""
    covered = np.cumsum(lengths[::-1])
    return max(MIN_CYCLES, int(np.searchsorted(covered, span)) + 1)


def _period_may_pass(pr: np.ndarray, tol: float) -> bool:
    """
    Whether some k of :func:`_relative_period` could pass; False only when none can.

    For every k at once: the lengths of the last two groups of k periods, both in the
    stretch, agree to ``tol`` times the mean group length, which is at most k times the
    longest period.  A bound of the test's own floats (max − min over a superset is no
    smaller; the margins cover the rounding of the sums and of the mean).
    """
    n = len(pr)
    kmax = min(4, n // MIN_CYCLES)
    if kmax < 1:
        return False   # the test's loop stops at k = 1
    t = pr[:, eng.PR_T]
    big = float(np.abs(t).max())
    if not math.isfinite(big):
        return True    # no shortcut
    ks = np.arange(1, kmax + 1)
    c = np.cumsum(t[n - 2 * kmax:][::-1])   # lengths of the last 1, 2, ... periods
    last = c[ks - 1]
    prev = c[2 * ks - 1] - last
    # The sums here and the test's may round apart by a few ulps of k x big, whatever tol.
    slack = (tol * (1.0 + 1e-6) + 1e-13) * ks * big
    return bool(np.any(np.abs(last - prev) <= slack))


def _relative_period(rec: RunRecord, t_now: float, tol: float, regime_tol: float,
                     explain: bool = True) -> _Verdict:
    pr = rec.periods.rows
    n = len(pr)
    best = _Verdict(detail=f'{n} relative-angle periods')
    if not explain and not _period_may_pass(pr, tol):
        return best   # no k can pass (how far they miss is not asked for)
    for k in (1, 2, 3, 4):
        m = n // k
        if m < MIN_CYCLES:
            break
        g = pr[n - m * k:].reshape(m, k, pr.shape[1])
        lengths = g[:, :, eng.PR_T].sum(axis=1)
        ng = _group_count(lengths, STRETCH * t_now)
        if ng > m:
            continue
        sel = g[m - ng:]
        w = sel[:, :, eng.PR_T]
        if t_now - sel[-1, -1, eng.PR_TEND] > 2.0 * w.max():
            return _Verdict(detail='relative-angle periods stopped completing '
                                   f'at τ = {sel[-1, -1, eng.PR_TEND]:.6g}')
        tot = w.sum(axis=1)
        if not explain and _spread({'T': tot}, tol)[0] > 1.0:
            continue   # fails on the period lengths alone (how far is not asked for)

        def mean_of(col: int, sel=sel, w=w, tot=tot) -> np.ndarray:
            return (sel[:, :, col] * w).sum(axis=1) / tot

        q = {'T': tot, 'tau_rel': mean_of(eng.PR_TAU_REL),
             'contact_fraction': mean_of(eng.PR_CONTACT), 'r_mean': mean_of(eng.PR_RMEAN),
             'whirl': mean_of(eng.PR_DPHI)}
        ratio, name = _spread(q, tol)
        if ratio > 1.0:
            best = _closer(best, k, ratio, f'relative-angle periods still drift ({name} spread '
                                           f'{ratio:.2g} × tol over {ng * k} periods, k = {k})')
            continue
        flat = sel.reshape(-1, pr.shape[1])
        wf = flat[:, eng.PR_T]
        total = float(wf.sum())
        contact_time = float((flat[:, eng.PR_CONTACT] * wf).sum())
        vrel = float((flat[:, eng.PR_VREL] * flat[:, eng.PR_CONTACT] * wf).sum()
                     / contact_time) if contact_time > 0 else 0.0
        n_sep = float(flat[:, eng.PR_NSEP].sum())
        stats = {
            'tau_rel': float((flat[:, eng.PR_TAU_REL] * wf).sum() / total),
            'whirl_frequency': float((flat[:, eng.PR_DPHI] * wf).sum() / total),
            'mean_radius': float((flat[:, eng.PR_RMEAN] * wf).sum() / total),
            'r_min': float(flat[:, eng.PR_RMIN].min()),
            'r_max': float(flat[:, eng.PR_RMAX].max()),
            'contact_fraction': _fraction(contact_time / total, n_sep),
            'period': total / len(flat),
            'crossings': float(flat[:, eng.PR_NCROSS].sum() / len(flat)),
            'stretch': total, '_vrel': vrel,
            '_crossings_total': float(flat[:, eng.PR_NCROSS].sum()),
        }
        return _Verdict(_finish(stats, regime_tol), k, ratio, (
            f'relative-angle period (k = {k}) repeats to {ratio:.2g} × tol over '
            f'{ng * k} periods'))
    return best


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _window_stats(rec: RunRecord, a: np.ndarray, b: np.ndarray, regime_tol: float
                  ) -> Dict[str, Any]:
    """Exact statistics of [a, b] from two rows with time, ∫R, ∫V_rel and φ columns."""
    w = rec.window(a[0], b[0], (a[1], b[1]), (a[2], b[2]), (a[3], b[3]))
    span = float(w['T'][0])
    se = rec.sections.rows
    inside = (se[:, eng.SE_T] >= a[0]) & (se[:, eng.SE_T] <= b[0])
    ck = rec.checkpoints.rows
    ck_in = (ck[:, CK_T] >= a[0]) & (ck[:, CK_T] <= b[0])
    radii = np.concatenate([se[inside, eng.SE_R], ck[ck_in, CK_R]])
    n_max = int((inside & (se[:, eng.SE_KIND] > 0)).sum())
    n_cross = float(w['crossings'][0])
    stats = {
        'tau_rel': _fraction(float(w['tau_rel'][0]), float(w['events'][0])),
        'whirl_frequency': float(w['whirl'][0]), 'mean_radius': float(w['r_mean'][0]),
        'r_min': float(radii.min()) if len(radii) else math.nan,
        'r_max': float(radii.max()) if len(radii) else math.nan,
        'contact_fraction': _fraction(float(w['contact_fraction'][0]),
                                      float(w['contact_changes'][0])),
        'period': None, 'crossings': n_cross / max(n_max, 1), 'stretch': span,
        '_vrel': float(w['vrel_mean'][0]), '_crossings_total': n_cross,
    }
    return _finish(stats, regime_tol)


def _section_cols(rows: np.ndarray) -> np.ndarray:
    """Columns time, ∫R, ∫V_rel, φ of section rows, transposed (4 × n)."""
    return rows[:, [eng.SE_T, eng.SE_Q5, eng.SE_Q6, eng.SE_PHI]].T


def _section_may_pass(se: np.ndarray, mx: np.ndarray, tol: float) -> bool:
    """
    Whether some k of :func:`_section` could pass; False only when none can.

    Three conditions of the test, for every k at once: the last return (the rows from
    maximum n − 1 − k to maximum n − 1) is no decaying oscillation; the R of those two
    maxima, both points of the k-th section, agree to ``tol`` times the mean |R| of the
    points, which is at most the largest |R| of all maxima; and so do their ψ as the
    test scales it (values in [0, 2), so their mean is below 2).  All are bounds of the
    test's own floats (max − min over a superset is no smaller; the margin covers the
    rounding of the mean), so a run ends on the same chunk with the same result; the
    test itself runs on the chunks that pass these.
    """
    n = len(mx)
    kmax = min(8, (n - 1) // MIN_CYCLES)
    if kmax < 1:
        return False   # the test's loop stops at k = 1
    r_mx = mx[:, eng.SE_R]
    big = float(np.abs(r_mx).max())
    if not math.isfinite(big):
        return True    # no shortcut
    ks = np.arange(1, kmax + 1)
    ends = mx[n - 1 - ks]
    margin = tol * (1.0 + 1e-6)
    close = np.abs(r_mx[n - 1] - ends[:, eng.SE_R]) <= margin * big
    # ψ of the points as the test scales it (the last point's is exactly 1, all in [0, 2)).
    psi = _wrap(ends[:, eng.SE_PSI] - mx[n - 1, eng.SE_PSI]) / math.pi + 1.0
    close &= np.abs(psi - 1.0) <= margin * 2.0
    if not close.any():
        return False
    t = se[:, eng.SE_T]
    if not np.all(t[1:] >= t[:-1]):
        return True    # no shortcut (the engine records extrema in time order)
    hi = int(np.searchsorted(t, mx[n - 1, eng.SE_T], side='right'))
    lo = np.searchsorted(t, ends[:, eng.SE_T], side='left')
    # Spread of R over rows lo[k]..hi-1 for every k: running max and min from the end.
    seg = se[lo[-1]:hi, eng.SE_R][::-1]
    at = hi - 1 - lo
    spread = np.maximum.accumulate(seg)[at] - np.minimum.accumulate(seg)[at]
    live = spread > 1e3 * tol * r_mx[n - 1]
    return bool(np.any(live & close))


def _section(rec: RunRecord, t_now: float, tol: float, regime_tol: float,
             explain: bool = True) -> _Verdict:
    se = rec.sections.rows
    mx = se[se[:, eng.SE_KIND] > 0]
    n = len(mx)
    best = _Verdict(detail=f'{n} maxima of R')
    if not explain and not _section_may_pass(se, mx, tol):
        return best   # no k can pass (how far they miss is not asked for)
    for k in range(1, 9):
        m = (n - 1) // k
        if m < MIN_CYCLES:
            break
        pts = mx[n - 1 - k * np.arange(m, -1, -1)]
        returns = np.diff(pts[:, eng.SE_T])
        ng = _group_count(returns, STRETCH * t_now)
        if ng > m:
            continue
        pts = pts[m - ng:]
        returns = returns[m - ng:]
        if t_now - pts[-1, eng.SE_T] > 2.0 * returns.max():
            return _Verdict(detail=f'maxima of R stopped at τ = {pts[-1, eng.SE_T]:.6g}')
        if np.any(pts[:, eng.SE_MODE] != pts[-1, eng.SE_MODE]):
            continue
        r = pts[:, eng.SE_R]
        # A decaying oscillation about a stationary state also repeats on the section;
        # it is left to the stationarity test.  (Judged before the spreads: it skips this
        # k whatever they are.)
        last = (se[:, eng.SE_T] >= pts[-2, eng.SE_T]) & (se[:, eng.SE_T] <= pts[-1, eng.SE_T])
        if np.ptp(se[last, eng.SE_R]) <= 1e3 * tol * r[-1]:
            continue
        if not explain and _spread({'R': r}, tol)[0] > 1.0:
            continue   # fails on R alone (how far is not asked for)
        psi = _wrap(pts[:, eng.SE_PSI] - pts[-1, eng.SE_PSI])
        q = {'R': r, 'psi': psi / math.pi + 1.0, 'dphi': pts[:, eng.SE_DPHI],
             'T': returns}
        # The spread is the largest over all quantities: when those of the points alone
        # already fail this k and miss by no less than the best k so far (or how far is
        # not asked for), the verdict is the same without the window statistics (most
        # checks of a transient).
        ratio, name = _spread(q, tol)
        if ratio > 1.0 and (not explain or not ratio < best.miss):
            continue
        cols = _section_cols(pts)
        w = rec.window(cols[0, :-1], cols[0, 1:], (cols[1, :-1], cols[1, 1:]),
                       (cols[2, :-1], cols[2, 1:]), (cols[3, :-1], cols[3, 1:]))
        q.update({'tau_rel': w['tau_rel'], 'contact_fraction': w['contact_fraction'],
                  'r_mean': w['r_mean'], 'whirl': w['whirl']})
        ratio, name = _spread(q, tol)
        if ratio > 1.0:
            best = _closer(best, k, ratio, f'maxima of R still drift ({name} spread '
                                           f'{ratio:.2g} × tol over {ng} returns, k = {k})')
            continue
        stats = _window_stats(rec, cols[:, 0], cols[:, -1], regime_tol)
        stats['period'] = float(returns.mean())
        stats['crossings'] = float(w['crossings'].mean())
        return _Verdict(stats, k, ratio, (
            f'limit cycle on the section of the maxima of R (k = {k}) repeats to '
            f'{ratio:.2g} × tol over {ng} returns'))
    return best


def _stationary(rec: RunRecord, t_now: float, p: RotorParams, tol: float) -> _Verdict:
    ck = rec.checkpoints.rows
    i0 = min(int(np.searchsorted(ck[:, CK_T], (1.0 - STRETCH) * t_now)), len(ck) - 3)
    if i0 < 0:
        return _Verdict(detail='too few checkpoints')
    sel = ck[i0:]
    t_a = sel[0, CK_T]
    ev = rec.events.rows
    if len(ev) and ev[-1, EV_T] > t_a:
        return _Verdict(detail='events in the last stretch')
    if np.any(sel[:, CK_MODE] != sel[-1, CK_MODE]):
        return _Verdict(detail='mode changes')
    r = float(sel[-1, CK_R])
    se = rec.sections.rows
    ext = se[se[:, eng.SE_T] > t_a, eng.SE_R]
    miss = max(_ratio(float(np.ptp(sel[:, CK_R])), tol * r),
               _ratio(float(np.max(np.abs(sel[:, CK_DR]))), tol * r),
               _ratio(float(np.max(np.abs(sel[:, CK_DPHI] - p.omega))), tol * max(p.omega, 1.0)),
               _ratio(float(np.max(np.abs(ext - r))), tol * r) if len(ext) else 0.0)
    if not miss <= 1.0:
        return _Verdict(miss=miss, detail=f'not stationary ({miss:.2g} × tol)')
    mode = int(sel[-1, CK_MODE])
    dphi = float(sel[-1, CK_DPHI])
    contact = 0.0 if mode == Mode.FREE else 1.0
    tau_rel = 1.0 if mode == Mode.STICK else 0.0
    vrel = p.omega * p.rd + r * dphi
    stats = {'tau_rel': tau_rel, 'whirl_frequency': dphi, 'mean_radius': r, 'r_min': r,
             'r_max': r, 'contact_fraction': contact, 'period': None, 'crossings': 0.0,
             'stretch': float(t_now - t_a),
             'regime': regime_from_stats(contact, tau_rel, 0, vrel).value}
    return _Verdict(stats, 0, miss, f'stationary (synchronous whirl) to {miss:.2g} × tol')


def _statistical(rec: RunRecord, t_now: float, tol: float, stat_tol: float,
                 stat_min_time: float, regime_tol: float, explain: bool = True) -> _Verdict:
    if t_now < stat_min_time:
        return _Verdict(detail=f'irregular motion is judged from τ = {stat_min_time:g} on')
    ck = rec.checkpoints.rows
    i0 = int(np.searchsorted(ck[:, CK_T], 0.5 * t_now))
    if len(ck) - i0 < BLOCKS + 1:
        return _Verdict(detail='too few checkpoints for the statistical test')
    b = np.unique(np.linspace(i0, len(ck) - 1, BLOCKS + 1).round().astype(int))
    maxima = _scattering_maxima(rec, ck[b[0], CK_T], tol)
    if not explain and maxima:
        return _Verdict(detail=maxima)   # fails on the maxima alone (how far is not asked)
    a, e = ck[b[:-1]], ck[b[1:]]
    w = rec.window(a[:, CK_T], e[:, CK_T], (a[:, CK_INT_R], e[:, CK_INT_R]),
                   (a[:, CK_INT_VREL], e[:, CK_INT_VREL]), (a[:, CK_PHI], e[:, CK_PHI]))
    nb = len(b) - 1
    x = np.arange(nb) - 0.5 * (nb - 1)
    worst, what = 0.0, ''
    for key in ('r_mean', 'whirl', 'tau_rel', 'contact_fraction'):
        v = w[key]
        mean = float(v.mean())
        scale = abs(mean) if key == 'r_mean' else (max(abs(mean), FLOOR) if key == 'whirl'
                                                   else 1.0)
        se_mean = float(v.std(ddof=1)) / math.sqrt(nb)
        slope = float(x @ (v - mean)) / float(x @ x)
        resid = v - mean - slope * x
        se_slope = math.sqrt(float(resid @ resid) / (nb - 2) / float(x @ x))
        for ratio, label in ((_ratio(se_mean, stat_tol * scale), 'standard error'),
                             (_ratio(abs(slope), 3.0 * se_slope + tol * scale), 'trend')):
            if ratio > worst:
                worst, what = ratio, f'{label} of {key}'
    if maxima:
        return _Verdict(miss=worst, detail=maxima)
    if worst > 1.0:
        return _Verdict(miss=worst, detail=(
            f'irregular motion not yet statistically steady ({what} {worst:.2g} × '
            'its tolerance)'))
    stats = _window_stats(rec, ck[b[0], [CK_T, CK_INT_R, CK_INT_VREL, CK_PHI]],
                          ck[b[-1], [CK_T, CK_INT_R, CK_INT_VREL, CK_PHI]], regime_tol)
    return _Verdict(stats, 0, worst, (
        f'irregular motion, statistically steady over {stats["stretch"]:.6g} τ (standard '
        f'errors and trends within {worst:.2g} × their tolerance)'))


def _scattering_maxima(rec: RunRecord, t_a: float, tol: float) -> str:
    """Why the maxima of R from t_a on rule irregular motion out ('' if they do not)."""
    se = rec.sections.rows
    mx = se[(se[:, eng.SE_KIND] > 0) & (se[:, eng.SE_T] >= t_a), eng.SE_R]
    if len(mx) < 2 * MIN_CYCLES:
        return 'too few maxima of R for irregular motion'
    half = len(mx) // 2
    early, late = float(np.ptp(mx[:half])), float(np.ptp(mx[half:]))
    if late < 0.5 * early or late <= 1e3 * tol * float(np.mean(mx)):
        return f'the maxima of R converge (spread {early:.2g} then {late:.2g})'
    return ''


def _last_quarter(rec: RunRecord, t_now: float, regime_tol: float) -> Optional[Dict]:
    ck = rec.checkpoints.rows
    i0 = min(int(np.searchsorted(ck[:, CK_T], (1.0 - STRETCH) * t_now)), len(ck) - 2)
    if i0 < 0 or ck[-1, CK_T] <= ck[i0, CK_T]:
        return None
    cols = [CK_T, CK_INT_R, CK_INT_VREL, CK_PHI]
    return _window_stats(rec, ck[i0, cols], ck[-1, cols], regime_tol)
