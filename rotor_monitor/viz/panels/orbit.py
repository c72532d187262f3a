"""
Orbit panel (``orbit/*``) and average shaft position in the clearance circle (``shaft/*``).

Both are in the stator frame ``rotor_probe_plane`` [µm]; Rerun's 2D views point +y down,
so y is logged negated to show the frame with y up.
"""

from __future__ import annotations

from collections import deque
import math
from typing import Any, Deque, Optional, Tuple

import numpy as np

from rotor_monitor.viz import sdk, style
from rotor_monitor.viz.changes import ChangeFilter, tolerance
from rotor_monitor.viz.plot2d import nice_step
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.view import ellipse_points, WindowView

UM = 1.0e6  # metres to micrometres, the unit of probe displays

#: Mean shaft positions kept as the trail of the shaft-position panel.
SHAFT_TRAIL = 240


def circle(r: float, n: int = 181, centre: Tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """Return the closed polyline of a circle of radius ``r`` in view coordinates (y negated)."""
    th = np.linspace(0.0, 2.0 * math.pi, n)
    return np.column_stack([centre[0] + r * np.cos(th), -(centre[1] + r * np.sin(th))])


def log_clearance(rec: Any, path: str, clearance_m: float, label: bool = True) -> None:
    """Log the clearance circle (and its label), static (no-op without a clearance)."""
    if not (math.isfinite(clearance_m) and clearance_m > 0):
        return
    rr = sdk.rr()
    r = clearance_m * UM
    rec.log(f'{path}/clearance', rr.LineStrips2D(
        [circle(r)], colors=[style.CLEARANCE], radii=[-1.5], draw_order=1.0), static=True)
    if not label:
        return
    # A strip's label sits at its centre; a point on the circle carries it instead.
    rec.log(f'{path}/clearance_label', rr.Points2D(
        [(r * 0.7071, r * 0.7071)], colors=[style.CLEARANCE], radii=[-2.0],
        labels=[f'clearance r0 = {r:.0f} µm'], draw_order=1.0), static=True)


class OrbitPanel:
    """Unfiltered orbit, 1X ellipse, keyphasor dot, clearance, probe axes, scale rings."""

    def __init__(self, settings: VizSettings) -> None:
        """Remember the geometry."""
        self.settings = settings
        self._scale: Optional[float] = None
        self._logged = ChangeFilter()

    def reset(self) -> None:
        """Forget what the current file holds (a new file starts)."""
        self._scale = None
        self._logged.reset()

    def log_static(self, rec: Any) -> None:
        """Log the clearance circle."""
        # Unlabelled: a rolling orbit is many clearances wide, the label would sit on the
        # 1X marker at the centre; the shaft-position panel names r0.
        log_clearance(rec, 'orbit', self.settings.clearance_m, label=False)
        sdk.log_style(rec, 'orbit/unfiltered', 'LineStrips2D', colors=[style.ORBIT],
                      radii=[-0.75], draw_order=2.0)
        sdk.log_style(rec, 'orbit/ellipse_1x', 'LineStrips2D', colors=[style.ONE_X],
                      radii=[-1.5], draw_order=3.0)
        sdk.log_style(rec, 'orbit/keyphasor', 'Points2D', colors=[style.KEYPHASOR],
                      radii=[-4.0], labels=['1X at keyphasor'], draw_order=4.0)

    def log(self, rec: Any, view: WindowView) -> None:
        """Log one window's orbit (at the stream's current time)."""
        ox = np.asarray(view.orbit_x, dtype=float) * UM
        oy = np.asarray(view.orbit_y, dtype=float) * UM
        if ox.size:
            sdk.log_fields(rec, 'orbit/unfiltered', 'LineStrips2D',
                           strips=[np.column_stack([ox, -oy])])
            clr = self.settings.clearance_m * UM if math.isfinite(
                self.settings.clearance_m) else 0.0
            lim = 1.2 * max(math.sqrt(float(np.max(ox * ox + oy * oy))), clr, 1e-6)
            # Redrawn only when the orbit size changes by more than 20 %.
            if self._scale is None or abs(lim / self._scale - 1.0) > 0.2:
                self._log_scale(rec, lim)
        if view.fwd_1x is not None and view.bwd_1x is not None:
            # The 1X ellipse and dot are logged when they moved visibly on the panel's
            # scale (at a steady state they stay put; see viz.changes).
            tol = tolerance(2.0 * self._scale) if self._scale is not None else 0.0
            pts = ellipse_points(view.fwd_1x * UM, view.bwd_1x * UM)
            pts[:, 1] *= -1.0
            if self._logged.changed('ellipse_1x', pts, tol):
                sdk.log_fields(rec, 'orbit/ellipse_1x', 'LineStrips2D', strips=[pts])
            kp = (view.fwd_1x + view.bwd_1x) * UM  # 1X position at the keyphasor mark
            dot = [(kp.real, -kp.imag)]
            if self._logged.changed('keyphasor', dot, tol):
                sdk.log_fields(rec, 'orbit/keyphasor', 'Points2D', positions=dot)

    def _log_scale(self, rec: Any, lim: float) -> None:
        """Probe axes, frame axes and scale rings reaching ``lim`` µm."""
        rr = sdk.rr()
        self._scale = lim
        angles = self.settings.probe_angles_rad
        vec = [(lim * math.cos(a), -lim * math.sin(a)) for a in angles]
        rec.log('orbit/probes', rr.Arrows2D(
            vectors=vec, colors=[style.PROBE_X, style.PROBE_Y], radii=[-1.0],
            labels=[f'X probe {math.degrees(angles[0]):.0f}°',
                    f'Y probe {math.degrees(angles[1]):.0f}°'], draw_order=0.5))
        rec.log('orbit/frame', rr.LineStrips2D(
            [[(-lim, 0.0), (lim, 0.0)], [(0.0, -lim), (0.0, lim)]], colors=[style.GRID],
            radii=[-0.5], draw_order=0.1))
        step = nice_step(lim / 1.2, 3)
        radii = np.arange(1, int(lim / step) + 1) * step
        rec.log('orbit/rings', rr.LineStrips2D(
            [circle(float(r), 121) for r in radii], colors=[style.GRID], radii=[-0.4],
            draw_order=0.05))
        c = math.cos(math.radians(-60.0))
        s = math.sin(math.radians(-60.0))
        rec.log('orbit/ring_labels', rr.Points2D(
            [(float(r) * c, -float(r) * s) for r in radii], radii=[0.01], colors=[style.GRID],
            labels=[f'{r:g} µm' for r in radii], draw_order=0.06))


class ShaftPositionPanel:
    """
    Average shaft position (the DC of the orbit) inside the clearance circle.

    The window's mean is Hann-weighted, which suppresses the 1X ripple of a mean over a
    non-integer number of revolutions.
    """

    def __init__(self, settings: VizSettings) -> None:
        """Start with an empty trail."""
        self.settings = settings
        self._trail: Deque[Tuple[float, float]] = deque(maxlen=SHAFT_TRAIL)
        self._weights: Optional[np.ndarray] = None  # normalised Hann weights of the mean
        self._logged = ChangeFilter()
        self._trail_logged: Optional[np.ndarray] = None

    def reset(self) -> None:
        """Keep the trail (it is history); log it and the position again (a new file)."""
        self._logged.reset()
        self._trail_logged = None

    def _trail_moved(self, trail: np.ndarray, tol: float) -> bool:
        """
        Whether the drawn trail would differ from the last logged one by ``tol`` or more.

        Point by point: the same number of points (a full trail, shifted by one per
        window), or the logged points followed by new ones that all lie within ``tol``
        of the logged head (a growing trail of a shaft at rest).
        """
        last = self._trail_logged
        if last is None or len(trail) < len(last):
            return True
        n = len(last)
        if float(np.max(np.abs(trail[:n] - last))) >= tol:
            return True
        return n < len(trail) and float(np.max(np.abs(trail[n:] - last[-1]))) >= tol

    def log_static(self, rec: Any) -> None:
        """Log the clearance circle and the centre cross."""
        rr = sdk.rr()
        log_clearance(rec, 'shaft', self.settings.clearance_m)
        r = self.settings.clearance_m * UM if math.isfinite(self.settings.clearance_m) \
            else 100.0
        rec.log('shaft/frame', rr.LineStrips2D(
            [[(-1.15 * r, 0.0), (1.15 * r, 0.0)], [(0.0, -1.15 * r), (0.0, 1.15 * r)]],
            colors=[style.GRID], radii=[-0.5], draw_order=0.1), static=True)
        sdk.log_style(rec, 'shaft/trail', 'LineStrips2D', colors=[style.ORBIT], radii=[-0.75],
                      draw_order=2.0)
        sdk.log_style(rec, 'shaft/position', 'Points2D', colors=[style.KEYPHASOR],
                      radii=[-4.0], draw_order=3.0)

    def log(self, rec: Any, view: WindowView) -> None:
        """Log the window's mean position and the trail of the last ones."""
        ox = np.asarray(view.orbit_x, dtype=float)
        if ox.size < 4:
            return
        if self._weights is None or self._weights.size != ox.size:
            w = np.hanning(ox.size + 2)[1:-1]
            self._weights = w / w.sum()
        w = self._weights
        mx = float(np.dot(w, ox)) * UM
        my = float(np.dot(w, np.asarray(view.orbit_y, dtype=float))) * UM
        self._trail.append((mx, -my))
        # Logged when the position or its text changed visibly on the panel (2.3 r0
        # wide): a shaft at rest jitters by a fraction of a µm (see viz.changes).
        r = self.settings.clearance_m * UM if math.isfinite(self.settings.clearance_m) \
            else 100.0
        tol = tolerance(2.3 * r)
        label = [f'({round(mx):+d}, {round(my):+d}) µm']  # never '-0'
        if len(self._trail) > 1:
            trail = np.array(self._trail)
            if self._trail_moved(trail, tol):
                self._trail_logged = trail
                sdk.log_fields(rec, 'shaft/trail', 'LineStrips2D', strips=[trail])
        if self._logged.changed('position', [(mx, -my)], tol, label):
            sdk.log_fields(rec, 'shaft/position', 'Points2D', positions=[(mx, -my)],
                           labels=label)
