"""
Steady-state classification of the rubbing rotor.

The criterion (documented in README, tested in test/test_steady.py)
-------------------------------------------------------------------
The system depends on θ and φ only through the relative angle ψ = θ − φ, so a steady
oscillation repeats every time ψ advances by 2π (one *relative-angle period*; the engine
records exact statistics for each).  The run proceeds in chunks of τ and stops when

* **periodic**: for some k ∈ {1, 2, 3, 4} (period-k orbits included) the last three
  period records j, j − k, j − 2k agree: |Δτ_rel| ≤ tol, |Δ contact fraction| ≤ tol,
  |ΔT| ≤ tol·T and |Δ mean R| ≤ tol·mean R.  The result averages the last k periods.
* **stationary** (synchronous whirl, ψ constant, no period can complete): no period ended
  in the last chunk and over that chunk R changed by ≤ tol·R, |R'| ≤ tol·R and
  |φ' − Ω| ≤ tol·max(Ω, 1) at its end.  Then τ_rel = 1 on Σs and 0 otherwise.
* **section** (a limit cycle whose ψ does not advance, e.g. phase-locked forward whirl
  with intermittent contact): on the Poincaré section of the maxima of R, for some
  k ∈ {1, …, 8} the points j, j − k, j − 2k agree in R (tol·R), ψ mod 2π (tol·2π), φ'
  (tol·max(|φ'|, 1)), mode and return time (tol·T).  The window between j − k and j gives
  exact statistics from the located events and the quadratures.
* otherwise at ``max_time`` the last periods are reported with ``converged = False``
  (quasi-periodic or chaotic motion, or a transient too slow for the budget).

"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any, Dict, Optional

import numpy as np

from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.core.simulate import Events, Periods, Sections, Simulator, StartSpec


@dataclass
class SteadyResult:
    """
    Steady-state statistics and regime of one parameter point.

    Attributes
    ----------
    regime : str
        A :class:`~rotor_monitor.core.regimes.Regime` value.
    tau_rel : float
        Fraction of the steady period on Σs (exact, from located events).
    whirl_frequency : float
        Mean whirl speed φ' (nondimensional, per unit τ); negative is backward whirl.
    mean_radius, r_min, r_max : float
        Mean (time average), minimum and maximum of R over the steady period.
    contact_fraction : float
        Fraction of the period with R ≥ R0.
    period : float or None
        Relative-angle period T (None for a stationary, synchronous state).
    crossings : float
        Crossings of Σ per period.
    converged : bool
        Whether the steady-state criterion was met before ``max_time``.
    tau_end : float
        Time at which the run stopped.
    period_multiplicity : int
        k of a period-k orbit (0 when stationary).
    omega_c, mu_lim : float or None
        Analytic critical speed (None where μ ≤ μ_lim) and limit friction.
    start : str
        The initial state used.
    criterion : str
        Which criterion ended the run: 'relative_period', 'stationary', 'section' or
        'none' (not converged).

    """

    regime: str
    tau_rel: float
    whirl_frequency: float
    mean_radius: float
    r_min: float
    r_max: float
    contact_fraction: float
    period: Optional[float]
    crossings: float
    converged: bool
    tau_end: float
    period_multiplicity: int
    omega_c: Optional[float]
    mu_lim: float
    start: str
    criterion: str = 'none'

    def as_dict(self) -> Dict[str, Any]:
        """Return a JSON-serialisable dict."""
        return asdict(self)


def _periodic_match(pr: Periods, k: int, tol: float) -> bool:
    j = len(pr) - 1
    if j - 2 * k < 0:
        return False
    for a, b in ((j, j - k), (j - k, j - 2 * k)):
        if abs(pr.tau_rel[a] - pr.tau_rel[b]) > tol:
            return False
        if abs(pr.contact_fraction[a] - pr.contact_fraction[b]) > tol:
            return False
        if abs(pr.period[a] - pr.period[b]) > tol * pr.period[a]:
            return False
        if abs(pr.r_mean[a] - pr.r_mean[b]) > tol * pr.r_mean[a]:
            return False
    return True


def _from_periods(pr: Periods, k: int, regime_tol: float) -> Dict[str, Any]:
    sl = slice(len(pr) - k, len(pr))
    w = pr.period[sl]
    tot = float(w.sum())
    contact_time = float((pr.contact_fraction[sl] * w).sum())
    vrel = float((pr.vrel_mean[sl] * pr.contact_fraction[sl] * w).sum() / contact_time) \
        if contact_time > 0 else 0.0
    out = {
        'tau_rel': float((pr.tau_rel[sl] * w).sum() / tot),
        'whirl_frequency': float((pr.whirl_speed[sl] * w).sum() / tot),
        'mean_radius': float((pr.r_mean[sl] * w).sum() / tot),
        'r_min': float(pr.r_min[sl].min()), 'r_max': float(pr.r_max[sl].max()),
        'contact_fraction': float(contact_time / tot),
        'period': tot / k, 'crossings': float(pr.crossings[sl].sum() / k)}
    # A period with separations has contact fraction < 1 by construction; one that only
    # grazes the clearance circle (contact fraction 1 - 1e-15) counts as full contact.
    cf = out['contact_fraction']
    if cf > 1.0 - regime_tol and pr.separations[sl].sum() == 0:
        cf = 1.0
    out['regime'] = regime_from_stats(cf, out['tau_rel'], int(round(out['crossings'])),
                                      vrel, one_tol=regime_tol).value
    return out


def _window_stats(t_a: float, t_b: float, mode_a: int, ev: Events) -> Dict[str, float]:
    """Exact time in each mode and event counts over [t_a, t_b] from the located events."""
    sel = (ev.tau > t_a) & (ev.tau <= t_b)
    times = np.concatenate([[t_a], ev.tau[sel], [t_b]])
    modes = np.concatenate([[mode_a], ev.mode[sel]]).astype(int)
    dur = np.diff(times)
    kinds = ev.kind[sel]
    return {'stick': float(dur[modes == Mode.STICK].sum()),
            'contact': float(dur[modes != Mode.FREE].sum()),
            'crossings': float((kinds == EventKind.CROSSING).sum()),
            'separations': float((kinds == EventKind.SEPARATION).sum())}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _section_match(se: Sections, k: int, tol: float) -> bool:
    j = len(se) - 1
    if j - 2 * k < 0:
        return False
    t = se.tau
    if abs((t[j] - t[j - k]) - (t[j - k] - t[j - 2 * k])) > tol * (t[j] - t[j - k]):
        return False
    for a, b in ((j, j - k), (j - k, j - 2 * k)):
        if se.mode[a] != se.mode[b]:
            return False
        if abs(se.r[a] - se.r[b]) > tol * se.r[a]:
            return False
        if abs(_wrap(se.psi[a] - se.psi[b])) > tol * 2 * math.pi:
            return False
        if abs(se.dphi[a] - se.dphi[b]) > tol * max(abs(se.dphi[a]), 1.0):
            return False
    return True


def _from_sections(ext: Sections, se: Sections, k: int, ev: Events, regime_tol: float
                   ) -> Dict[str, Any]:
    a, b = len(se) - 1 - k, len(se) - 1
    t_a, t_b = se.tau[a], se.tau[b]
    period = t_b - t_a
    w = _window_stats(t_a, t_b, int(se.mode[a]), ev)
    inside = (ext.tau >= t_a) & (ext.tau <= t_b)
    cf = w['contact'] / period
    if cf > 1.0 - regime_tol and w['separations'] == 0:
        cf = 1.0
    tau_rel = w['stick'] / period
    vrel = (se.int_vrel[b] - se.int_vrel[a]) / w['contact'] if w['contact'] > 0 else 0.0
    return {'tau_rel': tau_rel, 'whirl_frequency': float((se.phi[b] - se.phi[a]) / period),
            'mean_radius': float((se.int_r[b] - se.int_r[a]) / period),
            'r_min': float(ext.r[inside].min()), 'r_max': float(ext.r[inside].max()),
            'contact_fraction': cf, 'period': float(period), 'crossings': w['crossings'],
            'regime': regime_from_stats(cf, tau_rel, int(w['crossings']), vrel,
                                        one_tol=regime_tol).value}


def _state_stats(r: float, dphi: float, tau_rel: float, contact: float, regime: str
                 ) -> Dict[str, Any]:
    # Statistics of a stationary state (no relative-angle period).
    return {'tau_rel': tau_rel, 'whirl_frequency': dphi, 'mean_radius': r, 'r_min': r,
            'r_max': r, 'contact_fraction': contact, 'period': None, 'crossings': 0.0,
            'regime': regime}


def classify(params: RotorParams, start: StartSpec = 'backward', tol: float = 1e-6,
             rtol: float = 1e-9, atol: float = 1e-12, chunk: float = 50.0,
             min_time: float = 50.0, max_time: float = 20000.0,
             regime_tol: float = 1e-9) -> SteadyResult:
    """
    Run past the transient and classify the steady state (criterion in module doc).

    Parameters
    ----------
    params : RotorParams
        Model parameters.
    start : {'backward', 'forward'} or State
        Initial state; backward on Σs at the rolling radius by default (backward and
        forward whirl coexist for many parameters).
    tol : float
        Steady-state tolerance of the criterion.
    rtol, atol : float
        Integrator tolerances.
    chunk : float
        τ between convergence checks.
    min_time : float
        τ before the first check.
    max_time : float
        τ budget; the result is flagged ``converged = False`` when it runs out.
    regime_tol : float
        τ_rel within this of 1 counts as pure rolling.

    Returns
    -------
    SteadyResult
        Statistics and regime.

    """
    for name, v in (('tol', tol), ('chunk', chunk), ('max_time', max_time)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
    sim = Simulator(params, start, rtol=rtol, atol=atol)
    start_name = start if isinstance(start, str) else 'state'
    parts = []
    sim.run_until(min(min_time, max_time))
    prev_state = sim.state.polar()
    converged = False
    k_found = 0
    stats: Optional[Dict[str, Any]] = None
    periods = Periods.concatenate([])
    criterion = 'none'
    ext = Sections.concatenate([])
    events = Events.empty()
    while sim.tau < max_time - 1e-9:
        tr = sim.run_until(min(sim.tau + chunk, max_time))
        # The last 200 extrema of R and the events since the oldest of them.
        ext = Sections.concatenate([ext, tr.sections]).tail(200)
        events = Events.concatenate([events, tr.events])
        if len(ext):
            keep = events.tau >= ext.tau[0]
            events = Events(*(getattr(events, f)[keep]
                              for f in ('tau', 'kind', 'mode', 'x', 'y')))
        parts.append(tr.periods)
        if len(parts) > 8:
            parts = [Periods.concatenate(parts)]
        periods = Periods.concatenate(parts)
        if len(periods) > 64:
            keep = slice(len(periods) - 64, len(periods))
            periods = Periods(*(getattr(periods, f)[keep] for f in Periods._FIELDS))
            parts = [periods]
        for k in (1, 2, 3, 4):
            if _periodic_match(periods, k, tol):
                converged, k_found = True, k
                break
        if converged:
            stats = _from_periods(periods, k_found, regime_tol)
            criterion = 'relative_period'
            break
        state = sim.state.polar()
        r, dr, _, dphi, _ = state
        if len(tr.periods) == 0 and abs(r - prev_state[0]) <= tol * r and abs(dr) <= tol * r \
                and abs(dphi - params.omega) <= tol * max(params.omega, 1.0):
            converged = True
            mode = sim.mode
            contact = mode != Mode.FREE
            vrel = params.omega * params.rd + r * dphi
            tau_rel = 1.0 if mode == Mode.STICK else 0.0
            stats = _state_stats(r, dphi, tau_rel, 1.0 if contact else 0.0, regime_from_stats(
                1.0 if contact else 0.0, tau_rel, 0, vrel).value)
            criterion = 'stationary'
            break
        prev_state = state
        sel = ext.kind > 0
        maxima = Sections(*(getattr(ext, f)[sel] for f in Sections._FIELDS))
        for k in range(1, 9):
            # A decaying oscillation about a stationary state also repeats on the section;
            # it is left to the stationarity test.
            if _section_match(maxima, k, tol) and np.ptp(ext.r[-4 * k:]) > 1e3 * tol * r:
                converged, k_found = True, k
                stats = _from_sections(ext, maxima, k, events, regime_tol)
                criterion = 'section'
                break
        if converged:
            break
    if stats is None:
        if len(periods):
            k_found = min(4, len(periods))
            stats = _from_periods(periods, k_found, regime_tol)
        else:
            r, dr, _, dphi, _ = sim.state.polar()
            stats = _state_stats(r, dphi, 0.0, 0.0 if sim.mode == Mode.FREE else 1.0,
                                 Regime.UNDETERMINED.value)
    oc = float(critical_speed(params.mu, params.beta, params.zeta, params.gamma, params.r0,
                              params.rd))
    return SteadyResult(
        converged=converged, tau_end=sim.tau,
        period_multiplicity=k_found if stats.get('period') is not None else 0,
        omega_c=None if math.isnan(oc) else oc,
        mu_lim=float(mu_lim(params.beta, params.zeta, params.gamma)), start=start_name,
        criterion=criterion, **stats)


def tau_rel_threshold(params: RotorParams, vrel_threshold: np.ndarray, periods: int = 50,
                      start: StartSpec = 'backward', samples_per_unit: float = 2000.0,
                      transient: float = 3000.0) -> np.ndarray:
    """
    τ_rel as a threshold code measures it: fraction of time with |V_rel| < ε.

    Runs past ``transient``, samples ``periods`` steady periods densely and returns, for
    each ε in ``vrel_threshold``, the fraction of samples with |V_rel| < ε.  It shows how a
    velocity threshold instead of exact events shifts τ_rel.
    """
    sim = Simulator(params, start, rtol=1e-10, atol=1e-12)
    sim.run_until(transient)
    last = sim.last_period
    span = periods * (last.period[0] if last is not None else 10.0)
    tr = sim.advance(int(span * samples_per_unit), 1.0 / samples_per_unit)
    v = np.abs(tr.vrel)
    eps = np.atleast_1d(np.asarray(vrel_threshold, dtype=float))
    return np.array([(v < e).mean() for e in eps])
