"""
The records of a run: samples, located events, relative-angle periods and sections.

:class:`Trajectory`, :class:`Events`, :class:`Periods` and :class:`Sections`;
:class:`rotor_monitor.core.simulate.Simulator` returns them; their concatenation joins
the blocks of a run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from rotor_monitor.core import engine as eng


@dataclass
class Events:
    """Located switching events: time τ, kind (EventKind), mode after, and X, Y there."""

    tau: np.ndarray
    kind: np.ndarray
    mode: np.ndarray
    x: np.ndarray
    y: np.ndarray

    def __len__(self) -> int:
        return len(self.tau)

    @classmethod
    def empty(cls) -> 'Events':
        """Return an empty event list."""
        z = np.zeros(0)
        return cls(z, z.astype(np.int8), z.astype(np.int8), z, z)

    @classmethod
    def concatenate(cls, parts) -> 'Events':
        """Join event lists in time order."""
        parts = [p for p in parts if len(p)]
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in ('tau', 'kind', 'mode', 'x', 'y')))


def _columns(rec: np.ndarray, n: int) -> np.ndarray:
    """
    Copy the first n columns of a record matrix, each contiguous, in one transposed copy.

    The rows of the result are the columns (one copy instead of n: the record lists of a
    run_until call are short and n separate copies were a third of its Python overhead).
    """
    return np.ascontiguousarray(rec[:, :n].T)


@dataclass
class Periods:
    """
    Exact statistics of each completed relative-angle period (ψ = θ − φ advances 2π).

    Attributes
    ----------
    tau_end, period : numpy.ndarray
        End time and length T of each period.
    tau_rel : numpy.ndarray
        Time on Σs (pure rolling) divided by T.
    contact_fraction : numpy.ndarray
        Time with R ≥ R0 divided by T.
    crossings, separations, sticks, slips : numpy.ndarray
        Event counts inside the period.
    r_mean, r_min, r_max : numpy.ndarray
        Mean (exact quadrature), minimum and maximum of R.
    whirl_speed : numpy.ndarray
        Mean φ' (negative: backward whirl).
    vrel_mean : numpy.ndarray
        Mean V_rel over the contact time (0 without contact).

    """

    tau_end: np.ndarray
    period: np.ndarray
    tau_rel: np.ndarray
    contact_fraction: np.ndarray
    crossings: np.ndarray
    separations: np.ndarray
    sticks: np.ndarray
    slips: np.ndarray
    r_mean: np.ndarray
    r_min: np.ndarray
    r_max: np.ndarray
    whirl_speed: np.ndarray
    vrel_mean: np.ndarray

    _FIELDS = ('tau_end', 'period', 'tau_rel', 'contact_fraction', 'crossings',
               'separations', 'sticks', 'slips', 'r_mean', 'r_min', 'r_max', 'whirl_speed',
               'vrel_mean')

    def __len__(self) -> int:
        return len(self.tau_end)

    @classmethod
    def from_records(cls, rec: np.ndarray) -> 'Periods':
        """Build from the engine's period records (n × 13); ``records`` holds them as rows."""
        cols = _columns(rec, len(cls._FIELDS))
        out = cls(*cols)
        # The fields' own floats as rows (a view, not the engine's buffer, which the next
        # call reuses): RunRecord takes them as they are.
        out.records = cols.T
        return out

    @classmethod
    def concatenate(cls, parts) -> 'Periods':
        """Join period lists in time order."""
        parts = list(parts)
        if not parts:
            return cls.from_records(np.zeros((0, eng.NPR)))
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls._FIELDS))


