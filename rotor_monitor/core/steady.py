"""
Steady-state classification of the rubbing rotor.

The criterion (docs/core.md; tested in test/test_core_steady.py)
----------------------------------------------------------------
The equations depend on θ and φ only through ψ = θ − φ, so the steady motion is an
attractor of the autonomous system in (R, R', ψ, φ').  The run goes in chunks of τ and
after each one it is judged on its *stretch*: the last quarter of the run, and at least
``MIN_CYCLES`` cycles.  A transient that still drifts shows as a spread over the stretch;
because the stretch grows with the run, a slow drift cannot hide below the tolerance
between neighbouring cycles; because it must reach the present, cycles that stopped
(relative-angle periods of a start-up before the whirl locked to the rotor) are never
used.  The run ends on the first test that passes:

* **relative_period**: ψ advances 2π per period; for some k ∈ {1, …, 4} (period-k
  orbits) all groups of k consecutive periods in the stretch agree in length, τ_rel,
  contact fraction, mean R and mean φ' to ``tol`` (relative; τ_rel, contact fraction
  and φ' with the floor ``FLOOR``).
* **section**: a limit cycle whose ψ does not advance (whirl locked to the rotor, e.g.
  forward whirl with intermittent contact): on the Poincaré section of the maxima of R,
  for some k ∈ {1, …, 8} every k-th point of the stretch agrees in R, ψ mod 2π, φ' and
  mode, and all groups of k returns agree in return time and in the cycle statistics
  above.
* **stationary**: synchronous whirl (ψ constant): over the stretch no event, no
  extremum of R away from it, R constant, R' = 0 and φ' = Ω, all to ``tol``.
* **statistical** (from ``stat_min_time`` on): irregular (chaotic or quasi-periodic)
  motion with steady statistics: over the last half of the run split into 8 blocks, the
  block means of R, φ', τ_rel and contact fraction have no trend (slope within three
  standard errors) and a standard error of their mean ≤ ``stat_tol`` (relative for R
  and φ'), and the maxima of R keep scattering (in a transient their spread shrinks).
* otherwise, at ``max_time``, the result has ``converged = False`` and the reason; its
  statistics are those of the last quarter of the run.

The statistics are always exact window statistics (located events, quadratures) of the
stretch that passed, never of the transient before it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
import math
from typing import Any, Dict, List, Optional

import numpy as np

from rotor_monitor.core import defaults
from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.convergence import (_last_quarter, _relative_period, _section,
                                            _stationary, _statistical, _Verdict)
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.run_record import RunRecord
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.core.state import StartSpec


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
        Mean (time average), minimum and maximum of R over the converged stretch.
    contact_fraction : float
        Fraction of the time with R ≥ R0.
    period : float or None
        Relative-angle period T, or the return time of a locked limit cycle (None for a
        stationary state and for irregular motion).
    crossings : float
        Crossings of Σ per period (per return of the maximum of R for irregular motion).
    converged : bool
        Whether the steady-state criterion was met before ``max_time``.
    tau_end : float
        Time at which the run stopped.
    period_multiplicity : int
        k of a period-k orbit (0 when stationary or irregular).
    omega_c, mu_lim : float or None
        Analytic critical speed (None where μ ≤ μ_lim) and limit friction.
    start : str
        The initial state used.
    criterion : str
        Which test ended the run: 'relative_period', 'section', 'stationary',
        'statistical' or 'none' (not converged).
    reason : str
        How the test passed (its spread against the tolerance), or why none did.
    stretch : float
        Length in τ of the stretch the statistics come from.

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
    reason: str = ''
    stretch: float = 0.0

    def as_dict(self) -> Dict[str, Any]:
        """Return a JSON-serialisable dict."""
        return asdict(self)


def classify(params: RotorParams, start: StartSpec = 'backward',
             tol: float = defaults.STEADY_TOL, rtol: float = defaults.RTOL,
             atol: float = defaults.ATOL, chunk: float = defaults.CHUNK,
             min_time: float = defaults.MIN_TIME, max_time: float = defaults.MAX_TIME,
             regime_tol: float = 1e-9, stat_tol: float = defaults.STAT_TOL,
             stat_min_time: float = defaults.STAT_MIN_TIME) -> SteadyResult:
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
        Steady-state tolerance (relative) of the periodic and stationary tests.
    rtol, atol : float
        Integrator tolerances.
    chunk : float
        τ between convergence checks.
    min_time : float
        τ before the record starts (the first part of the transient).
    max_time : float
        τ budget; the result is flagged ``converged = False`` when it runs out.
    regime_tol : float
        τ_rel within this of 1 counts as pure rolling.
    stat_tol : float
        Standard error of the mean (relative) that ends irregular motion.
    stat_min_time : float
        τ from which irregular motion may be judged statistically steady.

    Returns
    -------
    SteadyResult
        Statistics and regime.

    """
    for name, v in (('tol', tol), ('chunk', chunk), ('max_time', max_time),
                    ('stat_tol', stat_tol), ('min_time', min_time),
                    ('stat_min_time', stat_min_time)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f'{name} must be a finite number > 0, got {v!r}')
    sim = Simulator(params, start, rtol=rtol, atol=atol)
    start_name = start if isinstance(start, str) else 'state'
    sim.run_until(min(min_time, max_time))
    rec = RunRecord(sim)
    verdict = _Verdict()
    misses: List[_Verdict] = []
    while sim.tau < max_time - 1e-9:
        rec.add(sim, sim.run_until(min(sim.tau + chunk, max_time)))
        t = sim.tau
        misses = []
        # How far a failing test missed only reaches the result (its reason) when the
        # last chunk fails: the checks before it may skip that bookkeeping.
        explain = not sim.tau < max_time - 1e-9
        for test in (lambda: _relative_period(rec, t, tol, regime_tol, explain),
                     lambda: _section(rec, t, tol, regime_tol, explain),
                     lambda: _stationary(rec, t, params, tol),
                     lambda: _statistical(rec, t, tol, stat_tol, stat_min_time, regime_tol,
                                          explain)):
            verdict = test()
            if verdict.stats is not None:
                break
            misses.append(verdict)
        if verdict.stats is not None:
            break
    criteria = ('relative_period', 'section', 'stationary', 'statistical')
    if verdict.stats is not None:
        converged, stats = True, verdict.stats
        criterion = criteria[len(misses)]
        reason = verdict.detail
    else:
        converged, criterion = False, 'none'
        stats = _last_quarter(rec, sim.tau, regime_tol)
        if stats is None:
            r, _, _, dphi, _ = sim.state.polar()
            stats = {'tau_rel': 0.0, 'whirl_frequency': dphi, 'mean_radius': r, 'r_min': r,
                     'r_max': r, 'contact_fraction': 0.0 if sim.mode == Mode.FREE else 1.0,
                     'period': None, 'crossings': 0.0, 'stretch': 0.0,
                     'regime': Regime.UNDETERMINED.value}
        details = '; '.join(m.detail for m in misses if m.detail)
        reason = (f'no steady state within max_time = {max_time:g}: '
                  f'{details or "the run ended before the first check"}')
    oc = float(critical_speed(params.mu, params.beta, params.zeta, params.gamma, params.r0,
                              params.rd))
    return SteadyResult(
        converged=converged, tau_end=sim.tau,
        period_multiplicity=verdict.k if converged and stats.get('period') is not None
        else 0,
        omega_c=None if math.isnan(oc) else oc,
        mu_lim=float(mu_lim(params.beta, params.zeta, params.gamma)), start=start_name,
        criterion=criterion, reason=reason, **stats)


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
