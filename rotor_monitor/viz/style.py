"""
Fixed colours of the monitoring screen, chosen to read on the viewer's dark and light themes.

Severity colours go green → amber → red → purple; every colour here is of middle lightness
(no white, no pale yellow), so it shows on a black and on a white background alike.
"""

from __future__ import annotations

from typing import Dict, Tuple

import numpy as np

RGB = Tuple[int, int, int]

PROBE_X: RGB = (31, 119, 180)      # blue
PROBE_Y: RGB = (230, 110, 0)       # orange
ORBIT: RGB = (0, 150, 170)         # teal
ONE_X: RGB = (200, 130, 0)         # dark amber
KEYPHASOR: RGB = (200, 0, 200)     # magenta
CLEARANCE: RGB = (214, 39, 40)     # red
GRID: RGB = (128, 128, 128)        # mid grey: axes, rings, ticks
BACKWARD: RGB = (214, 39, 40)      # spectrum: backward whirl
FORWARD: RGB = (31, 119, 180)      # spectrum: forward whirl
ALERT: RGB = (230, 160, 0)
DANGER: RGB = (214, 39, 40)

#: Status levels in order of severity, their plotted value and colour.
LEVELS: Tuple[str, ...] = ('OK', 'WARN', 'ERROR', 'STALE')
LEVEL_COLOURS: Dict[str, RGB] = {'OK': (44, 160, 44), 'WARN': (230, 160, 0),
                                 'ERROR': (214, 39, 40), 'STALE': (128, 128, 128)}

#: Regimes in order of severity (the Regime enum's values) with their colours and labels.
REGIMES: Tuple[Tuple[str, str, RGB], ...] = (
    ('no_contact', 'no contact', (44, 160, 44)),
    ('forward_rub', 'forward rub', (150, 160, 20)),
    ('intermittent_rub', 'intermittent rub', (230, 160, 0)),
    ('continuous_crossing', 'continuous crossing', (240, 120, 0)),
    ('backward_slip', 'backward slip', (220, 80, 20)),
    ('stick_slip', 'stick–slip', (214, 39, 40)),
    ('pure_rolling', 'pure rolling (dry whip)', (150, 0, 120)),
    ('undetermined', 'undetermined', (128, 128, 128)),
)
REGIME_COLOURS: Dict[str, RGB] = {name: colour for name, _, colour in REGIMES}
REGIME_LABELS: Dict[str, str] = {name: label for name, label, _ in REGIMES}

# Anchor colours of the viridis map (matplotlib's, sampled at 0, .25, .5, .75, 1); a
# piecewise-linear LUT is close enough for a display and keeps matplotlib out of the node.
_VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98],
                     [253, 231, 37]], dtype=float)


def level_colour(level: str) -> RGB:
    """Colour of a status level name (grey for an unknown one)."""
    return LEVEL_COLOURS.get(level, LEVEL_COLOURS['STALE'])


def viridis(u: np.ndarray) -> np.ndarray:
    """
    Map values in [0, 1] to RGB uint8 colours of (approximately) the viridis map.

    Parameters
    ----------
    u : numpy.ndarray
        Values, clipped to [0, 1]; NaN maps to 0.

    Returns
    -------
    numpy.ndarray
        Array of shape ``u.shape + (3,)``, dtype uint8.

    """
    u = np.nan_to_num(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
    return _VIRIDIS_LUT[np.rint(u * (len(_VIRIDIS_LUT) - 1)).astype(np.intp)]


def _interpolate(u: np.ndarray) -> np.ndarray:
    pos = u * (len(_VIRIDIS) - 1)
    i = np.minimum(pos.astype(int), len(_VIRIDIS) - 2)
    f = (pos - i)[..., None]
    return (_VIRIDIS[i] * (1.0 - f) + _VIRIDIS[i + 1] * f).astype(np.uint8)


# 1024 entries: a lookup costs a tenth of the interpolation, steps of 0.1 % are invisible.
_VIRIDIS_LUT = _interpolate(np.linspace(0.0, 1.0, 1024))
