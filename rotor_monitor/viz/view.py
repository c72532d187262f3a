"""What the logger draws for one analysis window (:class:`WindowView`) and its geometry."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple

import numpy as np


@dataclass(frozen=True)
class FrictionView:
    """
    The friction estimate at a window (rotor_monitor.friction), drawn as trends.

    Parameters
    ----------
    mu, mu_lo, mu_hi : float
        Estimated μ and its 95 % interval.
    typed_mu : float
        The μ typed into the detector.
    speed_ratio, speed_ratio_lo, speed_ratio_hi : float
        Speed / Ω_c from the estimate, and its interval.
    omega_c_rpm, omega_c_lo_rpm, omega_c_hi_rpm : float
        Ω_c from the estimate and its interval [rpm] (inf: no dry whip at any speed).
    rpm_to_omega_c : float
        Ω_c − speed [rpm] (negative: above Ω_c).

    """

    mu: float
    mu_lo: float
    mu_hi: float
    typed_mu: float = math.nan
    speed_ratio: float = math.nan
    speed_ratio_lo: float = math.nan
    speed_ratio_hi: float = math.nan
    omega_c_rpm: float = math.nan
    omega_c_lo_rpm: float = math.nan
    omega_c_hi_rpm: float = math.nan
    rpm_to_omega_c: float = math.nan


@dataclass
class WindowView:
    """
    What the logger draws for one analysis window (SI units, frame ``rotor_probe_plane``).

    Every field after the spectrum has a default, so a caller sets what it has.

    Parameters
    ----------
    stamp : float
        Time of the window on the ``stamp`` timeline [s] (its last sample).
    orbit_x, orbit_y : numpy.ndarray
        Unfiltered shaft position in the frame [m] (decimated by the caller if wanted).
    freqs_hz, amp_m : numpy.ndarray
        Full spectrum: signed frequencies [Hz] (ascending) and 0-pk whirl amplitudes [m].
    regime : str
        Regime name (a :class:`rotor_monitor.core.regimes.Regime` value).
    level : str
        Status level of the window: 'OK', 'WARN', 'ERROR' or 'STALE'.
    fwd_1x, bwd_1x : complex or None
        1X forward and backward circle amplitudes (complex, phase at the keyphasor) [m].
    t_kin, vrel_m_s, sticking : numpy.ndarray or None
        Kinematics of the samples new in this window: times [s], slip speed V_rel [m/s]
        and whether each sample sticks (pure rolling).
    confidence, tau_rel, contact_fraction : float
        Regime confidence in [0, 1], τ_rel estimate, fraction of samples in contact.
    whirl_hz, one_x_hz, bf_ratio : float
        Dominant whirl frequency (signed) [Hz], 1X [Hz], backward/forward amplitude ratio.
    speed_rpm, critical_rpm : float
        Measured rotor speed and the analytic critical speed Ω_c (NaN if none) [rpm].
    reason : str
        Why the level is what it is (the status text), used in the level-change event.
    omega_ratio : float
        Ω/Ω_c (friction can hold pure rolling at ≥ 1; NaN or 0 when Ω_c does not exist).
    rolling_possible, disagreement : bool or None
        The analytic check: rolling possible at this speed; the estimate and the model
        disagree.
    max_over_clearance : float
        Largest orbit radius of the window over the clearance.
    probe_pkpk_m : tuple of float or None
        Direct (unfiltered) peak-to-peak reading of the X and Y probes over the window [m].
    backward_line, forward_line : tuple of float or None
        Dominant backward and forward lines of the spectrum, (frequency [Hz], 0-pk
        amplitude [m]) interpolated between bins, free of the window's scalloping loss
        (the detector's :meth:`FullSpectrumAnalyzer.peak`); None: the tallest bin is
        labelled instead, marked '(bin)'.
    friction : FrictionView or None
        The friction estimate and the margin to dry whip (None: no estimator).

    """

    stamp: float
    orbit_x: np.ndarray
    orbit_y: np.ndarray
    freqs_hz: np.ndarray
    amp_m: np.ndarray
    regime: str = 'undetermined'
    level: str = 'OK'
    fwd_1x: Optional[complex] = None
    bwd_1x: Optional[complex] = None
    t_kin: Optional[np.ndarray] = None
    vrel_m_s: Optional[np.ndarray] = None
    sticking: Optional[np.ndarray] = None
    confidence: float = math.nan
    tau_rel: float = math.nan
    contact_fraction: float = math.nan
    whirl_hz: float = math.nan
    one_x_hz: float = math.nan
    bf_ratio: float = math.nan
    speed_rpm: float = math.nan
    critical_rpm: float = math.nan
    reason: str = ''
    omega_ratio: float = math.nan
    rolling_possible: Optional[bool] = None
    disagreement: Optional[bool] = None
    max_over_clearance: float = math.nan
    probe_pkpk_m: Optional[Tuple[float, float]] = None
    backward_line: Optional[Tuple[float, float]] = None
    forward_line: Optional[Tuple[float, float]] = None
    friction: Optional[FrictionView] = None


def ellipse_points(fwd: complex, bwd: complex, n: int = 129) -> np.ndarray:
    """
    Points of the 1X orbit z(θ) = A₊ e^{iθ} + A₋ e^{−iθ} over one revolution.

    Parameters
    ----------
    fwd, bwd : complex
        Complex amplitudes A₊ (forward circle) and A₋ (backward circle) [any length unit].
    n : int
        Number of points (the first and last coincide, closing the curve).

    Returns
    -------
    numpy.ndarray
        Array (n, 2) of (x, y).

    """
    th = np.linspace(0.0, 2.0 * math.pi, n)
    z = complex(fwd) * np.exp(1j * th) + complex(bwd) * np.exp(-1j * th)
    return np.column_stack([z.real, z.imag])


def probe_1x(fwd: complex, bwd: complex, angle_rad: float) -> Tuple[float, float]:
    """
    1X reading of one probe from the forward and backward 1X circles.

    A probe at angle ``a`` reads d = Re(z e^{−ia}) (rotor_monitor.dsp.geometry), so the
    1X orbit z(θ) = A₊ e^{iθ} + A₋ e^{−iθ} gives d(θ) = Re(P e^{iθ}) with
    P = A₊ e^{−ia} + conj(A₋) e^{ia}: a cosine of 0-pk amplitude |P| that peaks at the
    rotation angle θ = −arg P after the keyphasor mark.

    Parameters
    ----------
    fwd, bwd : complex
        1X forward and backward circles (complex, phase at the keyphasor) [any unit].
    angle_rad : float
        Mounting angle of the probe [rad].

    Returns
    -------
    (amplitude, phase_lag_deg)
        0-pk amplitude [unit of the circles] and phase lag in [0, 360) [deg]: the angle
        the shaft turns from the keyphasor mark to the probe's positive peak (the
        convention of Bode and polar plots).

    """
    p = complex(fwd) * complex(math.cos(angle_rad), -math.sin(angle_rad)) + \
        complex(bwd).conjugate() * complex(math.cos(angle_rad), math.sin(angle_rad))
    return abs(p), math.degrees(-math.atan2(p.imag, p.real)) % 360.0
