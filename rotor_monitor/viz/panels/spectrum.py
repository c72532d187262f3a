"""
Full spectrum (``spectrum/*``) and full-spectrum cascade (``cascade/*``).

The spectrum is drawn as a stem plot with a signed-frequency axis, in the amplitude
convention of the settings (pk-pk: whirl-circle diameter, or 0-pk), with its dominant
backward and forward lines labelled at their window-corrected amplitudes (the detector's
interpolated peaks, free of the scalloping loss of the bins).  The cascade keeps the last
spectra as an image with rows labelled in rpm and a fixed colour scale in µm.
"""

from __future__ import annotations

import math
from typing import Any, List, Optional, Tuple

import numpy as np

from rotor_monitor.viz import plot2d, sdk, style
from rotor_monitor.viz.changes import ChangeFilter, tolerance
from rotor_monitor.viz.settings import VizSettings
from rotor_monitor.viz.view import WindowView

UM = 1.0e6

#: Fixed colour scale of the cascade: 20 log10(amplitude / 1 µm) from CASCADE_DB[0] to
#: CASCADE_DB[1] (0.1 µm to 10 mm), so colours compare across windows and runs.
CASCADE_DB = (-20.0, 80.0)

#: Lines below this fraction of the spectrum's axis are not labelled.
LINE_FLOOR = 0.01

#: Labelled rows of the cascade (rpm of the window).
CASCADE_ROW_LABELS = 6


def _fmt_hz(f: float) -> str:
    return '0 Hz' if abs(f) < 1e-9 else f'{f:+.0f}'


def line_label(freq_hz: float, amp_um: float, unit: str) -> str:
    """Text of a labelled spectrum line, e.g. '−52.3 Hz: 7552 µm pk-pk'."""
    return f'{freq_hz:+.1f} Hz: {amp_um:.0f} {unit}' if amp_um >= 10 else \
        f'{freq_hz:+.1f} Hz: {amp_um:.2g} {unit}'


def colour_rows(a_um: np.ndarray) -> np.ndarray:
    """Return the colours of cascade rows on the fixed scale :data:`CASCADE_DB` (NaN: black)."""
    lo, hi = CASCADE_DB
    with np.errstate(divide='ignore', invalid='ignore'):
        db = 20.0 * np.log10(np.maximum(a_um, 1e-12))
    rgb = style.viridis((db - lo) / (hi - lo))
    rgb[np.isnan(a_um)] = 0
    return rgb


