"""Simulated stability boundaries of pure rolling, to check the analytic Ω_c and μ_lim."""

from __future__ import annotations

from typing import Callable

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.state import State
from rotor_monitor.core.steady import classify

#: Relative offset of the starting radius from the analytic rolling radius: the orbit has
#: to roll onto the equilibrium by the sliding dynamics, and the offset is small enough
#: that the transient does not move the boundary found by bisection (by ~1e-7 in Ω).
START_OFFSET = 1e-7


def rolling_sustained(p: RotorParams) -> bool:
    """
    Whether a simulated orbit without unbalance settles into pure rolling.

    Starts on Σ (V_rel = 0, R' = 0) at a radius ``START_OFFSET`` above the analytic
    rolling radius, runs the steady-state criterion, and returns whether the regime is
    pure rolling.
    """
    q = p.replace(unbalance=False)
    r = float(rolling_radius(q.omega, q.beta, q.r0, q.rd)) * (1.0 + START_OFFSET)
    if r <= q.r0:
        return False
    start = State(Mode.STICK, (r, 0.0, 0.0, -q.omega * q.rd / r, 0.0))
    res = classify(q, start=start, tol=1e-9, rtol=1e-11, atol=1e-13, max_time=4000.0)
    return res.regime == Regime.PURE_ROLLING.value


def bisect(pred: Callable[[float], bool], lo: float, hi: float, tol: float) -> float:
    """Bisection for the switch of a predicate that is False at lo and True at hi."""
    if pred(lo) or not pred(hi):
        raise ValueError(f'the predicate must be False at {lo} and True at {hi}')
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if pred(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def simulated_critical_speed(p: RotorParams, lo: float, hi: float, tol: float = 1e-7
                             ) -> float:
    """Ω at which simulated pure rolling (no unbalance) starts to hold, by bisection."""
    return bisect(lambda om: rolling_sustained(p.replace(omega=om)), lo, hi, tol)


def simulated_rolling_mu(p: RotorParams, lo: float, hi: float, tol: float = 1e-7) -> float:
    """μ above which simulated pure rolling (no unbalance) holds at p.omega."""
    return bisect(lambda mu: rolling_sustained(p.replace(mu=mu)), lo, hi, tol)
