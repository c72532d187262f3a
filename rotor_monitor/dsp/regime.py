"""
Regime of one analysis window, with a confidence, and the analytic check.

The regime is named from the estimated kinematics; the check compares it with the
model's closed-form prediction (Ω_c, μ_lim).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
import math
from typing import Optional, Tuple

from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.dsp._records import fast_init
from rotor_monitor.dsp.kinematics import Kinematics


@dataclass(frozen=True)
class RegimeThresholds:
    """
    Decision thresholds on the window statistics.

    Parameters
    ----------
    contact_min : float
        Contact fraction below which the window counts as no contact.
    contact_full : float
        Contact fraction from which the window counts as full contact; in between is
        intermittent rub.
    rolling_min : float
        Sticking fraction from which a full-contact window is pure rolling.
    stick_min : float
        Sticking fraction from which a full-contact window is stick–slip (below it the
        sticking is treated as estimation noise: crossing or continuous slip).
    omega_min : float
        Below this nondimensional rotor speed Ω the contact regime is undetermined (no
        slip speed scale Ω Rd to judge sticking against).
    unsteady_confidence : float
        Largest confidence of a full-contact regime decided by the per-sample
        threshold estimator (``stick_method == 'threshold'``: a window that is not
        steady, e.g. during a run-up or a regime change, or too short to fold): its
        sticking is read sample by sample against a noise band, which cannot tell a
        slow slip near zero from a stick.

    """

    contact_min: float = 0.005
    contact_full: float = 0.995
    rolling_min: float = 0.97
    stick_min: float = 0.005
    omega_min: float = 1e-3
    unsteady_confidence: float = 0.4

    def __post_init__(self) -> None:
        ok = (0.0 < self.contact_min < self.contact_full <= 1.0
              and 0.0 < self.stick_min < self.rolling_min <= 1.0 and self.omega_min >= 0.0)
        if not ok:
            raise ValueError(f'inconsistent regime thresholds: {self!r} (need 0 < '
                             f'contact_min < contact_full <= 1, 0 < stick_min < rolling_min '
                             f'<= 1, omega_min >= 0)')


@fast_init
@dataclass(frozen=True)
class RegimeEstimate:
    """
    The regime of one window with how clearly the statistics decided it.

    Attributes
    ----------
    regime : Regime
        The estimated regime.
    confidence : float
        In [0, 1]: the smallest margin of the deciding statistics from their thresholds,
        each normalised by the width of its decision interval (0: on a threshold,
        1: at least a full interval away).  0 for UNDETERMINED.
    margin : float
        That smallest distance in the statistic's own unit (a fraction).
    deciding : str
        Name of the statistic with the smallest margin.
    reason : str
        One-line human-readable justification.

    """

    regime: Regime
    confidence: float
    margin: float
    deciding: str
    reason: str


def _undetermined(reason: str) -> RegimeEstimate:
    return RegimeEstimate(Regime.UNDETERMINED, 0.0, 0.0, '', reason)


# The thresholds as the reasons print them (f'{x:g}'), for the last thresholds seen
# (the analyzer asks with the same ones every window; formatting floats is a good part
# of a classification's cost).
# One (thresholds, texts) pair, replaced in one store: a thread reading it never sees
# the texts of other thresholds (the reference also keeps their id from being reused).
_TEXTS_LAST: list = [(None, ())]


def _threshold_texts(th: 'RegimeThresholds') -> Tuple[str, str, str, str, str]:
    """Return f'{x:g}' of contact_min, contact_full, omega_min, rolling_min, stick_min."""
    th_last, texts = _TEXTS_LAST[0]
    if th_last is th:
        return texts
    texts = (f'{th.contact_min:g}', f'{th.contact_full:g}', f'{th.omega_min:g}',
             f'{th.rolling_min:g}', f'{th.stick_min:g}')
    _TEXTS_LAST[0] = (th, texts)
    return texts


def _estimate(regime: Regime, m: float, scale: float, name: str, reason: str, cap: float,
              c_c: float, m_c: float) -> RegimeEstimate:
    """Return a full-contact estimate, its confidence capped by cap and the contact's."""
    conf = min(cap, m / scale) if scale > 0 else cap
    if c_c < conf:
        return RegimeEstimate(regime, c_c, m_c, 'contact_fraction', reason)
    return RegimeEstimate(regime, conf, m, name, reason)