class SpectrumPanel:
    """Stem plot of the full spectrum within ±spectrum_max_hz, with labelled lines."""

    def __init__(self, settings: VizSettings) -> None:
        """Remember the span and amplitude convention."""
        self.settings = settings
        self.unit = f'µm {settings.amplitude}'
        self._axes: Optional[Tuple[float, float]] = None
        self._colours: Optional[np.ndarray] = None
        self._logged = ChangeFilter()
        self._tol = tolerance(plot2d.WIDTH)  # the plot is WIDTH scene units wide

    def reset(self) -> None:
        """Forget the logged axes, stem colours and stems (a new file starts)."""
        self._axes = None
        self._colours = None
        self._logged.reset()

    def log_static(self, rec: Any) -> None:
        """Log the look of the stems and of the labelled lines (static)."""
        sdk.log_style(rec, 'spectrum/stems', 'LineStrips2D', radii=[-1.0], draw_order=2.0)
        sdk.log_style(rec, 'spectrum/lines', 'Points2D', radii=[-3.0],
                      colors=[style.KEYPHASOR], draw_order=3.0)
        sdk.log_style(rec, 'spectrum/line_labels', 'Points2D', radii=[0.01],
                      colors=[style.KEYPHASOR], draw_order=3.0)

    def log(self, rec: Any, view: WindowView, f: np.ndarray, a_um: np.ndarray) -> None:
        """Log the cut spectrum ``f`` [Hz], ``a_um`` [µm, display convention]."""
        fmax = float(np.max(np.abs(f)))
        ymax = plot2d.nice_ceil(1.1 * float(np.max(a_um)) if a_um.size else 1.0)
        if self._axes != (fmax, ymax):
            self._axes = (fmax, ymax)
            self._log_axes(rec, fmax, ymax)
        frame = plot2d.Frame(-fmax, fmax, 0.0, ymax)
        tops = frame.to_scene(f, a_um)
        base = tops.copy()
        base[:, 1] = frame.top + frame.height
        # One stem per bin, red backward and blue forward: one entity, one call; the
        # colours are static, logged again only when the bins change.
        if self._colours is None or len(self._colours) != f.size:
            self._colours = np.where((f < 0)[:, None], np.array(style.BACKWARD, np.uint8),
                                     np.array(style.FORWARD, np.uint8)).astype(np.uint8)
            sdk.log_style(rec, 'spectrum/stems', 'LineStrips2D', colors=self._colours)
        # The stems are logged when a top moved visibly (the noise floor's bins move by
        # far less than a pixel from window to window; see viz.changes).
        if self._logged.changed('stems', tops, self._tol):
            sdk.log_fields(rec, 'spectrum/stems', 'LineStrips2D',
                           strips=np.stack([base, tops], axis=1))
        self._log_lines(rec, view, frame, f, a_um)

    def _log_axes(self, rec: Any, fmax: float, ymax: float) -> None:
        frame = plot2d.Frame(-fmax, fmax, 0.0, ymax)
        xt = plot2d.ticks_between(-fmax, fmax, plot2d.nice_step(2.0 * fmax, 6))
        yt = plot2d.ticks_between(0.0, ymax, plot2d.nice_step(ymax, 4))
        h = plot2d.HEIGHT
        plot2d.log_axes(rec, 'spectrum/axes', [(frame, xt, yt, _fmt_hz, lambda y: f'{y:g}')],
                        titles=[((0.02 * plot2d.WIDTH, -0.05 * h), '← backward whirl'),
                                ((0.75 * plot2d.WIDTH, -0.05 * h), 'forward whirl →'),
                                ((0.42 * plot2d.WIDTH, 1.16 * h), 'frequency [Hz]')])

    def _log_lines(self, rec: Any, view: WindowView, frame: plot2d.Frame, f: np.ndarray,
                   a_um: np.ndarray) -> None:
        """Labels of the dominant backward and forward lines (window-corrected)."""
        k = self.settings.amplitude_factor * UM
        pts: List[Tuple[float, float]] = []
        labels: List[str] = []
        for line, sel in ((view.backward_line, f < 0), (view.forward_line, f > 0)):
            if line is not None and math.isfinite(line[0]) and math.isfinite(line[1]) \
                    and abs(line[0]) <= frame.x1:
                hz, amp = float(line[0]), float(line[1]) * k
                tag = ''
            elif sel.any():  # no corrected line given: the tallest bin, marked as such
                i = int(np.argmax(np.where(sel, a_um, -np.inf)))
                hz, amp, tag = float(f[i]), float(a_um[i]), ' (bin)'
            else:
                continue
            if amp < LINE_FLOOR * frame.y1:
                continue  # a line in the noise floor: no label to read as a finding
            pts.append(tuple(frame.to_scene([hz], [min(amp, frame.y1)])[0]))
            labels.append(line_label(hz, amp, self.unit) + tag)
        marks = np.array(pts).reshape(-1, 2)
        if self._logged.changed('lines', marks, self._tol):
            sdk.log_fields(rec, 'spectrum/lines', 'Points2D', positions=marks)
        # The texts above the marked tops, never over the frequency axis.
        above = np.array([(x, max(min(y - 0.07 * plot2d.HEIGHT, 0.85 * plot2d.HEIGHT),
                                  0.03 * plot2d.HEIGHT)) for x, y in pts]).reshape(-1, 2)
        if self._logged.changed('line_labels', above, self._tol, labels):
            sdk.log_fields(rec, 'spectrum/line_labels', 'Points2D', positions=above,
                           labels=labels)


