"""Whirl/rub regimes and the rule that names one from exact or estimated statistics."""

from __future__ import annotations

from enum import Enum


class Regime(str, Enum):
    """Steady regimes of the rubbing rotor (docs/model.md, plus what a monitor needs)."""

    NO_CONTACT = 'no_contact'                    #: R < R0 throughout
    INTERMITTENT_RUB = 'intermittent_rub'        #: contact lost and regained
    PURE_ROLLING = 'pure_rolling'                #: τ_rel = 1, dry whip (backward whirl)
    CONTINUOUS_CROSSING = 'continuous_crossing'  #: V_rel crosses 0, never sticks, τ_rel = 0
    STICK_SLIP = 'stick_slip'                    #: 0 < τ_rel < 1 (grazing–sliding)
    FORWARD_RUB = 'forward_rub'                  #: full contact, V_rel > 0 throughout
    BACKWARD_SLIP = 'backward_slip'              #: full contact, V_rel < 0 throughout
    UNDETERMINED = 'undetermined'                #: not enough (valid) data to decide


#: τ_rel within this of 1 counts as pure rolling (it is exact from events, so this only
#: absorbs the round-off of summing interval lengths).
TAU_REL_ONE_TOL = 1e-9


def regime_from_stats(contact_fraction: float, tau_rel: float, crossings: int,
                      mean_vrel: float, one_tol: float = TAU_REL_ONE_TOL) -> Regime:
    """
    Name the regime of one steady period (or window) from its statistics.

    Parameters
    ----------
    contact_fraction : float
        Fraction of the time with R ≥ R0, in [0, 1].
    tau_rel : float
        Fraction of the time on the sliding set Σs (sticking / pure rolling), in [0, 1].
    crossings : int
        Number of crossings of Σ (sign changes of V_rel without sticking).
    mean_vrel : float
        Mean slip speed V_rel over the contact time; its sign tells forward (> 0) from
        backward (< 0) continuous slip.
    one_tol : float
        Tolerance of τ_rel = 1 for pure rolling.

    Returns
    -------
    Regime
        The regime; the order of the tests is the order of the checks below.

    """
    if contact_fraction <= 0.0:
        return Regime.NO_CONTACT
    if contact_fraction < 1.0:
        return Regime.INTERMITTENT_RUB
    if tau_rel >= 1.0 - one_tol:
        return Regime.PURE_ROLLING
    if tau_rel > 0.0:
        return Regime.STICK_SLIP
    if crossings > 0:
        return Regime.CONTINUOUS_CROSSING
    return Regime.FORWARD_RUB if mean_vrel > 0.0 else Regime.BACKWARD_SLIP
