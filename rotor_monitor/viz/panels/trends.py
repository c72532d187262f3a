"""
Per-window trends and the strip charts of the samples (probe traces, slip speed).

Trends carry one value per window and series, on the ``stamp`` and ``rpm`` timelines.

Strip charts are decimated to what their panel can show: the samples of each bucket are
sent as its minimum and maximum (in time order), which draws the same envelope as every
sample would at the panel's width while sending a fraction of the values.
"""

from __future__ import annotations

import math
from operator import attrgetter
from typing import Any, List, Optional, Sequence, Tuple, Union

import numpy as np

from rotor_monitor.viz import sdk, style
from rotor_monitor.viz.columns import ColumnQueue, WindowTable
from rotor_monitor.viz.panels.friction import friction_groups
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.strips import decimate, samples_per_bucket, StripBatch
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
#: Where a series' values come from: a field of the :class:`WindowView` (a float or an
#: optional bool: None is NaN), ``('friction', field)`` of its :class:`FrictionView`
#: (NaN without one, ±inf drawn as NaN), ``('amplitude', i)`` of :func:`_amplitudes`, or
#: a constant (a setpoint line).
Source = Union[str, Tuple[str, Any], float]
Group = Tuple[str, bool, Tuple[Tuple[str, style.RGB], ...], Tuple[Source, ...]]

_NO_AMPLITUDES = (math.nan,) * 2


def _amplitudes(v: WindowView, s: VizSettings, one_x: Readings) -> Tuple[float, ...]:
    """Direct pk-pk of the X and Y probes, then their 1X amplitudes [µm]."""
    direct = (v.probe_pkpk_m[0] * UM, v.probe_pkpk_m[1] * UM) if v.probe_pkpk_m \
        else _NO_AMPLITUDES
    k = UM * s.amplitude_factor
    per_probe = tuple(r[0] * k for r in one_x) if one_x else _NO_AMPLITUDES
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
         ('tau_rel', 'contact_fraction', 'confidence')),
        ('speed/rotor', False, (('rotor speed [rpm]', style.PROBE_X),), ('speed_rpm',)),
        ('speed/critical', False, (('Ω_c [rpm] (rolling possible above)', style.CLEARANCE),),
         ('critical_rpm',)),
        ('whirl/freq', False, (('dominant whirl [Hz]', (214, 39, 40)),
                               ('1X [Hz]', style.PROBE_X)), ('whirl_hz', 'one_x_hz')),
        ('whirl/ratio', False, (('backward / forward 1X', style.PROBE_Y),), ('bf_ratio',)),
        ('margin/ratio', False, (('Ω/Ω_c', style.PROBE_X),
                                 ('Ω = Ω_c (rolling possible above)', style.CLEARANCE)),
         ('omega_ratio', 1.0)),
        ('margin/disagreement', True, (('model disagrees (1)', style.KEYPHASOR),),
         ('disagreement',)),
        ('clearance/trend', False, (('orbit max / clearance', style.ORBIT),
                                    ('Alert', style.ALERT), ('Danger', style.DANGER)),
         ('max_over_clearance', float(settings.alert_ratio), float(settings.danger_ratio))),
        ('probes/amplitude', False, (('X direct [µm pk-pk]', style.PROBE_X),
                                     ('Y direct [µm pk-pk]', style.PROBE_Y),
                                     (f'X 1X [µm {amp}]', (90, 170, 230)),
                                     (f'Y 1X [µm {amp}]', (240, 170, 90))),
         tuple(('amplitude', i) for i in range(4))),
    ) + friction_groups(settings)


def _tuple_getter(names: Sequence[str]) -> Any:
    """Return a function that reads ``names`` of an object as a tuple (in C)."""
    if len(names) == 1:
        one = attrgetter(names[0])
        return lambda obj: (one(obj),)
    return attrgetter(*names) if names else (lambda obj: ())


class WindowColumns:
    """
    The per-window values of :func:`groups`, taken as one row per window, built at flush.

    Each window gives one tuple, read with :func:`operator.attrgetter` (the fields of
    the view and of its friction estimate in one C call) and the probe amplitudes; the
    series' columns (constants, NaN for absent values) are made from all rows at once.
    """

    def __init__(self, sources: Sequence[Source]) -> None:
        """Compile the sources (in layout order) into one getter and a column map."""
        view = [x for x in sources if isinstance(x, str)]
        fric = [x[1] for x in sources if isinstance(x, tuple) and x[0] == 'friction']
        self._view = list(dict.fromkeys(view))
        self._fric = list(dict.fromkeys(fric))
        self._get_view = _tuple_getter(self._view)
        self._get_fric = _tuple_getter(self._fric)
        self._no_fric = (math.nan,) * len(self._fric)
        n_view, n_fric = len(self._view), len(self._fric)
        # Per layout column: index into a row, or None and the constant.
        self._map: List[Tuple[Optional[int], float]] = []
        self._finite: List[int] = []  # layout columns whose ±inf are drawn as NaN
        for j, src in enumerate(sources):
            if isinstance(src, str):
                self._map.append((self._view.index(src), math.nan))
            elif isinstance(src, tuple) and src[0] == 'friction':
                self._map.append((n_view + self._fric.index(src[1]), math.nan))
                self._finite.append(j)
            elif isinstance(src, tuple) and src[0] == 'amplitude':
                self._map.append((n_view + n_fric + int(src[1]), math.nan))
            else:
                self._map.append((None, float(src)))

    def row(self, view: WindowView, settings: VizSettings, one_x: Readings) -> tuple:
        """Return one window's raw values (fields, friction fields, amplitudes)."""
        f = view.friction
        fric = self._no_fric if f is None else self._get_fric(f)
        return self._get_view(view) + fric + _amplitudes(view, settings, one_x)

    def columns(self, raw: np.ndarray) -> np.ndarray:
        """Turn the raw rows into the values of the series, one column per series."""
        out = np.empty((raw.shape[0], len(self._map)))
        for j, (i, const) in enumerate(self._map):
            out[:, j] = raw[:, i] if i is not None else const
        if self._finite:
            sub = out[:, self._finite]
            sub[~np.isfinite(sub)] = math.nan
            out[:, self._finite] = sub
        return out


