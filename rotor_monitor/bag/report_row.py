"""
The report's table: one row per analysed window, its columns and their types.

:class:`WindowRow` holds what the report lists per window (stamp, speed, regime,
confidence, τ_rel, whirl, backward/forward ratio, 1X amplitude and phase per probe, the
friction estimate, and the status level and message the node would publish then); the
analysis (:mod:`rotor_monitor.bag.analyze`) builds one per window view, and the writers
(:mod:`rotor_monitor.bag.cli`) lay the rows out as CSV or Parquet by :data:`COLUMNS` and
:data:`COLUMN_TYPES`.

1X phase convention: a probe at angle a reads the 1X part |C| cos(θ + arg C), with
C = F e^{-ia} + conj(B) e^{ia} from the forward and backward 1X phasors F, B of the
orbit; its phase is the phase lag -arg C in [0°, 360°), the rotor angle after the
keyphasor mark at which the probe's 1X reading peaks.  The forward and backward phases
are arg F and -arg B (where the 1X circles are at the keyphasor, in the frame).
"""

from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Any, Dict, List, Optional, Tuple


@dataclass(frozen=True)
class WindowRow:
    """
    One analysed window of the report (SI units; NaN where undefined).

    Attributes
    ----------
    stamp_s : float
        Time of the window's last sample [s] (the stream's stamps).
    t_s : float
        The same from the first probe block of the bag [s].
    speed_rpm : float
        Rotor speed from the keyphasor [rpm].
    regime, regime_reason : str
        Estimated regime and why.
    confidence, tau_rel, contact_fraction : float
        Regime confidence, sticking fraction τ_rel, fraction of samples in contact.
    whirl_frequency_hz : float
        Mean whirl frequency (negative: backward) [Hz].
    whirl_direction : str
        'forward', 'backward' or 'none'.
    backward_forward_ratio, backward_line_hz : float
        Dominant backward line / forward 1X, and that line's frequency [Hz].
    forward_1x_m, forward_1x_phase_deg, backward_1x_m, backward_1x_phase_deg : float
        1X forward and backward circles: radius (0-pk) [m] and phase [deg].
    probe_x_1x_m, probe_x_1x_phase_deg, probe_y_1x_m, probe_y_1x_phase_deg : float
        Each probe's 1X reading: amplitude (0-pk) [m] and phase lag [deg].
    omega_over_omega_c : float
        Ω / Ω_c (at ``mu_used``).
    mu_used, mu_source : float, str
        The μ of the window's analytic check and where it came from: 'estimate' (the
        friction estimate, once the data bound it on both sides) or 'typed' (``mu``).
    friction_mu, friction_mu_lo, friction_mu_hi : float
        The detector's latest friction estimate then: posterior median of μ and its 95 %
        interval (NaN before the first estimate, or with ``friction_estimation`` off).
    friction_mu_min, friction_mu_max : float
        The μ range the data allow.
    friction_mu_lower_bounded, friction_mu_upper_bounded : bool or None
        Whether the data (not the prior) bound μ from below / above (None: no estimate).
    friction_gamma : float
        γ of the estimate (the typed γ unless ``estimate_gamma``).
    friction_omega_c_rpm, friction_omega_c_lo_rpm, friction_omega_c_hi_rpm : float
        Critical speed Ω_c (Eq. 19) over the posterior: median and interval [rpm] (inf
        where μ ≤ μ_lim).
    friction_speed_ratio, friction_speed_ratio_lo, friction_speed_ratio_hi : float
        Speed / Ω_c and its interval.
    friction_rpm_to_omega_c, friction_rpm_to_omega_c_lo, friction_rpm_to_omega_c_hi : float
        Ω_c − speed and its interval [rpm] (negative: above Ω_c).
    friction_p_whip_possible : float
        Posterior probability that the speed is at or above Ω_c.
    friction_windows : int
        Windows the estimator had taken then (fewer than the windows so far: it lags).
    friction_pending_columns : int or None
        Speed bins whose core columns were still being computed (None: no estimate).
    level : str
        Status level then: 'OK', 'WARN', 'ERROR' (input faults included).
    status : str
        The status message the node would publish then.

    """

    stamp_s: float
    t_s: float
    speed_rpm: float
    regime: str
    regime_reason: str
    confidence: float
    tau_rel: float
    contact_fraction: float
    whirl_frequency_hz: float
    whirl_direction: str
    backward_forward_ratio: float
    backward_line_hz: float
    forward_1x_m: float
    forward_1x_phase_deg: float
    backward_1x_m: float
    backward_1x_phase_deg: float
    probe_x_1x_m: float
    probe_x_1x_phase_deg: float
    probe_y_1x_m: float
    probe_y_1x_phase_deg: float
    omega_over_omega_c: float
    mu_used: float
    mu_source: str
    friction_mu: float
    friction_mu_lo: float
    friction_mu_hi: float
    friction_mu_min: float
    friction_mu_max: float
    friction_mu_lower_bounded: Optional[bool]
    friction_mu_upper_bounded: Optional[bool]
    friction_gamma: float
    friction_omega_c_rpm: float
    friction_omega_c_lo_rpm: float
    friction_omega_c_hi_rpm: float
    friction_speed_ratio: float
    friction_speed_ratio_lo: float
    friction_speed_ratio_hi: float
    friction_rpm_to_omega_c: float
    friction_rpm_to_omega_c_lo: float
    friction_rpm_to_omega_c_hi: float
    friction_p_whip_possible: float
    friction_windows: int
    friction_pending_columns: Optional[int]
    level: str
    status: str


