"""
One analysis window's result in SI, built once, and what is made from it.

:func:`build_report` turns a :class:`rotor_monitor.dsp.WindowResult` (nondimensional
kinematics, SI orbit and spectrum) into a :class:`WindowReport` through the machine's
conversions (:class:`rotor_monitor.core.machine.Machine`); the status key/values
(:mod:`rotor_monitor.detector.status`), the ``whirl`` topic (:func:`whirl_status`) and
the Rerun view (:func:`window_view`) all read that one record.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, List, Optional, Tuple

import numpy as np

from rotor_monitor.core.machine import Machine
from rotor_monitor.core.regimes import Regime
from rotor_monitor.dsp.orbit import probe_pkpk
from rotor_monitor.interface.diagnostics import fmt, OK, Status
from rotor_monitor.viz import WindowView


@dataclass
class WindowReport:
    """
    The numbers and arrays reported about one analysis window (SI unless noted).

    Attributes
    ----------
    stamp_s : float
        Time of the window's last sample [s].
    regime : Regime
        Estimated regime.
    confidence, reason
        Regime confidence in [0, 1] and why it was chosen.
    tau_rel, contact_fraction : float
        Sticking fraction (the τ_rel estimate) and fraction of samples in contact.
    crossings : int
        Zero crossings of V_rel without sticking.
    whirl_hz, whirl_direction
        Mean whirl frequency φ'·f_n (negative: backward) [Hz]; 'forward', 'backward',
        'none'.
    speed_rpm, omega : float
        Rotor speed from the keyphasor [rpm], and nondimensional Ω.
    omega_c, omega_ratio, critical_rpm, mu_lim : float
        Ω_c of Eq. (19) (NaN: μ ≤ μ_lim), Ω / Ω_c, Ω_c in rpm, μ_lim.
    rolling_possible, rolling_observed, disagreement, analytic_note
        The analytic check and its summary text.
    mu_used, mu_source : float, str
        μ of the analytic check and where it came from: 'estimate' (the friction
        estimator, bounded on both sides) or 'typed' (the parameter ``mu``).
    forward_1x_m, backward_1x_m : float
        1X forward and backward lines of the full spectrum (0-pk) [m].
    backward_hz, backward_amp_m, forward_hz, forward_amp_m : float
        Dominant backward and forward lines of the full spectrum [Hz], [m].
    backward_forward_ratio : float
        Dominant backward line / forward 1X.
    precession : str
        Precession of the 1X ellipse: 'forward', 'backward' or 'line'.
    ellipse_forward_m, ellipse_backward_m, semi_major_m, semi_minor_m : float
        Radii of the 1X ellipse's circles and its semi-axes [m].
    inclination_deg : float
        Inclination of the 1X ellipse [deg] (NaN for a circle).
    fwd_1x, bwd_1x : complex or None
        1X forward and backward circle amplitudes (phase at the keyphasor) [m].
    radius_max_m, radius_mean_m, clearance_m, max_over_clearance : float
        Orbit size against the clearance.
    detection_limit_m_s, detection_limit_rel : float
        Smallest peak slip speed the window tells from sticking [m/s], and as a fraction
        of the rolling speed ω r_d.
    statement : str
        The regime in words with the slips the window cannot exclude.
    scale_error : float
        The probes' common scale error that the window's sticking plateau showed (V_rel
        and τ_rel are corrected for it); 0 when none was seen.
    runout_active : bool
        Whether a slow-roll runout vector was subtracted from the probes.
    runout_source : str
        'none', 'capturing', 'captured' or 'loaded'.
    runout_1x_m : tuple of complex
        1X runout phasors of the X and Y probes [m] (empty without compensation).
    window_stamp_ns : int
        Stamp of the window's first sample [ns].
    duration_s : float
        Window length [s].
    t, x_m, y_m : numpy.ndarray or None
        Sample times [s] and the unfiltered orbit [m] of the window.
    freqs_hz, amp_m : numpy.ndarray or None
        Full spectrum: signed frequencies [Hz], 0-pk amplitudes [m].
    vrel_m_s, sticking : numpy.ndarray or None
        Slip speed rebuilt from the probes [m/s] and the sticking samples.

    """

    stamp_s: float
    regime: Regime
    confidence: float = math.nan
    reason: str = ''
    tau_rel: float = math.nan
    contact_fraction: float = math.nan
    crossings: int = 0
    whirl_hz: float = math.nan
    whirl_direction: str = 'none'
    speed_rpm: float = math.nan
    omega: float = math.nan
    omega_c: float = math.nan
    omega_ratio: float = math.nan
    critical_rpm: float = math.nan
    mu_lim: float = math.nan
    rolling_possible: bool = False
    rolling_observed: bool = False
    disagreement: bool = False
    analytic_note: str = ''
    mu_used: float = math.nan
    mu_source: str = 'typed'
    forward_1x_m: float = math.nan
    backward_1x_m: float = math.nan
    backward_hz: float = math.nan
    backward_amp_m: float = math.nan
    forward_hz: float = math.nan
    forward_amp_m: float = math.nan
    backward_forward_ratio: float = math.nan
    precession: str = 'line'
    ellipse_forward_m: float = math.nan
    ellipse_backward_m: float = math.nan
    semi_major_m: float = math.nan
    semi_minor_m: float = math.nan
    inclination_deg: float = math.nan
    fwd_1x: Optional[complex] = None
    bwd_1x: Optional[complex] = None
    radius_max_m: float = math.nan
    radius_mean_m: float = math.nan
    clearance_m: float = math.nan
    max_over_clearance: float = math.nan
    detection_limit_m_s: float = math.nan
    detection_limit_rel: float = math.nan
    statement: str = ''
    scale_error: float = 0.0
    runout_active: bool = False
    runout_source: str = 'none'
    runout_1x_m: Tuple[complex, ...] = ()
    window_stamp_ns: int = 0
    duration_s: float = math.nan
    t: Optional[np.ndarray] = None
    x_m: Optional[np.ndarray] = None
    y_m: Optional[np.ndarray] = None
    freqs_hz: Optional[np.ndarray] = None
    amp_m: Optional[np.ndarray] = None
    vrel_m_s: Optional[np.ndarray] = None
    sticking: Optional[np.ndarray] = None


def build_report(result: Any, machine: Machine, t: np.ndarray) -> WindowReport:
    """
    Build the report of one analysed window.

    Parameters
    ----------
    result : rotor_monitor.dsp.WindowResult
        The analysis of the window.
    machine : Machine
        The monitored machine (its conversions to SI).
    t : numpy.ndarray
        Sample times of the window [s].

    Returns
    -------
    WindowReport

    """
    kin, reg, chk, lines, ell, orb = (result.kinematics, result.regime, result.analytic,
                                      result.lines, result.ellipse, result.orbit)
    incl = ell.inclination_rad
    runout = result.runout
    stamp_ns = result.stamp_ns if result.stamp_ns is not None else int(round(float(t[0]) * 1e9))
    return WindowReport(
        stamp_s=float(t[-1]), regime=reg.regime, confidence=float(reg.confidence),
        reason=reg.reason, tau_rel=float(kin.stick_fraction),
        contact_fraction=float(kin.contact_fraction), crossings=int(kin.crossings),
        whirl_hz=float(kin.whirl_hz), whirl_direction=kin.whirl_direction,
        speed_rpm=float(machine.rpm(kin.omega_mean)), omega=float(kin.omega_mean),
        omega_c=float(chk.omega_c), omega_ratio=float(chk.omega_ratio),
        critical_rpm=float(machine.rpm(chk.omega_c)), mu_lim=float(chk.mu_lim),
        rolling_possible=bool(chk.rolling_possible),
        rolling_observed=bool(chk.rolling_observed), disagreement=bool(chk.disagreement),
        analytic_note=chk.note, forward_1x_m=float(lines.forward_1x),
        backward_1x_m=float(lines.backward_1x), backward_hz=float(lines.backward_hz),
        backward_amp_m=float(lines.backward_amp), forward_hz=float(lines.forward_hz),
        forward_amp_m=float(lines.forward_amp),
        backward_forward_ratio=float(lines.backward_to_1x), precession=ell.precession,
        ellipse_forward_m=float(ell.forward_radius),
        ellipse_backward_m=float(ell.backward_radius), semi_major_m=float(ell.semi_major),
        semi_minor_m=float(ell.semi_minor),
        inclination_deg=math.degrees(incl) if math.isfinite(incl) else math.nan,
        fwd_1x=ell.forward, bwd_1x=ell.backward, radius_max_m=float(orb.radius_max),
        radius_mean_m=float(orb.radius_mean), clearance_m=float(orb.clearance),
        max_over_clearance=float(orb.max_over_clearance),
        detection_limit_m_s=float(result.detection_limit_m_s),
        detection_limit_rel=float(result.detection_limit_rel), statement=result.statement,
        scale_error=float(kin.scale_error),
        runout_active=bool(runout is not None and runout.active),
        runout_source=runout.source if runout is not None else 'none',
        runout_1x_m=tuple(runout.vector_m[0]) if runout is not None and runout.vector_m
        else (),
        window_stamp_ns=int(stamp_ns), duration_s=float(result.duration_s),
        t=t, x_m=result.x_m, y_m=result.y_m, freqs_hz=result.spectrum.freqs_hz,
        amp_m=result.spectrum.amplitude, vrel_m_s=machine.slip_speed_m_s(kin.vrel),
        sticking=kin.stick)


def whirl_values(r: WindowReport) -> List[Tuple[str, str]]:
    """Return the key/values of the ``whirl`` topic (docs/detector.md)."""
    return [
        ('window_stamp_ns', str(r.window_stamp_ns)),
        ('window_duration_s', fmt(r.duration_s)),
        ('speed_rpm', fmt(r.speed_rpm)),
        ('whirl_frequency_hz', fmt(r.whirl_hz)),
        ('whirl_direction', r.whirl_direction),
        ('forward_1x_m', fmt(r.ellipse_forward_m)),
        ('backward_1x_m', fmt(r.ellipse_backward_m)),
        ('semi_major_1x_m', fmt(r.semi_major_m)),
        ('semi_minor_1x_m', fmt(r.semi_minor_m)),
        ('inclination_1x_deg', fmt(r.inclination_deg)
         if math.isfinite(r.inclination_deg) else 'nan'),
        ('precession_1x', r.precession),
        ('backward_line_hz', fmt(r.backward_hz)),
        ('backward_line_m', fmt(r.backward_amp_m)),
        ('forward_line_hz', fmt(r.forward_hz)),
        ('forward_line_m', fmt(r.forward_amp_m)),
        ('backward_forward_ratio', fmt(r.backward_forward_ratio)),
        ('orbit_radius_max_m', fmt(r.radius_max_m)),
        ('orbit_radius_mean_m', fmt(r.radius_mean_m)),
        ('clearance_m', fmt(r.clearance_m)),
        ('orbit_max_over_clearance', fmt(r.max_over_clearance)),
    ]


def whirl_status(r: WindowReport, name: str, machine_name: str) -> Status:
    """Return the ``whirl`` status of a window: level OK, the direction and frequency."""
    return Status(OK, name, f'{r.whirl_direction} whirl {r.whirl_hz:+.2f} Hz', machine_name,
                  whirl_values(r))


def window_view(r: WindowReport, level: str, new_from_s: float, orbit_points: int,
                reason: str = '', probe_angles_rad: Optional[Tuple[float, float]] = None
                ) -> WindowView:
    """
    Adapt a report to the Rerun logger's :class:`~rotor_monitor.viz.WindowView`.

    Parameters
    ----------
    r : WindowReport
        The window.
    level : str
        The level name of the regime.
    new_from_s : float
        Samples after this time are new: each sample's V_rel is drawn once although the
        windows overlap (the new samples are a tail of the sorted window).
    orbit_points : int
        Newest samples drawn as the orbit.
    reason : str
        Why the level is what it is (the status text of the regime).
    probe_angles_rad : tuple of float, optional
        Probe mounting angles: the direct pk-pk per probe is that of the window's orbit
        projected on each probe axis (the readings the shaft position came from).

    """
    new = slice(int(np.searchsorted(r.t, new_from_s, side='right')), None)
    k = orbit_points
    return WindowView(
        stamp=r.stamp_s, orbit_x=r.x_m[-k:], orbit_y=r.y_m[-k:], freqs_hz=r.freqs_hz,
        amp_m=r.amp_m, regime=r.regime.value, level=level, fwd_1x=r.fwd_1x,
        bwd_1x=r.bwd_1x, t_kin=r.t[new], vrel_m_s=r.vrel_m_s[new], sticking=r.sticking[new],
        confidence=r.confidence, tau_rel=r.tau_rel, contact_fraction=r.contact_fraction,
        whirl_hz=r.whirl_hz, one_x_hz=r.speed_rpm / 60.0, bf_ratio=r.backward_forward_ratio,
        speed_rpm=r.speed_rpm, critical_rpm=r.critical_rpm, reason=reason,
        omega_ratio=r.omega_ratio, rolling_possible=r.rolling_possible,
        disagreement=r.disagreement, max_over_clearance=r.max_over_clearance,
        probe_pkpk_m=None if probe_angles_rad is None
        else probe_pkpk(r.x_m, r.y_m, probe_angles_rad),
        backward_line=(r.backward_hz, r.backward_amp_m),
        forward_line=(r.forward_hz, r.forward_amp_m))
