"""
Plots with labelled axes, drawn in a 2D view.

Rerun's time-series views plot against a timeline only, so the plots against frequency or
speed (spectrum, Bode) and the polar plot are line strips and labelled points in scene units.

A :class:`Frame` maps data coordinates to a rectangle of the scene; scene y points down
(Rerun's 2D convention), data y up.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, List, Sequence, Tuple

import numpy as np

from rotor_monitor.viz import sdk
from rotor_monitor.viz.style import GRID, RGB

#: Width and height of a full plot in scene units (about the 4:3 of a screen panel).
WIDTH = 1000.0
HEIGHT = 640.0


def nice_ceil(value: float) -> float:
    """Smallest 1, 2, 2.5 or 5 × 10^k at or above ``value`` (> 0)."""
    if not (math.isfinite(value) and value > 0):
        return 1.0
    decade = 10.0 ** math.floor(math.log10(value))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * decade >= value * (1.0 - 1e-12):
            return m * decade
    return 10.0 * decade


def nice_step(span: float, ticks: int = 4) -> float:
    """Return a 1-2-5 tick step that divides ``span`` into about ``ticks`` intervals."""
    raw = span / max(ticks, 1)
    if not (math.isfinite(raw) and raw > 0):
        return 1.0
    decade = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * decade >= raw * (1.0 - 1e-12):
            return m * decade
    return 10.0 * decade


def ticks_between(lo: float, hi: float, step: float) -> np.ndarray:
    """Multiples of ``step`` in [lo, hi]."""
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return np.arange(first, last + 1) * step


@dataclass(frozen=True)
class Frame:
    """
    A plot rectangle: data ranges [x0, x1] × [y0, y1] drawn at (left, top) in scene units.

    Parameters
    ----------
    x0, x1, y0, y1 : float
        Data ranges of the axes.
    left, top, width, height : float
        Placement of the rectangle in the scene.

    """

    x0: float
    x1: float
    y0: float
    y1: float
    left: float = 0.0
    top: float = 0.0
    width: float = WIDTH
    height: float = HEIGHT

    def to_scene(self, x: Any, y: Any) -> np.ndarray:
        """Scene coordinates (n, 2) of data points."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        sx = self.left + (x - self.x0) / (self.x1 - self.x0) * self.width
        sy = self.top + (1.0 - (y - self.y0) / (self.y1 - self.y0)) * self.height
        return np.column_stack([np.atleast_1d(sx), np.atleast_1d(sy)])

    def axes(self, xticks: Sequence[float], yticks: Sequence[float],
             xfmt: Callable[[float], str], yfmt: Callable[[float], str]
             ) -> Tuple[List[np.ndarray], np.ndarray, List[str]]:
        """
        Build the frame, grid lines and tick labels.

        Returns
        -------
        (strips, label_positions, labels)
            Line strips of the box and the grid, and the tick labels with their places.

        """
        l, t, w, h = self.left, self.top, self.width, self.height
        strips = [np.array([(l, t), (l + w, t), (l + w, t + h), (l, t + h), (l, t)])]
        pos, labels = [], []
        for x in xticks:
            sx = self.to_scene([x], [self.y0])[0, 0]
            strips.append(np.array([(sx, t), (sx, t + h)]))
            pos.append((sx, t + h + 0.045 * HEIGHT))
            labels.append(xfmt(x))
        for y in yticks:
            sy = self.to_scene([self.x0], [y])[0, 1]
            strips.append(np.array([(l, sy), (l + w, sy)]))
            pos.append((l - 0.07 * WIDTH, sy))
            labels.append(yfmt(y))
        return strips, np.array(pos, dtype=float).reshape(-1, 2), labels


AxisSpec = Tuple['Frame', Sequence[float], Sequence[float], Callable, Callable]


def log_axes(rec: Any, path: str, frames: Sequence[AxisSpec], static: bool = False,
             titles: Sequence[Tuple[Tuple[float, float], str]] = ()) -> None:
    """Log the axes of one or more frames as ``{path}/grid`` and ``{path}/ticks``."""
    rr = sdk.rr()
    strips: List[np.ndarray] = []
    pos: List[np.ndarray] = []
    labels: List[str] = []
    for frame, xt, yt, xf, yf in frames:
        s, p, lab = frame.axes(xt, yt, xf, yf)
        strips += s
        pos.append(p)
        labels += lab
    for (x, y), text in titles:
        pos.append(np.array([[x, y]]))
        labels.append(text)
    rec.log(f'{path}/grid', rr.LineStrips2D(strips, colors=[GRID], radii=[-0.5],
                                            draw_order=0.1), static=static)
    rec.log(f'{path}/ticks', rr.Points2D(np.concatenate(pos) if pos else np.zeros((0, 2)),
                                         radii=[0.01], colors=[GRID], labels=labels,
                                         draw_order=0.2), static=static)


def log_curve(rec: Any, path: str, pts: np.ndarray, colour: RGB, label: str = '',
              width_px: float = 1.5, order: float = 2.0) -> None:
    """Log one polyline (scene coordinates) with an optional legend label."""
    rr = sdk.rr()
    kwargs = {'labels': [label]} if label else {}
    rec.log(path, rr.LineStrips2D([pts], colors=[colour], radii=[-width_px / 2.0],
                                  draw_order=order, **kwargs))


def bounds(rr_blueprint: Any, margin: float = 0.12, width: float = WIDTH,
           height: float = HEIGHT) -> Any:
    """Visual bounds of a 2D view that shows a ``width`` × ``height`` plot and its labels."""
    return rr_blueprint.VisualBounds2D(
        x_range=[-margin * width - 40.0, width * (1.0 + margin / 3.0)],
        y_range=[-margin * height / 2.0, height * (1.0 + 1.7 * margin)])
