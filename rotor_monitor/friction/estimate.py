"""
What the friction estimator reports: :class:`FrictionEstimate` and :class:`TypedMuCheck`.

:class:`rotor_monitor.friction.estimator.FrictionEstimator` returns them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict


@dataclass(frozen=True)
class FrictionEstimate:
    """
    The friction estimate after the windows seen so far (nondimensional unless [rpm]).

    Attributes
    ----------
    mu, mu_lo, mu_hi : float
        Posterior median of μ and its interval (``level``).
    mu_min, mu_max : float
        The range of μ the data allow: where the posterior density is at least 0.1 % of
        its peak (with a one-sided bound, mu_lo and mu_hi are set by the prior).
    mu_lower_bounded, mu_upper_bounded : bool
        Whether the data (not the prior) bound μ from below / above.
    gamma, gamma_lo, gamma_hi : float
        γ (the given value three times when γ is known).
    mu_lim, mu_lim_lo, mu_lim_hi : float
        μ_lim = 2ζ sqrt(β + 1) + γ and its interval.
    omega_c, omega_c_lo, omega_c_hi : float
        Critical speed Ω_c (Eq. 19) median and interval; inf where μ ≤ μ_lim (no rolling
        at any speed).
    omega : float
        Speed of the latest window.
    speed_ratio, speed_ratio_lo, speed_ratio_hi : float
        Ω / Ω_c (0 when Ω_c is inf); lo uses Ω_c_hi.
    omega_c_rpm, rpm_to_omega_c, rpm_to_omega_c_lo, rpm_to_omega_c_hi : float
        Ω_c in rpm and (Ω_c − Ω) in rpm with its interval (negative: above Ω_c).
    p_whip_possible : float
        Posterior probability that Ω ≥ Ω_c at the current speed (dry whip can be held).
    windows, backward_windows, onsets, pending_columns : int
        Windows seen, of them with backward whirl, coast-down onsets found, core columns
        still being computed (their windows are not in the estimate yet).
    text : str
        One-line summary for /diagnostics.

    """

    mu: float
    mu_lo: float
    mu_hi: float
    mu_min: float
    mu_max: float
    mu_lower_bounded: bool
    mu_upper_bounded: bool
    gamma: float
    gamma_lo: float
    gamma_hi: float
    mu_lim: float
    mu_lim_lo: float
    mu_lim_hi: float
    omega_c: float
    omega_c_lo: float
    omega_c_hi: float
    omega: float
    speed_ratio: float
    speed_ratio_lo: float
    speed_ratio_hi: float
    omega_c_rpm: float
    rpm_to_omega_c: float
    rpm_to_omega_c_lo: float
    rpm_to_omega_c_hi: float
    p_whip_possible: float
    windows: int
    backward_windows: int
    onsets: int
    pending_columns: int
    text: str

    def as_dict(self) -> Dict[str, Any]:
        """Return a plain dict (floats, ints, bools and the text)."""
        return asdict(self)


@dataclass(frozen=True)
class TypedMuCheck:
    """
    A typed μ against the estimate.

    Attributes
    ----------
    mu : float
        The typed value.
    tail_probability : float
        Posterior probability of μ beyond the typed value on the side away from the
        median (small: the typed μ is implausible).
    flagged : bool
        The typed μ is far outside the interval: tail probability < 1e-3 and more than
        10 % (relative) outside it.
    text : str
        One line for /diagnostics.

    """

    mu: float
    tail_probability: float
    flagged: bool
    text: str
