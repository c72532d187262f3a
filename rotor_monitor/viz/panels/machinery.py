"""
Bode and polar plots of each probe's 1X reading, from the keyphasor-referenced 1X circles.

``bode/*``: 1X amplitude and phase lag against speed; ``polar/*``: the 1X vector.

The history is kept per speed: a new point when the speed moved by more than a 1/500 of
the axis, otherwise the last point is updated (at steady speed the plot shows the latest
1X).  Both plots are logged again only when their points changed and at most once per
:data:`PLOT_PERIOD_S` of wall time, and each entity only when it moved visibly (see
:mod:`rotor_monitor.viz.changes`: at a steady speed the updated last point moves by a
fraction of a pixel from one second to the next).
"""

from __future__ import annotations

import math
import time
from typing import Any, List, Optional, Sequence, Tuple

import numpy as np

from rotor_monitor.viz import plot2d, sdk, style
from rotor_monitor.viz.changes import ChangeFilter, tolerance
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.view import WindowView

UM = 1.0e6

#: Most points per trail; beyond, every other old point is dropped.
MAX_POINTS = 600

#: Shortest wall-clock interval between two logs of the Bode and polar plots [s].
PLOT_PERIOD_S = 1.0

#: Radius of the polar plot in scene units.
POLAR_R = 300.0


def polar_bounds(rrb: Any) -> Any:
    """Return the bounds of the polar view: the plot, its labels and the readings."""
    return rrb.VisualBounds2D(x_range=[-1.3 * POLAR_R, 1.3 * POLAR_R],
                              y_range=[-1.2 * POLAR_R, 1.9 * POLAR_R])


_PROBES = (('X', style.PROBE_X), ('Y', style.PROBE_Y))