@dataclass
class Sections:
    """
    Extrema of R (R' = 0) located on the dense output; the maxima are a Poincaré section.

    Attributes
    ----------
    tau, r, psi, dphi : numpy.ndarray
        Time, R, relative angle ψ = θ − φ (continuous up to multiples of 2π), φ'.
    mode : numpy.ndarray
        Mode at the extremum.
    int_r, int_vrel, phi : numpy.ndarray
        ∫R dτ, ∫V_rel dτ over contact, and the continuous φ there (differences between two
        points give exact window means).
    kind : numpy.ndarray
        +1 for a maximum of R, −1 for a minimum.

    """

    tau: np.ndarray
    r: np.ndarray
    psi: np.ndarray
    dphi: np.ndarray
    mode: np.ndarray
    int_r: np.ndarray
    int_vrel: np.ndarray
    phi: np.ndarray
    kind: np.ndarray

    _FIELDS = ('tau', 'r', 'psi', 'dphi', 'mode', 'int_r', 'int_vrel', 'phi', 'kind')

    def __len__(self) -> int:
        return len(self.tau)

    @classmethod
    def from_records(cls, rec: np.ndarray) -> 'Sections':
        """Build from the engine's extremum records (n × 9); ``records`` holds them as rows."""
        cols = _columns(rec, len(cls._FIELDS))
        out = cls(*cols)
        # The fields' own floats as rows (a view, not the engine's buffer, which the next
        # call reuses): RunRecord takes them as they are.
        out.records = cols.T
        return out

    @classmethod
    def concatenate(cls, parts) -> 'Sections':
        """Join section lists in time order."""
        parts = list(parts)
        if not parts:
            return cls.from_records(np.zeros((0, eng.NSE)))
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in cls._FIELDS))

    def tail(self, n: int) -> 'Sections':
        """Return the last n points."""
        sl = slice(max(0, len(self) - n), len(self))
        return Sections(*(getattr(self, f)[sl] for f in self._FIELDS))


@dataclass
class Trajectory:
    """
    Samples of the state at a fixed rate plus the located events.

    All sample arrays have one entry per sample: time ``tau``, Cartesian ``x``, ``y``
    (X = R cos φ, Y = R sin φ, stator frame), ``r``, ``dr`` (R'), ``phi`` (wrapped to
    (−π, π]), ``dphi`` (φ'), ``theta`` (rotor angle Ωτ, wrapped to [0, 2π)), ``vrel``
    (V_rel = Ω Rd + φ' R, exactly 0 on Σs), ``mode`` (Mode values, int8) and ``omega``
    (the speed Ω, which changes during a ramp).

    """

    tau: np.ndarray
    x: np.ndarray
    y: np.ndarray
    r: np.ndarray
    dr: np.ndarray
    phi: np.ndarray
    dphi: np.ndarray
    theta: np.ndarray
    vrel: np.ndarray
    mode: np.ndarray
    events: Events = field(default_factory=Events.empty)
    periods: Optional[Periods] = None
    sections: Optional[Sections] = None
    omega: Optional[np.ndarray] = None

    def __len__(self) -> int:
        return len(self.tau)

    @classmethod
    def from_samples(cls, s: np.ndarray, events: Events, periods: Optional[Periods],
                     sections: Optional[Sections] = None) -> 'Trajectory':
        """Build from the engine's sample matrix (n × 10)."""
        return cls(tau=s[:, eng.S_TAU].copy(), x=s[:, eng.S_X].copy(), y=s[:, eng.S_Y].copy(),
                   r=s[:, eng.S_R].copy(), dr=s[:, eng.S_DR].copy(),
                   phi=s[:, eng.S_PHI].copy(), dphi=s[:, eng.S_DPHI].copy(),
                   theta=s[:, eng.S_THETA].copy(), vrel=s[:, eng.S_VREL].copy(),
                   mode=s[:, eng.S_MODE].astype(np.int8), events=events, periods=periods,
                   sections=sections, omega=s[:, eng.S_OMEGA].copy())

    @classmethod
    def concatenate(cls, parts) -> 'Trajectory':
        """Join consecutive trajectories."""
        parts = list(parts)
        names = ('tau', 'x', 'y', 'r', 'dr', 'phi', 'dphi', 'theta', 'vrel', 'mode', 'omega')
        arrays = {n: np.concatenate([getattr(p, n) for p in parts]) for n in names}
        return cls(**arrays, events=Events.concatenate(p.events for p in parts),
                   periods=Periods.concatenate(p.periods for p in parts
                                               if p.periods is not None),
                   sections=Sections.concatenate(p.sections for p in parts
                                                 if p.sections is not None))