class CascadePanel:
    """The last ``cascade_rows`` spectra as an image, newest at the bottom."""

    def __init__(self, settings: VizSettings) -> None:
        """Start with an empty ring buffer."""
        self.settings = settings
        self.rows = settings.cascade_rows
        self._img: Optional[np.ndarray] = None  # amplitudes [µm], one row per spectrum
        self._rgb: Optional[np.ndarray] = None  # the rows in colour, each coloured once
        self._uncoloured = np.zeros(self.rows, dtype=bool)  # rows added since the last image
        self._rpm = np.full(self.rows, np.nan)
        self._freqs = np.zeros(0)
        self._next = 0
        self._axis_logged = False
        self._row_labels: Optional[tuple] = None  # the rows and texts last logged

    def reset(self) -> None:
        """Log the axis again with the next image (a new file starts)."""
        self._axis_logged = False

    def log_static(self, rec: Any) -> None:
        """Log the look of the row labels (static)."""
        sdk.log_style(rec, 'cascade/rows', 'Points2D', radii=[0.01], colors=[style.GRID],
                      draw_order=5.0)

    def add(self, f: np.ndarray, a_um: np.ndarray, rpm: float) -> None:
        """Append one cut spectrum (display convention, µm) and its speed."""
        cf = self._freqs
        if self._img is None or cf.size != f.size or cf[0] != f[0] or cf[-1] != f[-1]:
            self._img = np.full((self.rows, f.size), np.nan)
            self._rgb = np.zeros((self.rows, f.size, 3), dtype=np.uint8)
            self._uncoloured[:] = False
            self._rpm = np.full(self.rows, np.nan)
            self._freqs = f.copy()
            self._next = 0
            self._axis_logged = False
        # Ring buffer: row _next is the oldest; the image is rolled when drawn.
        self._img[self._next] = a_um
        self._uncoloured[self._next] = True
        self._rpm[self._next] = rpm
        self._next = (self._next + 1) % self.rows

    @property
    def stretch(self) -> int:
        """Image pixels per spectrum row: the image is drawn about 2:3 (height:width)."""
        return max(1, int(round(0.65 * self._freqs.size / self.rows)))

    def log(self, rec: Any) -> None:
        """Log the image (JPEG) and its rpm row labels."""
        if self._img is None:
            return
        if not self._axis_logged:
            self._log_axis(rec)
            self._row_labels = None
        new = np.flatnonzero(self._uncoloured)
        if new.size:  # coloured at the view rate, in one call, not per window
            self._rgb[new] = colour_rows(self._img[new])
            self._uncoloured[:] = False
        rpm = np.roll(self._rpm, -self._next)
        k = self.stretch
        # Oldest row first, one pixel row per spectrum: the viewer stretches the image k
        # times (the static transform of _log_axis), the JPEG encodes 1/k of the pixels.
        rgb = np.roll(self._rgb, -self._next, axis=0)
        # JPEG: the image is the largest item (123 KB raw for 120 x 410), ~10x smaller so.
        sdk.log_jpeg(rec, 'cascade/image', rgb, 85)
        # Row labels from the newest row up, evenly spaced over the image's height.
        gap = max(1, self.rows // CASCADE_ROW_LABELS)
        pick = [i for i in range(self.rows - 1, -1, -gap) if math.isfinite(rpm[i])]
        if pick:
            # Inside the image's left edge (the far backward band, usually empty): outside,
            # the auto-fitted view would cut the labels off.
            x = 0.12 * self._freqs.size
            labels = (tuple(pick), tuple(f'{rpm[i]:.0f} rpm' for i in pick))
            if labels != self._row_labels:  # at a steady speed they stay as they are
                self._row_labels = labels
                sdk.log_fields(rec, 'cascade/rows', 'Points2D',
                               positions=[(x, (i + 0.5) * k) for i in pick],
                               labels=list(labels[1]))

    def _log_axis(self, rec: Any) -> None:
        """Frequency ticks, the 0 Hz line and the colour legend, in image pixels."""
        rr = sdk.rr()
        self._axis_logged = True
        # The image's rows stretched to about 2:3 (height:width) in the view's pixels, in
        # which the axis, ticks, legend and row labels are placed.
        rec.log('cascade/image', rr.Transform3D(scale=[1.0, float(self.stretch), 1.0]),
                static=True)
        f = self._freqs
        span = max(abs(float(f[0])), abs(float(f[-1])))
        ticks = plot2d.ticks_between(-span, span, plot2d.nice_step(2.0 * span, 4))
        col = np.interp(ticks, f, np.arange(f.size)) + 0.5
        h = float(self.rows * self.stretch)
        u = 0.01 * f.size  # one hundredth of the width: spacing of the labels below
        strips = [[(c, h), (c, h + u)] for c in col]
        zero = float(np.interp(0.0, f, np.arange(f.size))) + 0.5
        strips.append([(zero, 0.0), (zero, h)])
        rec.log('cascade/axis', rr.LineStrips2D(
            strips, colors=[style.GRID], radii=[0.3], draw_order=5.0), static=True)
        rec.log('cascade/ticks', rr.Points2D(
            [(c, h + 3 * u) for c in col], radii=[0.01], colors=[style.GRID],
            labels=[_fmt_hz(t) + (' Hz' if t else '') for t in ticks], draw_order=5.0),
            static=True)
        # Colour legend: a bar of the fixed scale under the axis, labelled in µm.
        lo, hi = CASCADE_DB
        n = 40
        x0, x1 = 0.1 * f.size, 0.9 * f.size
        xs = np.linspace(x0, x1, n + 1)
        y = h + 9 * u
        seg = [[(xs[i], y), (xs[i + 1], y)] for i in range(n)]
        colours = style.viridis((np.arange(n) + 0.5) / n)
        rec.log('cascade/legend', rr.LineStrips2D(
            seg, colors=colours, radii=[1.2 * u], draw_order=5.0), static=True)
        decades = np.arange(math.ceil(lo / 40.0), math.floor(hi / 40.0) + 1) * 40.0
        rec.log('cascade/legend_ticks', rr.Points2D(
            [(x0 + (d - lo) / (hi - lo) * (x1 - x0), y + 3.5 * u) for d in decades],
            radii=[0.01], colors=[style.GRID],
            labels=[f'{10.0 ** (d / 20.0):g} µm' for d in decades], draw_order=5.0),
            static=True)