def classify(kin: Optional[Kinematics],
             thresholds: RegimeThresholds = RegimeThresholds()) -> RegimeEstimate:
    """
    Name the regime of a window from its estimated kinematics.

    The order of the tests follows :func:`rotor_monitor.core.regimes.regime_from_stats`:
    contact fraction (no contact / intermittent rub / full contact), then in full contact
    the sticking fraction (pure rolling / stick–slip), then the V_rel zero crossings
    (continuous crossing) and the sign of the mean V_rel (forward rub / backward slip).

    Parameters
    ----------
    kin : Kinematics or None
        The window's kinematics (None: no valid data).
    thresholds : RegimeThresholds
        Decision thresholds.

    Returns
    -------
    RegimeEstimate
        UNDETERMINED (confidence 0) when the statistics are missing or not finite.

    """
    if kin is None:
        return _undetermined('no valid data')
    th = thresholds
    cf, sf = kin.contact_fraction, kin.stick_fraction
    if not (math.isfinite(cf) and math.isfinite(sf) and 0.0 <= cf <= 1.0
            and 0.0 <= sf <= 1.0 and math.isfinite(kin.omega_mean)):
        return _undetermined('statistics not finite or out of range')
    t_cmin, t_cfull, t_omin, t_rmin, t_smin = _threshold_texts(th)
    if cf < th.contact_min:
        m = th.contact_min - cf
        return RegimeEstimate(Regime.NO_CONTACT, min(1.0, m / th.contact_min), m,
                              'contact_fraction', f'contact fraction {cf:.3f} < {t_cmin}')
    if kin.omega_mean < th.omega_min:
        return _undetermined(f'contact with the rotor (almost) stopped: Ω = '
                             f'{kin.omega_mean:.3g} < {t_omin}')
    if cf < th.contact_full:
        m = min(cf - th.contact_min, th.contact_full - cf)
        width = 0.5 * (th.contact_full - th.contact_min)
        return RegimeEstimate(Regime.INTERMITTENT_RUB, min(1.0, m / width), m,
                              'contact_fraction', f'contact fraction {cf:.3f} between '
                              f'{t_cmin} and {t_cfull}')
    m_c = cf - th.contact_full
    c_c = min(1.0, m_c / (1.0 - th.contact_full)) if th.contact_full < 1.0 else 1.0

    cap = th.unsteady_confidence if kin.stick_method == 'threshold' else 1.0

    if sf >= th.rolling_min:
        return _estimate(Regime.PURE_ROLLING, sf - th.rolling_min, 1.0 - th.rolling_min,
                         'stick_fraction', f'full contact, sticking fraction {sf:.3f} >= '
                         f'{t_rmin}', cap, c_c, m_c)
    if sf >= th.stick_min:
        m = min(sf - th.stick_min, th.rolling_min - sf)
        return _estimate(Regime.STICK_SLIP, m, th.stick_min, 'stick_fraction',
                         f'full contact, sticking fraction {sf:.3f} between {t_smin} '
                         f'and {t_rmin}', cap, c_c, m_c)
    m_s = th.stick_min - sf
    if kin.crossings > 0:
        return _estimate(Regime.CONTINUOUS_CROSSING, m_s, th.stick_min, 'stick_fraction',
                         f'full contact, {kin.crossings} V_rel zero crossings, sticking '
                         f'fraction {sf:.3f} < {t_smin}', cap, c_c, m_c)
    # Continuous slip one way: the margin is how far the mean V_rel is from the band.
    mv = kin.mean_vrel
    if not math.isfinite(mv):
        return _undetermined('mean V_rel not finite')
    regime = Regime.FORWARD_RUB if mv > 0 else Regime.BACKWARD_SLIP
    m_v = abs(mv) / kin.stick_threshold - 1.0 if kin.stick_threshold > 0 else 1.0
    res = _estimate(regime, m_s, th.stick_min, 'stick_fraction',
                    f'full contact, no sticking, no V_rel crossing, mean V_rel {mv:+.3g}',
                    cap, c_c, m_c)
    if m_v < res.confidence:
        return RegimeEstimate(regime, max(0.0, min(cap, m_v)), abs(mv), 'mean_vrel',
                              res.reason)
    return res


@fast_init
@dataclass(frozen=True)
class AnalyticCheck:
    """
    The measured state against the model's closed-form rolling prediction.

    Attributes
    ----------
    omega : float
        Measured nondimensional rotor speed Ω.
    omega_c : float
        Critical speed Ω_c(μ, γ, ...) of Eq. (19); nan when μ ≤ μ_lim.
    omega_ratio : float
        Ω / Ω_c (0 when Ω_c is nan: rolling impossible at any speed).
    mu_lim : float
        μ_lim = 2ζ sqrt(β + 1) + γ.
    rolling_possible : bool
        μ > μ_lim and friction can hold steady rolling at Ω (Ω ≥ Ω_c; unbalance
        neglected, as in the paper).
    rolling_observed : bool
        The window's regime is pure rolling.
    disagreement : bool
        Observed rolling where the model rules it out, or rolling possible but the
        rotor rubs in full contact without rolling (the unbalance the analysis neglects
        can do that: the paper's stick–slip cases).  Not set without full contact: a
        rotor that never touched the stator need not be rolling.
    note : str
        Human-readable summary.

    """

    omega: float
    omega_c: float
    omega_ratio: float
    mu_lim: float
    rolling_possible: bool
    rolling_observed: bool
    disagreement: bool
    note: str


