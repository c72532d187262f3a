"""
What one detector window tells about the friction coefficient μ (and γ).

The closed forms used here are the paper's unbalance-free rolling analysis (docs/model.md):

* steady pure rolling at Ω with radius R needs  μ (R − R0) ≥ 2ζ Ω Rd + γ R,
  a *lower bound* μ ≥ (2ζ Ω Rd + γ R) / (R − R0) (:func:`rolling_bound`);
* on the analytic rolling radius that bound is μ_c(Ω), the exact inverse of Eq. (19)
  (:func:`critical_mu`): Ω_c(μ_c(Ω)) = Ω;
* a stick–slip window's τ_rel is a function τ_rel(Ω, μ, γ) of the exact core
  (:mod:`rotor_monitor.friction.surrogate`);
* the speed at which backward whirl is lost on a coast-down is Ω_c(μ, γ) (the core's
  coast-downs lose the last sticking 0.1–0.3 % above Eq. 19 when slow and up to ~47 τ
  of ramp below it when fast, docs/friction.md), so a bracket [Ω_lo, Ω_hi] of that
  speed brackets μ between μ_c(Ω_hi) and μ_c(Ω_lo) (:class:`CoastDownOnset`).

Windows without backward whirl (forward rub, intermittent rub, no contact) carry no
information on μ: forward and backward whirl coexist for most (Ω, μ) (the backward start
and the forward start of the core end in different regimes), so a rotor that was never
pushed into backward whirl rubs forward whatever μ is.  Only a window *leaving* backward
whirl on a falling speed says something (the onset); see docs/friction.md.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional

import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime

#: Regimes of a rotor in full-contact backward whirl: they carry a τ_rel observation.
BACKWARD_REGIMES = frozenset({Regime.PURE_ROLLING, Regime.STICK_SLIP})

#: Regimes a rotor falls into when it loses backward whirl (the end of a coast-down onset).
LOST_REGIMES = frozenset({Regime.FORWARD_RUB, Regime.INTERMITTENT_RUB, Regime.NO_CONTACT})


def rolling_bound(omega: ArrayLike, radius: ArrayLike, machine: RotorParams,
                  gamma: ArrayLike) -> np.ndarray:
    """
    Lower bound on μ from steady pure rolling at speed Ω with radius R.

    μ ≥ (2ζ Ω Rd + γ R) / (R − R0), the rolling condition of docs/model.md solved for μ.

    Parameters
    ----------
    omega : array_like
        Nondimensional speed Ω.
    radius : array_like
        Rolling radius R (nondimensional, measured or analytic); must exceed R0.
    machine : RotorParams
        β, ζ, R0, Rd of the machine (its μ, γ and Ω are not used).
    gamma : array_like
        Cross-coupling stiffness γ (broadcasts, e.g. over a γ grid).

    Returns
    -------
    numpy.ndarray
        The bound; +inf where R ≤ R0 (no contact solution: nothing can hold it).

    """
    omega, radius, gamma = (np.asarray(v, dtype=float) for v in (omega, radius, gamma))
    gap = radius - machine.r0
    num = 2.0 * machine.zeta * omega * machine.rd + gamma * radius
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.where(gap > 0, num / np.where(gap > 0, gap, 1.0), np.inf)


def rolling_bound_slope(omega: ArrayLike, radius: ArrayLike, machine: RotorParams,
                        gamma: ArrayLike) -> np.ndarray:
    """d(rolling_bound)/dR = −(2ζ Ω Rd + γ R0) / (R − R0)², for the radius error."""
    omega, radius, gamma = (np.asarray(v, dtype=float) for v in (omega, radius, gamma))
    gap = np.maximum(radius - machine.r0, 1e-12)
    return -(2.0 * machine.zeta * omega * machine.rd + gamma * machine.r0) / gap ** 2


def critical_mu(omega: ArrayLike, machine: RotorParams, gamma: ArrayLike) -> np.ndarray:
    """
    Friction μ_c(Ω) whose critical speed Ω_c (Eq. 19) is Ω: the inverse of Eq. (19).

    It is the rolling bound on the analytic rolling radius R(Ω) (the positive root of
    (β + 1) R² − R0 R − Ω² Rd² = 0), so it is exact, not a numerical inversion.

    Parameters
    ----------
    omega : array_like
        Speed Ω > 0.
    machine : RotorParams
        β, ζ, R0, Rd of the machine.
    gamma : array_like
        γ (broadcasts).

    Returns
    -------
    numpy.ndarray
        μ_c(Ω) > μ_lim; it falls with Ω towards μ_lim = 2ζ sqrt(β + 1) + γ.  +inf for
        Ω ≤ R0 sqrt(β) / Rd, where the rolling radius is inside the clearance (Ω_c tends
        to that speed as μ → ∞).

    """
    omega = np.asarray(omega, dtype=float)
    r = rolling_radius(omega, machine.beta, machine.r0, machine.rd)
    return rolling_bound(omega, r, machine, gamma)


@dataclass(frozen=True)
class WindowObservation:
    """
    What the friction estimator needs from one detector window.

    Parameters
    ----------
    stamp_s : float
        Time of the window start [s] (orders windows; a coast-down onset needs
        consecutive windows).
    duration_s : float
        Window length [s].
    omega : float
        Mean nondimensional speed Ω of the window (``WindowResult.omega``).
    regime : Regime or str
        The detector's regime of the window.
    tau_rel : float
        The detector's sticking fraction (``kinematics.stick_fraction``).
    radius : float
        Mean radius R of the window, nondimensional (``kinematics.r`` mean); nan if
        unknown (then a rolling window gives no closed-form bound).
    tau_sigma : float
        Random error of ``tau_rel`` of one window (default: the detector's measured
        scatter, docs/friction.md).
    radius_sigma : float
        Error of ``radius`` (nondimensional).
    omega_first, omega_last : float, optional
        Speed at the first and last sample of the window (a ramp); default ``omega``.

    Raises
    ------
    ValueError
        On a non-finite speed, time or τ_rel outside [0, 1]; the message names the field.

    """

    stamp_s: float
    duration_s: float
    omega: float
    regime: Regime
    tau_rel: float
    radius: float = math.nan
    tau_sigma: float = 0.01
    radius_sigma: float = 0.01
    omega_first: Optional[float] = None
    omega_last: Optional[float] = None

    def __post_init__(self) -> None:
        object.__setattr__(self, 'regime', Regime(self.regime))
        for name in ('stamp_s', 'duration_s', 'omega', 'tau_rel', 'tau_sigma',
                     'radius_sigma'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'window observation: {name} must be a finite number, '
                                 f'got {v!r}')
        if self.omega < 0 or self.duration_s < 0:
            raise ValueError(f'window observation: omega and duration_s must be >= 0, got '
                             f'{self.omega!r}, {self.duration_s!r}')
        if not 0.0 <= self.tau_rel <= 1.0:
            raise ValueError(f'window observation: tau_rel must be in [0, 1], got '
                             f'{self.tau_rel!r}')
        if self.tau_sigma <= 0 or self.radius_sigma <= 0:
            raise ValueError('window observation: tau_sigma and radius_sigma must be > 0')
        for name in ('omega_first', 'omega_last'):
            v = getattr(self, name)
            if v is None:
                object.__setattr__(self, name, float(self.omega))
            elif not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f'window observation: {name} must be a finite number >= 0, '
                                 f'got {v!r}')

    @property
    def backward(self) -> bool:
        """Whether the window shows full-contact backward whirl (rolling or stick–slip)."""
        return self.regime in BACKWARD_REGIMES

    @classmethod
    def from_window(cls, result, tau_sigma: float = 0.02,
                    radius_sigma: Optional[float] = None) -> 'WindowObservation':
        """
        Build the observation from a ``rotor_monitor.dsp.WindowResult``.

        Parameters
        ----------
        result : rotor_monitor.dsp.WindowResult
            One analysed window.
        tau_sigma : float
            Random error of the window's τ_rel (0.02: the scatter measured on the base
            machine's stick–slip windows with 1 µm probe noise, docs/friction.md).
        radius_sigma : float, optional
            Error of the mean radius; default: the window's noise σ of R over the
            square root of its sample count, floored at 1e-3.

        """
        kin = result.kinematics
        r = np.asarray(kin.r, dtype=float)
        om = np.asarray(kin.omega, dtype=float)
        if radius_sigma is None:
            radius_sigma = max(1e-3, float(kin.noise_sigma) / math.sqrt(max(r.size, 1)))
        return cls(stamp_s=float(result.stamp_s), duration_s=float(result.duration_s),
                   omega=float(kin.omega_mean), regime=result.regime.regime,
                   tau_rel=float(min(1.0, max(0.0, kin.stick_fraction))),
                   radius=float(r.mean()) if r.size else math.nan, tau_sigma=tau_sigma,
                   radius_sigma=radius_sigma, omega_first=float(om[0]) if om.size else None,
                   omega_last=float(om[-1]) if om.size else None)


@dataclass(frozen=True)
class CoastDownOnset:
    """
    Backward whirl lost on a falling speed: the loss happened at some Ω in [lo, hi].

    Attributes
    ----------
    omega_lo, omega_hi : float
        The bracket: the last speed of the first window without backward whirl and the
        first speed of the last window with it (the estimator widens the latter by the
        speed lost while backward whirl outlives Ω_c on the ramp).
    stamp_s : float
        Start of the window that showed the loss [s].

    """

    omega_lo: float
    omega_hi: float
    stamp_s: float

    def mu_bracket(self, machine: RotorParams, gamma: float) -> tuple:
        """μ between μ_c(Ω_hi) and μ_c(Ω_lo) (μ_c falls with Ω), for a given γ."""
        lo = float(critical_mu(self.omega_hi, machine, gamma))
        hi = float(critical_mu(max(self.omega_lo, 1e-9), machine, gamma))
        return lo, hi