class BodePolarPanel:
    """Bode and polar plots of the X and Y probes' 1X readings."""

    def __init__(self, settings: VizSettings) -> None:
        """Start with no history."""
        self.settings = settings
        self.unit = f'µm {settings.amplitude}'
        # Rows: rpm, then amplitude [display µm] and phase lag [deg] of X, then of Y.
        self._rows: List[List[float]] = []
        self._rpm_top = 1.0
        self._dirty = False
        self._last_log = -math.inf
        self._critical = math.nan
        self._logged = ChangeFilter()
        self._tol_bode = tolerance(plot2d.WIDTH)  # the Bode plot is WIDTH scene units wide
        self._tol_polar = tolerance(2.6 * POLAR_R)  # and the polar view 2.6 radii
        self.reset()
        self._dirty = False

    def reset(self) -> None:
        """Log everything again with the next window (a new file starts)."""
        self._dirty = True
        self._last_log = -math.inf
        self._logged.reset()
        self._bode_axes: Optional[tuple] = None
        self._polar_scale: Optional[float] = None

    def log_static(self, rec: Any) -> None:
        """Log the fixed look of the plots' data entities (each log then sends only data)."""
        colours = [c for _, c in _PROBES]
        sdk.log_style(rec, 'bode/amplitude', 'LineStrips2D', colors=colours, radii=[-0.75],
                      draw_order=2.0)
        sdk.log_style(rec, 'bode/phase', 'Points2D', radii=[-1.5], draw_order=2.0)
        sdk.log_style(rec, 'polar/curves', 'LineStrips2D', colors=colours, radii=[-0.75],
                      draw_order=2.0)
        sdk.log_style(rec, 'polar/now', 'Points2D', colors=colours, radii=[-4.0],
                      draw_order=3.0)
        # The readings in text under the plot: at the points they would cover it.
        sdk.log_style(rec, 'polar/readings', 'Points2D',
                      positions=[(0.0, 1.25 * POLAR_R), (0.0, 1.47 * POLAR_R),
                                 (0.0, 1.69 * POLAR_R)],
                      colors=colours + [style.GRID], radii=[-3.0, -3.0, 0.01], draw_order=3.0)

    def add(self, view: WindowView, readings: Optional[Sequence[Tuple[float, float]]]
            ) -> None:
        """Take one window's speed and the probes' 1X readings (0-pk [m], lag [deg])."""
        if readings is None or not math.isfinite(view.speed_rpm):
            return
        k = self.settings.amplitude_factor * UM
        row = [float(view.speed_rpm)]
        for amp, lag in readings:
            row += [amp * k, lag]
        if math.isfinite(view.critical_rpm):
            self._critical = float(view.critical_rpm)
        self._rpm_top = max(self._rpm_top, row[0])
        rows = self._rows
        if rows and abs(rows[-1][0] - row[0]) < self._rpm_top / 500.0:
            rows[-1] = row
        else:
            rows.append(row)
            if len(rows) > MAX_POINTS:
                self._rows = rows[:-MAX_POINTS // 2:2] + rows[-MAX_POINTS // 2:]
        self._dirty = True

    def log(self, rec: Any, force: bool = False) -> None:
        """Log both plots if they changed and the period allows (``force``: it does)."""
        now = time.monotonic()
        if not self._dirty or not self._rows or (
                not force and now - self._last_log < PLOT_PERIOD_S):
            return
        self._pts = np.array(self._rows, dtype=float)
        self._dirty = False
        self._last_log = now
        self._log_bode(rec)
        self._log_polar(rec)

    def _log_bode(self, rec: Any) -> None:
        pts = self._pts
        top = max(float(np.max(pts[:, 0])), self._critical if math.isfinite(
            self._critical) else 0.0)
        rpm_max = plot2d.nice_ceil(1.05 * max(top, 1.0))
        amp_max = plot2d.nice_ceil(1.1 * max(float(np.max(pts[:, [1, 3]])), 1e-3))
        h = plot2d.HEIGHT
        amp = plot2d.Frame(0.0, rpm_max, 0.0, amp_max, top=0.0, height=0.5 * h)
        phase = plot2d.Frame(0.0, rpm_max, 0.0, 360.0, top=0.62 * h, height=0.38 * h)
        if self._bode_axes != (rpm_max, amp_max, self._critical):
            self._bode_axes = (rpm_max, amp_max, self._critical)
            self._log_bode_axes(rec, amp, phase)
        strips = [amp.to_scene(pts[:, 0], pts[:, 1 + 2 * i]) for i in range(2)]
        if self._logged.changed('amplitude', strips, self._tol_bode):
            sdk.log_fields(rec, 'bode/amplitude', 'LineStrips2D', strips=strips)
        xy = np.concatenate([phase.to_scene(pts[:, 0], pts[:, 2 + 2 * i]) for i in range(2)])
        if self._logged.changed('phase', xy, self._tol_bode):
            colours = np.repeat(np.array([c for _, c in _PROBES], dtype=np.uint8), len(pts),
                                axis=0)
            sdk.log_fields(rec, 'bode/phase', 'Points2D', positions=xy, colors=colours)

    def _log_bode_axes(self, rec: Any, amp: plot2d.Frame, phase: plot2d.Frame) -> None:
        """Axes, legend and the Ω_c line: logged again only when a range changes."""
        rr = sdk.rr()
        h = plot2d.HEIGHT
        xt = plot2d.ticks_between(0.0, amp.x1, plot2d.nice_step(amp.x1, 5))
        plot2d.log_axes(rec, 'bode/axes', [
            (amp, xt, plot2d.ticks_between(0.0, amp.y1, plot2d.nice_step(amp.y1, 3)),
             lambda x: '', lambda y: f'{y:g}'),
            (phase, xt, [0.0, 180.0, 360.0], lambda x: f'{x:g}', lambda y: f'{y:.0f}°')],
            titles=[((0.1 * plot2d.WIDTH, -0.07 * h), f'1X amplitude [{self.unit}]'),
                    ((0.1 * plot2d.WIDTH, 0.565 * h), '1X phase lag [°]'),
                    ((0.45 * plot2d.WIDTH, 1.12 * h), 'speed [rpm]')])
        marks = [(0.72 * plot2d.WIDTH, -0.07 * h), (0.88 * plot2d.WIDTH, -0.07 * h)]
        labels = [f'{n} probe' for n, _ in _PROBES]
        colours = [c for _, c in _PROBES]
        strips = []
        if math.isfinite(self._critical):
            x = amp.to_scene([self._critical], [0.0])[0, 0]
            strips = [[(x, 0.0), (x, h)]]
            marks.append((x + 0.12 * plot2d.WIDTH, 0.4 * h))
            labels.append(f'Ω_c {self._critical:.0f} rpm')
            colours.append(style.CLEARANCE)
        rec.log('bode/critical', rr.LineStrips2D(strips, colors=[style.CLEARANCE],
                                                 radii=[-0.75], draw_order=1.0))
        rec.log('bode/legend', rr.Points2D(marks, colors=colours, radii=[-3.0], labels=labels,
                                           draw_order=3.0))

    def _log_polar(self, rec: Any) -> None:
        pts = self._pts
        amp_max = plot2d.nice_ceil(1.05 * max(float(np.max(pts[:, [1, 3]])), 1e-3))
        if self._polar_scale != amp_max:
            self._polar_scale = amp_max
            self._log_polar_grid(rec, amp_max)

        curves = [self._xy_many(pts[:, 1 + 2 * i] / amp_max * POLAR_R, pts[:, 2 + 2 * i])
                  for i in range(2)]
        if self._logged.changed('curves', curves, self._tol_polar):
            sdk.log_fields(rec, 'polar/curves', 'LineStrips2D', strips=curves)
        now = [c[-1] for c in curves]
        if self._logged.changed('now', now, self._tol_polar):
            sdk.log_fields(rec, 'polar/now', 'Points2D', positions=now)
        last = pts[-1]
        texts = [f'{name}: {last[1 + 2 * i]:.0f} µm, {last[2 + 2 * i]:.0f}°'
                 for i, (name, _) in enumerate(_PROBES)] + [
                     f'{self.unit}, lag at {last[0]:.0f} rpm']
        if self._logged.changed('readings', (), 0.0, texts):
            sdk.log_fields(rec, 'polar/readings', 'Points2D', labels=texts)

    def _log_polar_grid(self, rec: Any, amp_max: float) -> None:
        """Amplitude rings and phase spokes: logged again only when the scale changes."""
        rr = sdk.rr()
        step = plot2d.nice_step(amp_max, 3)
        rings = np.arange(1, int(amp_max / step + 1e-9) + 1) * step
        strips: List[np.ndarray] = []
        th = np.linspace(0.0, 2.0 * math.pi, 121)
        for r in rings:
            s = r / amp_max * POLAR_R
            strips.append(np.column_stack([s * np.cos(th), s * np.sin(th)]))
        spokes = np.arange(0, 360, 30)
        for d in spokes:
            strips.append(np.array([(0.0, 0.0), self._xy(POLAR_R, d)]))
        labels = [f'{r:g}' for r in rings] + [f'{d}°' for d in spokes[::3]]
        pos = [self._xy(r / amp_max * POLAR_R, 45.0) for r in rings] + \
            [self._xy(1.1 * POLAR_R, float(d)) for d in spokes[::3]]
        rec.log('polar/grid', rr.LineStrips2D(strips, colors=[style.GRID], radii=[-0.4],
                                              draw_order=0.1))
        rec.log('polar/ticks', rr.Points2D(pos, radii=[0.01], colors=[style.GRID],
                                           labels=labels, draw_order=0.2))

    @staticmethod
    def _xy_many(r: np.ndarray, lag_deg: np.ndarray) -> np.ndarray:
        a = np.radians(90.0 - lag_deg)
        return np.column_stack([r * np.cos(a), -r * np.sin(a)])

    @staticmethod
    def _xy(r: float, lag_deg: float) -> tuple:
        # 0° at the top, phase lag clockwise (against the counterclockwise rotation).
        a = math.radians(90.0 - lag_deg)
        return (r * math.cos(a), -r * math.sin(a))