_DISAGREES = ' (disagrees with the unbalance-free analysis)'

_FULL_CONTACT = (Regime.PURE_ROLLING, Regime.STICK_SLIP, Regime.CONTINUOUS_CROSSING,
                 Regime.FORWARD_RUB, Regime.BACKWARD_SLIP)


@lru_cache(maxsize=64)
def _limits(params: RotorParams) -> Tuple[float, float]:
    """μ_lim and Ω_c of a machine (cached: the same machine is checked every window)."""
    ml = float(mu_lim(params.beta, params.zeta, params.gamma))
    oc = float(critical_speed(params.mu, params.beta, params.zeta, params.gamma, params.r0,
                              params.rd))
    return ml, oc


def _rolling_holds(omega: float, p: RotorParams) -> bool:
    """Scalar form of rotor_monitor.core.analytic.rolling_holds (same formula)."""
    k = p.beta + 1.0
    r = (p.r0 + math.sqrt(p.r0 * p.r0 + 4.0 * k * omega * omega * p.rd * p.rd)) / (2.0 * k)
    return r > p.r0 and p.mu * (r - p.r0) >= 2.0 * p.zeta * omega * p.rd + p.gamma * r


def analytic_check(params: RotorParams, omega: float, regime: Regime) -> AnalyticCheck:
    """
    Compare a window's regime with the model's rolling prediction at speed Ω.

    Parameters
    ----------
    params : RotorParams
        Configured machine (β, ζ, γ, μ, R0, Rd; its ``omega`` is ignored).
    omega : float
        Measured Ω (rotor speed / ω2).
    regime : Regime
        The window's (estimated) regime.

    Returns
    -------
    AnalyticCheck

    """
    ml, oc = _limits(params)
    return _analytic_check(params, ml, oc, omega, regime)


def _analytic_check(params: RotorParams, ml: float, oc: float, omega: float,
                    regime: Regime) -> AnalyticCheck:
    """Run :func:`analytic_check` with the machine's μ_lim and Ω_c (:func:`_limits`) given."""
    if not math.isfinite(omega) or omega < 0:
        return AnalyticCheck(omega, oc, math.nan, ml, False, False, False,
                             'rotor speed not available')
    ratio = omega / oc if math.isfinite(oc) else 0.0
    possible = bool(params.mu > ml and omega >= oc and _rolling_holds(omega, params))
    observed = regime == Regime.PURE_ROLLING
    disagree = (observed and not possible) or (
        possible and regime in _FULL_CONTACT and not observed)
    # (one f-string each: the same text with fewer intermediate strings)
    if not math.isfinite(oc):
        note = (f'μ = {params.mu:g} <= μ_lim = {ml:.3f}: no rolling at any speed'
                f'{_DISAGREES if disagree else ""}')
    else:
        note = (f'Ω/Ω_c = {ratio:.3f}: rolling {"possible" if possible else "impossible"}, '
                f'{"observed" if observed else "not observed"}'
                f'{_DISAGREES if disagree else ""}')
    return AnalyticCheck(float(omega), oc, ratio, ml, possible, observed, disagree, note)


_STICKING = (Regime.PURE_ROLLING, Regime.STICK_SLIP)


def regime_statement(regime: Regime, limit_m_s: float, limit_rel: float) -> str:
    """
    Name a window's regime in words, with the slips its noise cannot exclude.

    Parameters
    ----------
    regime : Regime
        The window's regime.
    limit_m_s : float
        Detection limit: smallest peak slip speed the window tells from sticking [m/s].
    limit_rel : float
        The same as a fraction of the rolling speed ω r_d.

    Returns
    -------
    str
        e.g. "pure rolling; slips below 2.4 mm/s (0.30 % of ω r_d) cannot be excluded".
        Regimes without sticking are named alone.

    """
    name = regime.value.replace('_', ' ')
    if regime not in _STICKING or not math.isfinite(limit_m_s):
        return name
    rel = f' ({100.0 * limit_rel:.2g} % of ω r_d)' if math.isfinite(limit_rel) else ''
    what = 'slips' if regime == Regime.PURE_ROLLING else 'further slips'
    return f'{name}; {what} below {limit_m_s * 1e3:.2g} mm/s{rel} cannot be excluded'
