"""
The record of one long run that the steady-state criterion judges.

:class:`RunRecord` keeps, from the first check on, everything a window of the run needs
for exact statistics: the relative-angle period records, the extrema of R (Poincaré
section), the located events with the cumulative time in contact and on Σs at each, and
a checkpoint of the state and the quadratures at the end of every chunk.  Any window
[t_a, t_b] between two recorded instants then has exact mean R, mean φ', τ_rel, contact
fraction and event counts (:meth:`RunRecord.window`).
"""

from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np

from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.core.trajectory import Periods, Sections, Trajectory


class _Rows:
    """A growable 2-D float array (amortised appends, views of the filled rows)."""

    def __init__(self, width: int) -> None:
        self._a = np.zeros((256, width))
        self.n = 0

    def extend(self, rows: np.ndarray) -> None:
        rows = np.asarray(rows, dtype=float).reshape(-1, self._a.shape[1])
        need = self.n + len(rows)
        if need > len(self._a):
            grown = np.zeros((max(need, 2 * len(self._a)), self._a.shape[1]))
            grown[:self.n] = self._a[:self.n]
            self._a = grown
        self._a[self.n:need] = rows
        self.n = need

    @property
    def rows(self) -> np.ndarray:
        return self._a[:self.n]

    def col(self, i: int) -> np.ndarray:
        return self._a[:self.n, i]


# Event columns: time, kind, mode after, then the cumulative time on Σs and in contact
# and the cumulative crossings and contact changes (contacts and separations) up to and
# including the event.
EV_T, EV_KIND, EV_MODE, EV_STICK, EV_CONTACT, EV_NCROSS, EV_NTOUCH = range(7)
# Checkpoint columns (end of every chunk): time, mode, R, R', φ', ∫R, ∫V_rel, φ.
CK_T, CK_MODE, CK_R, CK_DR, CK_DPHI, CK_INT_R, CK_INT_VREL, CK_PHI = range(8)
#: Event columns a window's cumulative counts start from.
_BASE_COLS = np.array([[EV_STICK, EV_CONTACT, EV_NCROSS, EV_NTOUCH]])


def _rows_of(table: Any) -> np.ndarray:
    """
    Rows of a Periods or Sections table, one column per field in ``_FIELDS`` order.

    The engine's own records when the table was built from them (its fields are copies
    of their columns: the same floats, not stacked again after every chunk).
    """
    rec = getattr(table, 'records', None)
    if rec is not None and rec.shape == (len(table), len(table._FIELDS)):
        return rec
    return np.column_stack([getattr(table, f) for f in table._FIELDS])


