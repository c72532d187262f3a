"""
Proximity-probe geometry: probe readings to shaft X/Y in the stator frame and back.

Frame ``rotor_probe_plane`` (REP 103 style, stator-fixed): z along the rotor axis, the
rotor spins counterclockwise about +z, so a positive whirl angle rate is forward whirl.
A probe mounted at angle ``a`` (counterclockwise from +x) reads the shaft displacement
projected on its axis, ``d = X cos(a) + Y sin(a)``.  Any two non-parallel probes fix the
shaft position; they need not be orthogonal.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike

#: Smallest |sin(a_y - a_x)| accepted: below it the two probe axes are nearly parallel and
#: the inversion would amplify probe noise by more than 1 / MIN_SIN (= 100 times).
MIN_SIN = 0.01


@dataclass(frozen=True)
class ProbePair:
    """
    Mounting angles of the two probes of one measurement plane.

    Parameters
    ----------
    x_angle_rad : float
        Angle of the "X" probe axis, counterclockwise from the frame's +x axis [rad].
        Default 45° (π/4).
    y_angle_rad : float
        Angle of the "Y" probe axis [rad].  Default 135° (3π/4): the usual X/Y pair at
        ±45° from vertical +y.

    Raises
    ------
    ValueError
        If an angle is not finite, or the axes are (nearly) parallel.

    """

    x_angle_rad: float = math.pi / 4.0
    y_angle_rad: float = 3.0 * math.pi / 4.0

    def __post_init__(self) -> None:
        for name in ('x_angle_rad', 'y_angle_rad'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value)):
                raise ValueError(f'probe angle {name} must be a finite number [rad], '
                                 f'got {value!r}')
            object.__setattr__(self, name, float(value))
        s = math.sin(self.y_angle_rad - self.x_angle_rad)
        if abs(s) < MIN_SIN:
            raise ValueError(
                f'probe axes at {math.degrees(self.x_angle_rad):g}° and '
                f'{math.degrees(self.y_angle_rad):g}° are (nearly) parallel: '
                f'|sin(difference)| = {abs(s):.3g} < {MIN_SIN}; they cannot fix X and Y')

    @classmethod
    def from_degrees(cls, x_angle_deg: float, y_angle_deg: float) -> 'ProbePair':
        """Build a probe pair from mounting angles in degrees."""
        return cls(math.radians(x_angle_deg), math.radians(y_angle_deg))

    @property
    def matrix(self) -> np.ndarray:
        """Return the 2×2 matrix A with (d_x, d_y) = A (X, Y)."""
        ax, ay = self.x_angle_rad, self.y_angle_rad
        return np.array([[math.cos(ax), math.sin(ax)], [math.cos(ay), math.sin(ay)]])

    @property
    def inverse(self) -> np.ndarray:
        """Return the 2×2 matrix A⁻¹ with (X, Y) = A⁻¹ (d_x, d_y)."""
        return np.linalg.inv(self.matrix)

    def to_shaft(self, probe_x: ArrayLike, probe_y: ArrayLike
                 ) -> Tuple[np.ndarray, np.ndarray]:
        """
        Convert the two probe readings to the shaft position (X, Y) in the frame.

        Parameters
        ----------
        probe_x, probe_y : array_like
            Readings of the X and Y probes (same shape, any length unit).

        Returns
        -------
        tuple of numpy.ndarray
            Shaft X and Y, in the unit of the readings.

        """
        dx = np.asarray(probe_x, dtype=float)
        dy = np.asarray(probe_y, dtype=float)
        if dx.shape != dy.shape:
            raise ValueError(f'probe_x and probe_y differ in shape: {dx.shape} vs {dy.shape}')
        m = self.inverse
        return m[0, 0] * dx + m[0, 1] * dy, m[1, 0] * dx + m[1, 1] * dy

    def to_probes(self, x: ArrayLike, y: ArrayLike) -> Tuple[np.ndarray, np.ndarray]:
        """
        Convert shaft positions (X, Y) to the readings of the two probes.

        Parameters
        ----------
        x, y : array_like
            Shaft position components along the frame's x and y axes.

        Returns
        -------
        tuple of numpy.ndarray
            Readings ``(d_x, d_y)`` with d = X cos(a) + Y sin(a) for each probe.

        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.shape != y.shape:
            raise ValueError(f'x and y differ in shape: {x.shape} vs {y.shape}')
        m = self.matrix
        return m[0, 0] * x + m[0, 1] * y, m[1, 0] * x + m[1, 1] * y
