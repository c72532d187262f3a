"""
Per-window trends and the strip charts of the samples (probe traces, slip speed).

Trends carry one value per window and series, on the ``stamp`` and ``rpm`` timelines.

Strip charts are decimated to what their panel can show: the samples of each bucket are
sent as its minimum and maximum (in time order), which draws the same envelope as every
sample would at the panel's width while sending a fraction of the values.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Optional, Sequence, Tuple

import numpy as np

from rotor_monitor.viz import sdk, style
from rotor_monitor.viz.columns import ColumnQueue, WindowTable
from rotor_monitor.viz.panels.friction import friction_groups
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.view import probe_1x, WindowView

UM = 1.0e6

#: Width of a strip-chart panel on the documented 1600-px screen [px] (a quarter of it,
#: less the axis), and the min/max pairs sent per pixel column: a pair every three
#: columns draws the envelope of every sample, and a line the eye cannot tell from one
#: through every sample at that width (a 100 Hz whirl: 14 px per cycle at 0.25 s).
PANEL_PX = 350
PAIRS_PER_PX = 1.0 / 3.0

#: One 1X reading per probe: (0-pk amplitude [m], phase lag [deg]), or None.
Readings = Optional[Sequence[Tuple[float, float]]]
Getter = Callable[[WindowView, VizSettings, Readings], Tuple[float, ...]]
Group = Tuple[str, bool, Tuple[Tuple[str, style.RGB], ...], Getter]


def _bool(v: Optional[bool]) -> float:
    return math.nan if v is None else float(bool(v))


def _amplitudes(v: WindowView, s: VizSettings, one_x: Readings) -> Tuple[float, ...]:
    direct = tuple(x * UM for x in v.probe_pkpk_m) if v.probe_pkpk_m else (math.nan,) * 2
    k = UM * s.amplitude_factor
    per_probe = tuple(r[0] * k for r in one_x) if one_x else (math.nan,) * 2
    return direct + per_probe


def one_x_readings(view: WindowView, settings: VizSettings) -> Readings:
    """Return the 1X amplitude and phase lag of each probe (None without 1X circles)."""
    if view.fwd_1x is None or view.bwd_1x is None:
        return None
    return [probe_1x(view.fwd_1x, view.bwd_1x, a) for a in settings.probe_angles_rad]


def groups(settings: VizSettings) -> Tuple[Group, ...]:
    """
    Return the per-window series: (entity, as points, (name, colour) per column, values).

    Series of one panel share an entity (one scalar column each): one time column and
    one ``send_columns`` call for all of them.
    """
    amp = settings.amplitude
    return (
        ('regime/stats', False, (('τ_rel', (214, 39, 40)), ('contact fraction', style.ALERT),
                                 ('confidence', style.GRID)),
         lambda v, s, x: (v.tau_rel, v.contact_fraction, v.confidence)),
        ('speed/rotor', False, (('rotor speed [rpm]', style.PROBE_X),),
         lambda v, s, x: (v.speed_rpm,)),
        ('speed/critical', False, (('Ω_c [rpm] (rolling possible above)', style.CLEARANCE),),
         lambda v, s, x: (v.critical_rpm,)),
        ('whirl/freq', False, (('dominant whirl [Hz]', (214, 39, 40)),
                               ('1X [Hz]', style.PROBE_X)),
         lambda v, s, x: (v.whirl_hz, v.one_x_hz)),
        ('whirl/ratio', False, (('backward / forward 1X', style.PROBE_Y),),
         lambda v, s, x: (v.bf_ratio,)),
        ('margin/ratio', False, (('Ω/Ω_c', style.PROBE_X),
                                 ('Ω = Ω_c (rolling possible above)', style.CLEARANCE)),
         lambda v, s, x: (v.omega_ratio, 1.0)),
        ('margin/disagreement', True, (('model disagrees (1)', style.KEYPHASOR),),
         lambda v, s, x: (_bool(v.disagreement),)),
        ('clearance/trend', False, (('orbit max / clearance', style.ORBIT),
                                    ('Alert', style.ALERT), ('Danger', style.DANGER)),
         lambda v, s, x: (v.max_over_clearance, s.alert_ratio, s.danger_ratio)),
        ('probes/amplitude', False, (('X direct [µm pk-pk]', style.PROBE_X),
                                     ('Y direct [µm pk-pk]', style.PROBE_Y),
                                     (f'X 1X [µm {amp}]', (90, 170, 230)),
                                     (f'Y 1X [µm {amp}]', (240, 170, 90))), _amplitudes),
    ) + friction_groups(settings)


class TrendPanel:
    """The per-window series of :func:`groups` and the two strip charts."""

    def __init__(self, settings: VizSettings) -> None:
        """Series and bucket widths from the settings."""
        self.settings = settings
        self.groups = groups(settings)
        self.table = WindowTable([(path, len(cols)) for path, _, cols, _ in self.groups])
        # A min/max pair per two pixel columns of the visible history; trace_stride sets
        # a floor (a bucket holds at least 2 trace_stride samples), 1 sends every sample.
        self.trace_bucket_s = settings.trace_seconds / (PANEL_PX * PAIRS_PER_PX)
        self.kin_bucket_s = settings.kinematics_seconds / (PANEL_PX * PAIRS_PER_PX)

    def log_static(self, rec: Any) -> None:
        """Log the series styles: fixed colours and names (legends show names, not paths)."""
        rr = sdk.rr()
        for path, points, columns, _ in self.groups:
            names = [n for n, _ in columns]
            colours = [c for _, c in columns]
            if points:
                kind = rr.SeriesPoints(colors=colours, names=names,
                                       marker_sizes=[3.0] * len(names))
            else:
                kind = rr.SeriesLines(colors=colours, names=names, widths=[1.5] * len(names))
            rec.log(path, kind, static=True)
        rec.log('traces/probes', rr.SeriesLines(
            colors=[style.PROBE_X, style.PROBE_Y], names=['X probe [µm]', 'Y probe [µm]'],
            widths=[1.5, 1.5]), static=True)
        rec.log('traces/keyphasor', rr.SeriesPoints(
            colors=[style.KEYPHASOR], names=['keyphasor'], marker_sizes=[3.0]), static=True)
        rec.log('kinematics/vrel', rr.SeriesLines(
            colors=[style.ORBIT], names=['V_rel [m/s]'], widths=[1.5]), static=True)
        rec.log('kinematics/sticking', rr.SeriesPoints(
            colors=[style.CLEARANCE], names=['sticking'], marker_sizes=[1.5]), static=True)

    def _bucket(self, t: np.ndarray, floor_s: float) -> Tuple[float, float]:
        """Return the decimation bucket [s] and the fraction of samples it keeps."""
        if self.settings.trace_stride <= 1:
            return 0.0, 1.0
        rate = _rate(t)
        bucket = max(floor_s, 2.0 * self.settings.trace_stride / rate)
        per = bucket * rate
        return bucket, (min(1.0, 2.0 / per) if per >= 3 else 1.0)

    def window(self, queue: ColumnQueue, view: WindowView, one_x: Readings) -> None:
        """Queue one window's values and its new V_rel samples."""
        s = self.settings
        values: tuple = ()
        for _, _, _, get in self.groups:
            values += tuple(get(view, s, one_x))
        self.table.add(float(view.stamp), float(view.speed_rpm), values)
        queue.queued += 1
        if view.t_kin is None or view.vrel_m_s is None or not len(view.t_kin):
            return
        t = np.asarray(view.t_kin, dtype=float)
        v = np.asarray(view.vrel_m_s, dtype=float)
        bucket, keep = self._bucket(t, self.kin_bucket_s)
        queue.add('kinematics/vrel', t, [v], bucket, keep)
        if view.sticking is not None:
            # Markers of the stick intervals at about the V_rel density: they draw a band.
            idx = np.flatnonzero(np.asarray(view.sticking, dtype=bool))
            idx = idx[::max(1, int(round(1.0 / keep)))]
            if idx.size:
                queue.add('kinematics/sticking', t[idx], [v[idx]])

    def block(self, queue: ColumnQueue, t: np.ndarray, px_m: np.ndarray, py_m: np.ndarray,
              phase: Optional[np.ndarray]) -> None:
        """Queue one block of probe samples (decimated at the flush), keyphasor marks."""
        bucket, keep = self._bucket(t, self.trace_bucket_s)
        queue.add('traces/probes', t, [px_m, py_m], bucket, keep, scale=UM)
        if phase is not None and len(phase) > 1:
            wraps = np.flatnonzero(np.diff(np.asarray(phase, dtype=float)) < -math.pi) + 1
            if wraps.size:
                queue.add('traces/keyphasor', t[wraps], [px_m[wraps]], scale=UM)


def _rate(t: np.ndarray) -> float:
    if len(t) < 2 or not t[-1] > t[0]:
        return math.inf
    return (len(t) - 1) / float(t[-1] - t[0])