#: Column names of the report, in order.
COLUMNS = tuple(f.name for f in fields(WindowRow))

#: Python type of each column ('float', 'str', 'int', 'bool'; those of 'Optional[...]'
#: are empty where undefined), for the Parquet schema.
COLUMN_TYPES = {f.name: str(f.type).replace('Optional[', '').rstrip(']')
                for f in fields(WindowRow)}

#: Columns copied from the estimate's field of the same name (``friction_<field>``).
_ESTIMATE_COLUMNS = ('mu', 'mu_lo', 'mu_hi', 'mu_min', 'mu_max', 'mu_lower_bounded',
                     'mu_upper_bounded', 'gamma', 'omega_c_rpm', 'speed_ratio',
                     'speed_ratio_lo', 'speed_ratio_hi', 'rpm_to_omega_c',
                     'rpm_to_omega_c_lo', 'rpm_to_omega_c_hi', 'p_whip_possible')


def friction_columns(snapshot: Any, scale: Any) -> Dict[str, Any]:
    """
    Return the ``friction_*`` columns of a window from the detector's latest estimate.

    Parameters
    ----------
    snapshot : FrictionSnapshot or None
        ``DetectorCore.friction.latest`` (None: friction estimation off).
    scale : MachineScale
        The machine's scale (Ω_c's interval in rpm).

    """
    e = None if snapshot is None else snapshot.estimate
    if e is None:
        out: Dict[str, Any] = {f'friction_{k}': math.nan for k in _ESTIMATE_COLUMNS}
        out.update(friction_mu_lower_bounded=None, friction_mu_upper_bounded=None,
                   friction_omega_c_lo_rpm=math.nan, friction_omega_c_hi_rpm=math.nan,
                   friction_pending_columns=None)
    else:
        # Some summaries are NumPy scalars: plain Python values for CSV and Parquet.
        out = {f'friction_{k}': getattr(e, k).item() if hasattr(getattr(e, k), 'item')
               else getattr(e, k) for k in _ESTIMATE_COLUMNS}
        out.update(friction_omega_c_lo_rpm=float(scale.speed_rpm(e.omega_c_lo)),
                   friction_omega_c_hi_rpm=float(scale.speed_rpm(e.omega_c_hi)),
                   friction_pending_columns=int(e.pending_columns))
    out['friction_windows'] = 0 if snapshot is None else int(snapshot.windows)
    return out


def phase_deg(z: complex) -> float:
    """Return the argument of a phasor in [0°, 360°)."""
    return math.degrees(math.atan2(z.imag, z.real)) % 360.0


def probe_1x(fwd: complex, bwd: complex, angle_rad: float) -> Tuple[float, float]:
    """
    Return a probe's 1X reading: amplitude (0-pk) and phase lag [deg].

    Parameters
    ----------
    fwd, bwd : complex
        Forward and backward 1X phasors of the orbit (z = F e^{iθ} + B e^{-iθ}).
    angle_rad : float
        The probe's mounting angle.

    """
    c = fwd * complex(math.cos(-angle_rad), math.sin(-angle_rad)) + \
        bwd.conjugate() * complex(math.cos(angle_rad), math.sin(angle_rad))
    return abs(c), (-math.degrees(math.atan2(c.imag, c.real))) % 360.0


def row_values(row: WindowRow) -> List[Any]:
    """Return a row's values in column order (without dataclasses.asdict's deep copies)."""
    return [getattr(row, c) for c in COLUMNS]