class TrendPanel:
    """The per-window series of :func:`groups` and the two strip charts."""

    def __init__(self, settings: VizSettings) -> None:
        """Series and bucket widths from the settings."""
        self.settings = settings
        self.groups = groups(settings)
        self.values = WindowColumns([src for *_, sources in self.groups for src in sources])
        self.table = WindowTable([(path, len(cols)) for path, _, cols, _ in self.groups],
                                 self.values.columns)
        # A min/max pair per two pixel columns of the visible history; trace_stride sets
        # a floor (a bucket holds at least 2 trace_stride samples), 1 sends every sample.
        self.trace_bucket_s = settings.trace_seconds / (PANEL_PX * PAIRS_PER_PX)
        self.kin_bucket_s = settings.kinematics_seconds / (PANEL_PX * PAIRS_PER_PX)
        self._probes = StripBatch(4)      # t, x, y, keyphasor phase of the blocks
        self._kinematics = StripBatch(3)  # t, V_rel, sticking of the windows' new samples
        self._kept = {'probes': 1.0, 'kinematics': 1.0}  # fraction the last batch kept
        self._last_phase = math.nan  # keyphasor phase of the last probe sample sent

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

    def _bucket(self, t: np.ndarray, floor_s: float) -> float:
        """Return the decimation bucket [s] of samples ``t`` (0: every sample is sent)."""
        if self.settings.trace_stride <= 1:
            return 0.0
        return max(floor_s, 2.0 * self.settings.trace_stride / _rate(t))

    def window(self, queue: ColumnQueue, view: WindowView, one_x: Readings) -> None:
        """Queue one window's values and its new V_rel samples."""
        self.table.add(float(view.stamp), float(view.speed_rpm),
                       self.values.row(view, self.settings, one_x))
        queue.queued += 1
        t = view.t_kin
        if t is None or view.vrel_m_s is None or not len(t):
            return
        stick = view.sticking if view.sticking is not None else np.zeros(len(t), dtype=bool)
        if self._kinematics.push(t, view.vrel_m_s, stick):
            self._send_kinematics(queue, final=False)

    def block(self, queue: ColumnQueue, t: np.ndarray, px_m: np.ndarray, py_m: np.ndarray,
              phase: Optional[np.ndarray]) -> None:
        """Hold one block of probe samples and its phase (decimated by the batch)."""
        if self._probes.push(t, px_m, py_m,
                             phase if phase is not None else np.full(len(t), math.nan)):
            self._send_probes(queue, final=False)

    def pending(self) -> int:
        """Values held for the next batches (estimated with the fraction the last kept)."""
        return int(2 * self._probes.rows * self._kept['probes'] +
                   self._kinematics.rows * self._kept['kinematics'])

    def send(self, queue: ColumnQueue) -> None:
        """Decimate everything held into the queue (before its flush)."""
        self._send_probes(queue, final=True)
        self._send_kinematics(queue, final=True)

    def _send_probes(self, queue: ColumnQueue, final: bool) -> None:
        batch = self._probes
        if not batch.rows:
            return
        t, x, y, phase = batch.gather()
        rows, tail = decimate(batch, self._bucket(t, self.trace_bucket_s), final, 1, 2)
        self._kept['probes'] = len(rows) / max(1, tail)
        v = np.empty((len(rows), 2))
        np.multiply(x[rows], UM, out=v[:, 0])
        np.multiply(y[rows], UM, out=v[:, 1])
        queue.add('traces/probes', t[rows], v)
        # Keyphasor marks where the phase wraps, from the sample before the batch (the
        # last one sent, NaN at the start) to the last one sent now.
        wraps = np.flatnonzero(np.diff(phase[:tail], prepend=self._last_phase) < -math.pi)
        if wraps.size:
            queue.add('traces/keyphasor', t[wraps], x[wraps] * UM)
        if tail:
            self._last_phase = float(phase[tail - 1])
        batch.drop(tail)

    def _send_kinematics(self, queue: ColumnQueue, final: bool) -> None:
        batch = self._kinematics
        if not batch.rows:
            return
        t, vrel, stick = batch.gather()
        bucket = self._bucket(t, self.kin_bucket_s)
        rows, tail = decimate(batch, bucket, final, 1, 1)
        self._kept['kinematics'] = len(rows) / max(1, tail)
        queue.add('kinematics/vrel', t[rows], vrel[rows])
        # Markers of the stick intervals at about the V_rel density: they draw a band.
        idx = np.flatnonzero(stick[:tail])
        idx = idx[::max(1, samples_per_bucket(t, bucket) // 2)]
        if idx.size:
            queue.add('kinematics/sticking', t[idx], vrel[idx])
        batch.drop(tail)


def _rate(t: np.ndarray) -> float:
    if len(t) < 2 or not t[-1] > t[0]:
        return math.inf
    return (len(t) - 1) / float(t[-1] - t[0])
