"""
Per-window trends and the strip charts of the samples (probe traces, slip speed).

Trends carry one value per window and series, on the ``stamp`` and ``rpm`` timelines.

Strip charts are decimated to what their panel can show: the samples of each bucket are
sent as its minimum and maximum (in time order), which draws the same envelope as every
sample would at the panel's width while sending a fraction of the values.
"""

from __future__ import annotations

import math
from typing import Any, Callable, List, Optional, Tuple

import numpy as np

from rotor_monitor.viz import sdk, style
from rotor_monitor.viz.columns import ColumnQueue
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.view import probe_1x, WindowView

UM = 1.0e6

#: Width of a strip-chart panel on the documented 1600-px screen [px], and the min/max
#: pairs sent per pixel column (one pair draws the column's vertical extent).
PANEL_PX = 400
PAIRS_PER_PX = 1.0

Series = Tuple[str, Callable[[WindowView, VizSettings], float], style.RGB, str, bool]


def _bool(v: Optional[bool]) -> float:
    return math.nan if v is None else float(bool(v))


def _pkpk(i: int) -> Callable[[WindowView, VizSettings], float]:
    return lambda v, s: v.probe_pkpk_m[i] * UM if v.probe_pkpk_m is not None else math.nan


def _one_x(i: int) -> Callable[[WindowView, VizSettings], float]:
    def get(v: WindowView, s: VizSettings) -> float:
        if v.fwd_1x is None or v.bwd_1x is None:
            return math.nan
        return probe_1x(v.fwd_1x, v.bwd_1x, s.probe_angles_rad[i])[0] * UM * \
            s.amplitude_factor
    return get


#: (entity, value of a window, colour, legend name, drawn as points)
SERIES: Tuple[Series, ...] = (
    ('regime/stats/tau_rel', lambda v, s: v.tau_rel, (214, 39, 40), 'τ_rel', False),
    ('regime/stats/contact_fraction', lambda v, s: v.contact_fraction, (230, 160, 0),
     'contact fraction', False),
    ('regime/stats/confidence', lambda v, s: v.confidence, style.GRID, 'confidence', False),
    ('speed/rotor', lambda v, s: v.speed_rpm, style.PROBE_X, 'rotor speed [rpm]', False),
    ('speed/critical', lambda v, s: v.critical_rpm, style.CLEARANCE,
     'Ω_c [rpm] (rolling possible above)', False),
    ('whirl/freq/whirl', lambda v, s: v.whirl_hz, (214, 39, 40), 'dominant whirl [Hz]', False),
    ('whirl/freq/one_x', lambda v, s: v.one_x_hz, style.PROBE_X, '1X [Hz]', False),
    ('whirl/ratio/backward_forward', lambda v, s: v.bf_ratio, style.PROBE_Y,
     'backward / forward 1X', False),
    ('margin/omega_ratio', lambda v, s: v.omega_ratio, style.PROBE_X, 'Ω/Ω_c', False),
    ('margin/limit', lambda v, s: 1.0, style.CLEARANCE, 'Ω = Ω_c (rolling possible)', False),
    ('margin/disagreement', lambda v, s: _bool(v.disagreement), style.KEYPHASOR,
     'model disagrees (1)', True),
    ('clearance/ratio', lambda v, s: v.max_over_clearance, style.ORBIT,
     'orbit max / clearance', False),
    ('clearance/alert', lambda v, s: s.alert_ratio, style.ALERT, 'Alert', False),
    ('clearance/danger', lambda v, s: s.danger_ratio, style.DANGER, 'Danger', False),
    ('probes/direct/X', _pkpk(0), style.PROBE_X, 'X direct [µm pk-pk]', False),
    ('probes/direct/Y', _pkpk(1), style.PROBE_Y, 'Y direct [µm pk-pk]', False),
    ('probes/one_x/X', _one_x(0), (90, 170, 230), 'X 1X', False),
    ('probes/one_x/Y', _one_x(1), (240, 170, 90), 'Y 1X', False),
)


