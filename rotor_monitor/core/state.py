"""
A state of the piecewise-smooth system, the initial state of a run, the engine's vectors.

:class:`State`, :func:`initial_state` and the conversions of a
:class:`~rotor_monitor.core.params.RotorParams` and a state to the vectors of
:mod:`rotor_monitor.core.engine`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Union

import numpy as np

from rotor_monitor.core import engine as eng
from rotor_monitor.core.analytic import rolling_radius
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams


@dataclass(frozen=True)
class State:
    """
    A state of the piecewise-smooth system in its mode's coordinates.

    ``y`` is (X, Y, X', Y', θ) in FREE mode and (R, R', φ, φ', θ) in the contact modes.
    """

    mode: Mode
    y: tuple

    def polar(self) -> tuple:
        """(R, R', φ, φ', θ) whatever the mode."""
        y = np.zeros(eng.NY)
        y[:5] = self.y
        if self.mode == Mode.FREE:
            out = np.zeros(eng.NY)
            eng.polar_of(y, out)
            return tuple(out[:5])
        return tuple(y[:5])

    def cartesian(self) -> tuple:
        """(X, Y, X', Y', θ) whatever the mode."""
        y = np.zeros(eng.NY)
        y[:5] = self.y
        if self.mode == Mode.FREE:
            return tuple(y[:5])
        out = np.zeros(eng.NY)
        eng.cartesian_of(y, out)
        return tuple(out[:5])


def param_vector(p: RotorParams) -> np.ndarray:
    """Return the engine's parameter vector of a RotorParams."""
    v = np.zeros(eng.NP)
    v[eng.P_BETA], v[eng.P_ZETA], v[eng.P_GAMMA], v[eng.P_MU] = p.beta, p.zeta, p.gamma, p.mu
    v[eng.P_R0], v[eng.P_RD] = p.r0, p.rd
    v[eng.P_UNB] = 1.0 if p.unbalance else 0.0
    v[eng.P_ALPHA] = 0.0
    return v


def _full(vec5: tuple, omega: float) -> np.ndarray:
    """Return the engine's state vector of a 5-component state at speed Ω."""
    y = np.zeros(eng.NY)
    y[:5] = vec5
    y[eng.Y_OMEGA] = omega
    return y


def classify_state(polar: tuple, p: RotorParams) -> Mode:
    """
    Return the mode a physical state (R, R', φ, φ', θ) belongs to under parameters p.

    R < R0 is free flight; in contact the sign of H = Ω Rd + R φ' picks S1 or S2, and a
    state on Σ is placed by Filippov's rule (sliding where L_F1 H < 0 < L_F2 H).
    """
    r = polar[0]
    if r < p.r0:
        return Mode.FREE
    return Mode(eng.mode_for_contact_state(_full(polar, p.omega), param_vector(p)))


def state_from_polar(polar: tuple, p: RotorParams) -> State:
    """Build the State of a physical polar state, in the coordinates of its mode."""
    mode = classify_state(polar, p)
    y = _full(polar, p.omega)
    if mode == Mode.FREE:
        out = np.zeros(eng.NY)
        eng.cartesian_of(y, out)
        return State(mode, tuple(out[:5]))
    if mode == Mode.STICK:
        y[3] = -p.omega * p.rd / y[0]
    return State(mode, tuple(y[:5]))


StartSpec = Union[str, State]


def initial_state(p: RotorParams, start: StartSpec = 'backward') -> State:
    """
    Return the initial state of a run.

    Parameters
    ----------
    p : RotorParams
        Parameters.
    start : {'backward', 'forward'} or State
        ``'backward'`` (default): on Σ at the analytic pure-rolling radius, R' = 0,
        φ' = −Ω Rd / R, φ = θ = 0 — placed on Σs where friction can hold it, else in the
        slip region Filippov's rule gives; if the rolling radius is inside the clearance
        (very low Ω) the start is at 1.001 R0.  ``'forward'``: a small synchronous forward
        orbit in free flight, R = 0.1 R0, φ' = Ω.  A State is used as given.

    Returns
    -------
    State
        The initial state.

    """
    if isinstance(start, State):
        return start
    if start == 'backward':
        r = max(float(rolling_radius(p.omega, p.beta, p.r0, p.rd)), 1.001 * p.r0)
        dphi = -p.omega * p.rd / r
        return state_from_polar((r, 0.0, 0.0, dphi, 0.0), p)
    if start == 'forward':
        a = 0.1 * p.r0
        return State(Mode.FREE, (a, 0.0, 0.0, a * p.omega, 0.0))
    raise ValueError(f"start must be 'backward', 'forward' or a State, got {start!r}")
