"""
Logging a view entity only when it changed visibly since it was last logged.

At real time every window gets a view, and at a steady state most of a view moves by far
less than a pixel from one window to the next (the 1X ellipse, the keyphasor dot, the
mean shaft position, the spectrum's stems and labels): each such log costs 60–120 µs of
SDK calls and draws the same picture.  An entity is logged again once any of its points
moved by :data:`PIXEL_FRACTION` of a pixel of the documented 1600-px screen, or its
texts or its number of points changed.  The viewer shows an entity's latest logged data
at the time cursor, so the display at any time differs from every window's data by less
than that fraction of a pixel (the error is bounded against the last logged data, not
accumulated).
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

#: Width of the monitoring screen the displays are sized for [px] (docs/detector.md).
SCREEN_PX = 1600

#: Movement, in pixels of a panel as wide as the whole screen, below which a view entity
#: is not logged again: a tenth of a pixel; a panel is narrower, so less on the screen.
PIXEL_FRACTION = 0.1


def tolerance(span: float) -> float:
    """Return the movement [scene units] that counts as a change in a view ``span`` wide."""
    return abs(float(span)) * PIXEL_FRACTION / SCREEN_PX


class ChangeFilter:
    """
    The data last logged per entity, and whether new data differs visibly from it.

    Call :meth:`changed` before logging; it remembers the data it says True for.
    :meth:`reset` forgets everything (a new file starts: every entity is logged again).
    """

    def __init__(self) -> None:
        """Start with nothing logged."""
        self._last: Dict[str, Tuple[np.ndarray, Optional[tuple]]] = {}

    def reset(self) -> None:
        """Forget what was logged."""
        self._last = {}

    def changed(self, path: str, points: Any, tol: float,
                texts: Optional[Sequence[str]] = None) -> bool:
        """
        Whether ``points`` (any shape) or ``texts`` differ from those last logged at ``path``.

        Parameters
        ----------
        path : str
            Entity.
        points : array_like
            The entity's coordinates in scene units.
        tol : float
            Largest movement of any coordinate that is not a change (see :func:`tolerance`).
        texts : sequence of str, optional
            Labels: any difference is a change.

        Returns
        -------
        bool
            True (and the data is remembered as logged) if the entity should be logged.

        """
        pts = np.asarray(points, dtype=float)
        labels = None if texts is None else tuple(texts)
        last = self._last.get(path)
        if last is not None and last[1] == labels and last[0].shape == pts.shape and (
                pts.size == 0 or float(np.max(np.abs(pts - last[0]))) < tol):
            return False
        self._last[path] = (pts.copy(), labels)
        return True