def min_max_decimate(t: np.ndarray, v: np.ndarray, bucket_s: float
                     ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Keep the minimum and maximum of each ``bucket_s`` bucket, in time order.

    ``v`` may have several columns (series sharing the time column); each column's
    extremes are kept, the bucket's rows are those holding any of them.

    Returns
    -------
    (t, v)
        The kept rows; all rows if a bucket holds fewer than three samples.

    """
    n = len(t)
    if n < 3:
        return t, v
    dt = (t[-1] - t[0]) / (n - 1) if n > 1 else 0.0
    per = int(bucket_s / dt) if dt > 0 else 0
    if per < 3:
        return t, v
    m = (n // per) * per
    vv = v.reshape(n, -1)
    keep = np.zeros(n, dtype=bool)
    rows = np.arange(0, m, per)
    for c in range(vv.shape[1]):
        blocks = vv[:m, c].reshape(-1, per)
        keep[rows + np.argmin(blocks, axis=1)] = True
        keep[rows + np.argmax(blocks, axis=1)] = True
    keep[m:] = True  # the tail shorter than a bucket is kept whole
    return t[keep], v[keep]


class TrendPanel:
    """The per-window series of :data:`SERIES` and the two strip charts."""

    def __init__(self, settings: VizSettings) -> None:
        """Bucket widths from the settings."""
        self.settings = settings
        # One min/max pair per pixel column of the visible history (trace_stride sets
        # a floor: a bucket holds at least 2 * trace_stride samples).
        self.trace_bucket_s = settings.trace_seconds / (PANEL_PX * PAIRS_PER_PX)
        self.kin_bucket_s = settings.kinematics_seconds / (PANEL_PX * PAIRS_PER_PX)

    def log_static(self, rec: Any) -> None:
        """Series styles: fixed colours and names (legends show names, not paths)."""
        rr = sdk.rr()
        for path, _, colour, name, points in SERIES:
            if points:
                style_ = rr.SeriesPoints(colors=[colour], names=[name], marker_sizes=[3.0])
            else:
                style_ = rr.SeriesLines(colors=[colour], names=[name], widths=[1.5])
            rec.log(path, style_, static=True)
        rec.log('traces/probes', rr.SeriesLines(
            colors=[style.PROBE_X, style.PROBE_Y], names=['X probe [µm]', 'Y probe [µm]'],
            widths=[1.5, 1.5]), static=True)
        rec.log('traces/keyphasor', rr.SeriesPoints(
            colors=[style.KEYPHASOR], names=['keyphasor'], marker_sizes=[3.0]), static=True)
        rec.log('kinematics/vrel', rr.SeriesLines(
            colors=[style.ORBIT], names=['V_rel [m/s]'], widths=[1.5]), static=True)
        rec.log('kinematics/sticking', rr.SeriesPoints(
            colors=[style.CLEARANCE], names=['sticking'], marker_sizes=[1.5]), static=True)

    def window(self, queue: ColumnQueue, view: WindowView) -> None:
        """Queue one window's values (NaN values are skipped) and its new V_rel samples."""
        stamp = float(view.stamp)
        rpm = float(view.speed_rpm)
        for path, get, _, _, _ in SERIES:
            value = get(view, self.settings)
            if value is not None and math.isfinite(value):
                queue.point(path, stamp, float(value), rpm)
        if view.t_kin is not None and view.vrel_m_s is not None and len(view.t_kin):
            t = np.asarray(view.t_kin, dtype=float)
            v = np.asarray(view.vrel_m_s, dtype=float)
            td, vd = min_max_decimate(t, v, max(self.kin_bucket_s,
                                                2.0 * self.settings.trace_stride / _rate(t)))
            queue.add('kinematics/vrel', td, vd)
            if view.sticking is not None:
                stick = np.asarray(view.sticking, dtype=bool)
                # Markers of the stick intervals at a quarter of the V_rel density: they
                # draw a band, which needs no more.
                idx = np.flatnonzero(stick)
                step = max(1, int(4 * len(t) / max(len(td), 1)))
                idx = idx[::step]
                queue.add('kinematics/sticking', t[idx], v[idx])

    def block(self, queue: ColumnQueue, t: np.ndarray, px_m: np.ndarray, py_m: np.ndarray,
              phase: Optional[np.ndarray]) -> None:
        """Queue one block of probe samples (decimated) and its keyphasor marks."""
        v = np.column_stack([px_m, py_m]) * UM
        bucket = max(self.trace_bucket_s, 2.0 * self.settings.trace_stride / _rate(t))
        td, vd = min_max_decimate(t, v, bucket) if self.settings.trace_stride > 1 else (t, v)
        queue.add('traces/probes', td, vd)
        if phase is not None and len(phase) > 1:
            wraps = np.flatnonzero(np.diff(np.asarray(phase, dtype=float)) < -math.pi) + 1
            if wraps.size:
                queue.add('traces/keyphasor', t[wraps], px_m[wraps] * UM)


def _rate(t: np.ndarray) -> float:
    if len(t) < 2 or not t[-1] > t[0]:
        return math.inf
    return (len(t) - 1) / float(t[-1] - t[0])


def series_paths() -> List[str]:
    """Entity paths of the per-window series."""
    return [s[0] for s in SERIES]