class RunRecord:
    """
    Periods, section points, events and chunk checkpoints of a run, from a start time on.

    Parameters
    ----------
    sim : Simulator
        The simulator at the start of the record (its time, mode and quadratures).

    """

    def __init__(self, sim: Simulator) -> None:
        self.periods = _Rows(len(Periods._FIELDS))
        self.sections = _Rows(len(Sections._FIELDS))
        self.events = _Rows(7)
        self.checkpoints = _Rows(8)
        self.t0 = sim.tau
        self.mode0 = int(sim.mode)
        self._checkpoint(sim)

    def _checkpoint(self, sim: Simulator) -> None:
        r, dr, _, dphi, _ = sim.state.polar()
        int_r, int_vrel, phi = sim.cumulative()
        self.checkpoints.extend([sim.tau, int(sim.mode), r, dr, dphi, int_r, int_vrel, phi])

    def add(self, sim: Simulator, tr: Trajectory) -> None:
        """Append the output of one chunk (``tr``) that ended at the simulator's time."""
        if tr.periods is not None and len(tr.periods):
            self.periods.extend(_rows_of(tr.periods))
        if tr.sections is not None and len(tr.sections):
            self.sections.extend(_rows_of(tr.sections))
        ev = tr.events
        if len(ev):
            t_prev, m_prev, stick, contact, ncross, ntouch = self._last_event()
            times = np.concatenate([[t_prev], ev.tau])
            modes = np.concatenate([[m_prev], ev.mode[:-1]]).astype(int)
            dur = np.diff(times)
            stick = stick + np.cumsum(np.where(modes == Mode.STICK, dur, 0.0))
            contact = contact + np.cumsum(np.where(modes != Mode.FREE, dur, 0.0))
            ncross = ncross + np.cumsum(ev.kind == EventKind.CROSSING)
            ntouch = ntouch + np.cumsum((ev.kind == EventKind.SEPARATION)
                                        | (ev.kind == EventKind.CONTACT))
            self.events.extend(np.column_stack([ev.tau, ev.kind, ev.mode, stick, contact,
                                                ncross, ntouch]))
        self._checkpoint(sim)

    def _last_event(self) -> Tuple[float, int, float, float, float, float]:
        if self.events.n == 0:
            return self.t0, self.mode0, 0.0, 0.0, 0.0, 0.0
        e = self.events.rows[-1]
        return (e[EV_T], int(e[EV_MODE]), e[EV_STICK], e[EV_CONTACT], e[EV_NCROSS],
                e[EV_NTOUCH])

    def cumulative_times(self, t: np.ndarray) -> Tuple[np.ndarray, ...]:
        """
        Cumulative (time on Σs, time in contact, crossings, contact changes, events) at t.

        Counted from the start of the record; events at t are included.
        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        ev = self.events.rows
        i = np.searchsorted(ev[:, EV_T], t, side='right') - 1
        first = i < 0
        j = np.maximum(i, 0)
        if len(ev) == 0:
            base = np.zeros((len(t), 4))
            count = np.zeros(len(t))
            t_ev = np.full(len(t), self.t0)
            mode = np.full(len(t), self.mode0)
        else:
            base = ev[j[:, None], _BASE_COLS]
            base[first] = 0.0
            count = (i + 1).astype(float)
            t_ev = np.where(first, self.t0, ev[j, EV_T])
            mode = np.where(first, self.mode0, ev[j, EV_MODE]).astype(int)
        since = t - t_ev
        stick = base[:, 0] + np.where(mode == Mode.STICK, since, 0.0)
        contact = base[:, 1] + np.where(mode != Mode.FREE, since, 0.0)
        return stick, contact, base[:, 2], base[:, 3], count

    def window(self, t_a: np.ndarray, t_b: np.ndarray, int_r: Tuple[np.ndarray, np.ndarray],
               int_vrel: Tuple[np.ndarray, np.ndarray], phi: Tuple[np.ndarray, np.ndarray]
               ) -> Dict[str, np.ndarray]:
        """
        Exact statistics of windows [t_a, t_b] (arrays of windows).

        ``int_r``, ``int_vrel`` and ``phi`` are the cumulative quadratures and the
        continuous φ at (t_a, t_b).  Returns the arrays length ``T``, ``tau_rel``,
        ``contact_fraction``, ``r_mean``, ``whirl``, ``vrel_mean`` (over contact),
        ``crossings``, ``contact_changes``, ``events`` (counts in (t_a, t_b]) and
        ``contact_time``.
        """
        t_a = np.atleast_1d(np.asarray(t_a, dtype=float))
        t_b = np.atleast_1d(np.asarray(t_b, dtype=float))
        # Both ends in one look-up (elementwise: the same values as two).
        n = len(t_a)
        both = self.cumulative_times(np.concatenate([t_a, t_b]))
        sa, ca, xa, pa, na = (c[:n] for c in both)
        sb, cb, xb, pb, nb = (c[n:] for c in both)
        span = t_b - t_a
        contact = cb - ca
        dv = int_vrel[1] - int_vrel[0]
        with np.errstate(invalid='ignore', divide='ignore'):
            vrel = np.where(contact > 0, dv / np.where(contact > 0, contact, 1.0), 0.0)
        return {'T': span, 'tau_rel': (sb - sa) / span, 'contact_fraction': contact / span,
                'r_mean': (int_r[1] - int_r[0]) / span, 'whirl': (phi[1] - phi[0]) / span,
                'vrel_mean': vrel, 'crossings': xb - xa, 'contact_changes': pb - pa,
                'events': nb - na, 'contact_time': contact}
