"""
The demo's summary: regime reports of the detector and of the sim's truth, merged and compared.

ROS-free: it reads the records of :class:`rotor_monitor.demo.processes.DiagnosticsListener`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Sequence, Tuple

STALE = 'stale'
#: What the summary calls a status before the detector's first analysed window.
NO_WINDOW = 'no_window_yet'
#: diagnostic_msgs/DiagnosticStatus.STALE as an int (the message constant is bytes).
STALE_LEVEL = 3


class Report(NamedTuple):
    """
    One regime report of the detector or of the sim's ground truth.

    Attributes
    ----------
    t : float
        Receive time [s since the sim's first block].
    regime : str
        ``Regime`` value, or ``'stale'``.
    speed_rpm : float
        Rotor speed [rpm] (NaN where unknown).
    tau_rel : float
        Sticking fraction: the detector's τ_rel estimate, or the exact fraction on Σs of
        the sim's block (NaN where not given).

    """

    t: float
    regime: str
    speed_rpm: float
    tau_rel: float = math.nan


@dataclass
class Segment:
    """
    A stretch of time over which a reporter named one regime.

    Attributes
    ----------
    start, end : float
        Time of the first and the last report [s since the start of the run].
    regime : str
        The regime (``Regime`` value, or ``'stale'``).
    reports : int
        Number of reports in the stretch.
    speed_rpm : tuple of float
        Rotor speed at the first and the last report (NaN where unknown).
    tau_rel : tuple of float
        Smallest and largest τ_rel reported in the stretch (NaN where none).

    """

    start: float
    end: float
    regime: str
    reports: int
    speed_rpm: Tuple[float, float]
    tau_rel: Tuple[float, float] = (math.nan, math.nan)


def _span(span: Tuple[float, float], value: float) -> Tuple[float, float]:
    """Widen a (min, max) span by a value, ignoring NaN."""
    if math.isnan(value):
        return span
    lo, hi = span
    return (value if math.isnan(lo) else min(lo, value),
            value if math.isnan(hi) else max(hi, value))


def regime_segments(reports: Sequence[Report]) -> List[Segment]:
    """
    Merge time-ordered regime reports into segments of one regime.

    Parameters
    ----------
    reports : sequence of Report
        Reports in time order.

    Returns
    -------
    list of Segment
        One segment per run of equal consecutive regimes.

    """
    segments: List[Segment] = []
    for rep in reports:
        last = segments[-1] if segments else None
        if last is not None and last.regime == rep.regime:
            last.end, last.reports = rep.t, last.reports + 1
            last.speed_rpm = (last.speed_rpm[0], rep.speed_rpm)
        else:
            last = Segment(rep.t, rep.t, rep.regime, 1, (rep.speed_rpm, rep.speed_rpm))
            segments.append(last)
        last.tau_rel = _span(last.tau_rel, rep.tau_rel)
    return segments


def agreement(detector: Sequence[Report], truth: Sequence[Report]) -> Optional[float]:
    """
    Fraction of detector reports that name the regime the sim's ground truth had then.

    Each detector report is compared with the latest ground-truth report at or before
    it; stale reports, reports before the first analysed window and reports before the
    first ground truth do not count.

    Parameters
    ----------
    detector, truth : sequence of Report
        Time-ordered reports.

    Returns
    -------
    float or None
        The fraction, or None if no report could be compared.

    """
    hits = total = 0
    j = -1
    for rep in detector:
        while j + 1 < len(truth) and truth[j + 1].t <= rep.t:
            j += 1
        if j < 0 or rep.regime in (STALE, NO_WINDOW):
            continue
        total += 1
        hits += rep.regime == truth[j].regime
    return hits / total if total else None


def _speed_rpm(values: Mapping[str, str]) -> float:
    """Return the rotor speed [rpm] a status carries, NaN if none."""
    for key in ('speed_rpm', 'rotor_speed_rpm'):
        if key in values:
            return _float(values[key])
    return math.nan


def _float(text: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def report_source(record: Mapping[str, Any]) -> str:
    """
    Tell who sent a listener record.

    Parameters
    ----------
    record : mapping
        One of :attr:`DiagnosticsListener.records`.

    Returns
    -------
    str
        ``'truth'`` for the sim's ground truth (on ``sim/ground_truth``, or its copy on
        /diagnostics), ``'sim'`` for the sim's driver status, ``'detector'`` otherwise.

    """
    name = record['name'].lower()
    if record['topic'] == 'sim/ground_truth' or name.endswith('ground truth'):
        return 'truth'
    if name.endswith(': driver'):
        return 'sim'
    return 'detector'


def split_reports(records: Sequence[Dict[str, Any]], t0: float,
                  machine: str) -> Tuple[List[Report], List[Report]]:
    """
    Sort listener records into the detector's and the sim's regime reports.

    Parameters
    ----------
    records : sequence of dict
        :attr:`DiagnosticsListener.records`.
    t0 : float
        Monotonic time of the start of the run.
    machine : str
        hardware_id of the monitored machine.

    Returns
    -------
    (detector, truth) : two lists of Report
        The detector's regime statuses on /diagnostics (those with a ``regime`` key;
        ``'stale'`` for a STALE level, ``'no_window_yet'`` for an empty regime) and the
        sim's ground truth from ``sim/ground_truth``; the speed is the latest the sim
        reported where a status does not carry its own.

    """
    detector, truth = [], []
    last_rpm = math.nan
    for rec in records:
        source = report_source(rec)
        if rec['hardware_id'] != machine or source == 'sim':
            continue
        values = rec['values']
        rpm = _speed_rpm(values)
        t = rec['wall'] - t0
        if source == 'truth':
            if rec['topic'] == 'sim/ground_truth':
                last_rpm = rpm if not math.isnan(rpm) else last_rpm
                truth.append(Report(t, values.get('regime', ''), last_rpm,
                                    _float(values.get('stick_fraction', 'nan'))))
            continue
        if 'regime' not in values:
            continue  # the detector's other statuses (e.g. its whirl summary)
        regime = STALE if rec['level'] == STALE_LEVEL else (values['regime'] or NO_WINDOW)
        detector.append(Report(t, regime, rpm if not math.isnan(rpm) else last_rpm,
                               _float(values.get('tau_rel', 'nan'))))
    return detector, truth


def format_segments(title: str, segments: Sequence[Segment]) -> List[str]:
    """Lay out segments as aligned lines under a title."""
    lines = [title]
    if not segments:
        return lines + ['    (no reports)']
    for s in segments:
        a, b = (f'{v:.0f}' if math.isfinite(v) else '?' for v in s.speed_rpm)
        lo, hi = s.tau_rel
        tau = '' if math.isnan(lo) else f'  tau_rel {lo:.3f}' + (
            f'-{hi:.3f}' if f'{hi:.3f}' != f'{lo:.3f}' else '')
        lines.append(f'    {s.start:5.1f} s - {s.end:5.1f} s  {s.regime:<20} '
                     f'{s.reports:4d} reports  {a:>5} -> {b:>5} rpm{tau}')
    return lines


def friction_line(records: Sequence[Dict[str, Any]], t0: float, machine: str
                  ) -> Optional[str]:
    """
    Summarise the detector's latest friction estimate and margin (None before one).

    Parameters
    ----------
    records : sequence of dict
        :attr:`DiagnosticsListener.records`.
    t0 : float
        Wall time of the run's start [s].
    machine : str
        hardware_id of the detector's status.

    Returns
    -------
    str or None
        e.g. ``' 14.0 s   557 rpm  mu 0.201 [0.197, 0.203], dry whip possible from
        ...; speed/Omega_c 0.73 [0.71, 0.75], 207 rpm below Omega_c; model check: mu 0.201
        (estimate); TYPED MU FLAGGED'``.

    """
    for rec in reversed(records):
        v = rec['values']
        if (rec['hardware_id'] != machine or report_source(rec) != 'detector'
                or 'friction_windows' not in v):
            continue
        if 'friction_mu' not in v or v['friction_windows'] == '0':
            return None
        line = (f"{rec['wall'] - t0:5.1f} s  {_speed_rpm(v):5.0f} rpm  {v['friction_text']}; "
                f"speed/Omega_c {_float(v['friction_speed_ratio']):.2f} "
                f"[{_float(v['friction_speed_ratio_lo']):.2f}, "
                f"{_float(v['friction_speed_ratio_hi']):.2f}], "
                f"{_to_omega_c(_float(v['friction_rpm_to_omega_c']))}; model check: mu "
                f"{_float(v.get('mu_used', 'nan')):.3f} ({v.get('mu_source', '?')})")
        if v.get('typed_mu_check', '').startswith('flagged'):
            line += '; TYPED MU FLAGGED'
        return line
    return None


def _to_omega_c(rpm: float) -> str:
    """Distance of the speed to the estimated Ω_c in words (positive: Ω_c is above)."""
    if not math.isfinite(rpm):
        return 'Omega_c unknown'
    return f'{rpm:.0f} rpm below Omega_c' if rpm >= 0 else f'{-rpm:.0f} rpm above Omega_c'
