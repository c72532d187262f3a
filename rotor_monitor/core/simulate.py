"""
Exact (event-driven Filippov) simulation of the rotor/stator system.

:class:`Simulator` is a stateful integrator that advances in blocks of samples and can
change parameters between blocks (as the ``sim`` node does); :func:`simulate` is the
one-shot form.  The numerics live in :mod:`rotor_monitor.core.engine`, the records of a
run in :mod:`rotor_monitor.core.trajectory` and its states in
:mod:`rotor_monitor.core.state`.
"""

from __future__ import annotations

import math
import threading
from typing import Optional

import numpy as np

from rotor_monitor.core import defaults
from rotor_monitor.core import engine as eng
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.state import (_full, initial_state, param_vector, StartSpec, State,
                                      state_from_polar)
from rotor_monitor.core.trajectory import Events, Periods, Sections, Trajectory

_STATUS_TEXT = {
    eng.STATUS_EVENT_BUDGET: 'the event budget was exhausted (chattering or Zeno behaviour: '
                             'more switchings than max_events allows)',
    eng.STATUS_ZENO: 'more than 16 consecutive switchings at the same instant (Zeno point)',
    eng.STATUS_STEP_TOO_SMALL: 'the step size fell below the round-off limit',
    eng.STATUS_DIVERGED: 'the orbit diverged (non-finite or |R| > 1e9)',
    eng.STATUS_PERIOD_BUFFER: 'too many relative-angle periods in one call',
}
#: Short name of each failure (:attr:`FilippovError.kind`; a failed sweep row's regime).
_STATUS_KIND = {
    eng.STATUS_EVENT_BUDGET: 'event_budget',
    eng.STATUS_ZENO: 'zeno',
    eng.STATUS_STEP_TOO_SMALL: 'step_too_small',
    eng.STATUS_DIVERGED: 'diverged',
    eng.STATUS_PERIOD_BUFFER: 'period_buffer',
}


#: Record buffers kept per thread between engine calls, up to this many float64 each.
_SCRATCH_MAX = 2 ** 21
_scratch = threading.local()


def _record_buffer(name: str, rows: int, cols: int) -> np.ndarray:
    """
    Return an uninitialised (rows, cols) buffer for the engine's records.

    Reused between calls in one thread: fresh worst-case buffers (megabytes; the engine
    writes only the first rows) cost a map, page faults and an unmap on every call, some
    0.2 ms, 2-3 % of a 1300 τ run.  Every row that is read back is copied out before
    the call returns, and the engine is given exactly ``rows`` rows as before.
    """
    if rows * cols > _SCRATCH_MAX:
        return np.empty((rows, cols))
    buf = getattr(_scratch, name, None)
    if buf is None or buf.shape[0] < rows:
        buf = np.empty((max(rows, 1024), cols))
        setattr(_scratch, name, buf)
    return buf[:rows]


class FilippovError(RuntimeError):
    """
    The integration could not be continued (Zeno point, event budget, divergence).

    Parameters
    ----------
    message : str
        What stopped, where and for which parameters.
    kind : str
        Short name of the failure: 'diverged', 'zeno', 'event_budget', 'step_too_small',
        'period_buffer', or 'failed' when not known.
    tau : float
        Time at which the integration stopped (NaN when not known).

    """

    def __init__(self, message: str, kind: str = 'failed', tau: float = math.nan) -> None:
        super().__init__(message)
        self.kind = kind
        self.tau = tau

    def __reduce__(self):
        # Pickled to pool and Dask workers' parents with its kind and τ (the default
        # reduce of an exception passes only its args).
        return (type(self), (str(self), self.kind, self.tau))


class Simulator:
    """
    Stateful exact integrator of the Filippov rotor/stator system.

    Parameters
    ----------
    params : RotorParams
        Model parameters.
    start : {'backward', 'forward'} or State
        Initial state, see :func:`initial_state`.
    rtol, atol : float
        Tolerances of the DOP853 steps.
    max_step : float
        Largest step in τ; it also bounds how far a grazing could hide inside one step.
    max_event_rate : float
        Event budget: at most this many switching events per unit of τ (plus 1000) in
        one call before :class:`FilippovError` is raised (chattering guard).

    Examples
    --------
    >>> sim = Simulator(RotorParams(omega=0.4, mu=0.2))
    >>> block = sim.advance(1000, 0.05)    # samples at τ = 0, 0.05, ..., 49.95
    >>> sim.tau
    50.0

    """

    def __init__(self, params: RotorParams, start: StartSpec = 'backward',
                 rtol: float = defaults.RTOL, atol: float = defaults.ATOL,
                 max_step: float = defaults.MAX_STEP, max_event_rate: float = 50.0) -> None:
        for name, v, lo in (('rtol', rtol, 1e-14), ('atol', atol, 0.0),
                            ('max_step', max_step, 0.0), ('max_event_rate', max_event_rate, 0.0)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > lo):
                raise ValueError(f'{name} must be a finite number > {lo:g}, got {v!r}')
        self._params = params
        self._p = param_vector(params)
        st = initial_state(params, start)
        self._mode = int(st.mode)
        self._y = _full(st.y, params.omega)
        self._tau = 0.0
        self.rtol, self.atol, self.max_step = float(rtol), float(atol), float(max_step)
        self.max_event_rate = float(max_event_rate)
        self._h = 0.01
        self._tr = np.zeros(eng.NT)
        self._work = np.zeros((40, eng.NY))
        self._last_period: Optional[np.ndarray] = None
        self.n_steps = 0
        self.n_rejected = 0
        self.n_fev = 0
        self.n_recoveries = 0

    @property
    def params(self) -> RotorParams:
        """Return the current parameters."""
        return self._params

    @property
    def tau(self) -> float:
        """Return the current nondimensional time."""
        return self._tau

    @property
    def mode(self) -> Mode:
        """Return the current mode."""
        return Mode(self._mode)

    @property
    def state(self) -> State:
        """Return the current state."""
        return State(Mode(self._mode), tuple(self._y[:5]))

    @property
    def tau_rel_last_period(self) -> Optional[float]:
        """τ_rel of the last completed relative-angle period, None before the first."""
        if self._last_period is None:
            return None
        return float(self._last_period[eng.PR_TAU_REL])

    @property
    def last_period(self) -> Optional[Periods]:
        """Statistics of the last completed relative-angle period, None before the first."""
        if self._last_period is None:
            return None
        return Periods.from_records(self._last_period[None, :])

    def cumulative(self) -> tuple:
        """
        Return (∫R dτ, ∫V_rel dτ over contact, continuous φ) from τ = 0 to now.

        Differences between two calls give exact window means of R, V_rel and φ'.
        """
        return (float(self._y[5] + self._tr[eng.T_Q5OFF]),
                float(self._y[6] + self._tr[eng.T_Q6OFF]), float(self._tr[eng.T_PHI_CONT]))

    def set_params(self, params: RotorParams) -> None:
        """
        Continue from the current physical state with new parameters.

        The physical state (R, R', φ, φ', θ) is kept; only the mode is decided anew, since
        a new speed moves Σ (V_rel = Ω Rd + φ' R) and a new R0 moves the contact circle.
        """
        polar = self.state.polar()
        if self._mode == Mode.STICK:
            polar = polar[:3] + (-self._params.omega * self._params.rd / polar[0],) + polar[4:]
        self._params = params
        self._p = param_vector(params)
        st = state_from_polar(polar, params)
        self._mode = int(st.mode)
        self._y[:5] = st.y
        self._y[eng.Y_OMEGA] = params.omega

    def advance(self, n_samples: int, dt: float, omega_end: Optional[float] = None
                ) -> Trajectory:
        """
        Integrate over n_samples · dt and return the samples at τ + k dt, k < n_samples.

        Parameters
        ----------
        n_samples : int
            Number of samples (≥ 0); the first one is the current state.
        dt : float
            Sample interval in τ (> 0).
        omega_end : float, optional
            Speed at the end of the call: Ω changes linearly from the current speed to it
            (a run-up or coast-down, integrated exactly, with the tangential inertia of
            the unbalance); ``params.omega`` is omega_end afterwards.  None keeps Ω.

        Returns
        -------
        Trajectory
            The samples, the events and the periods completed during the call.

        Raises
        ------
        FilippovError
            On a Zeno point, an exhausted event budget or divergence.

        """
        if isinstance(n_samples, bool) or int(n_samples) != n_samples or n_samples < 0:
            raise ValueError(f'n_samples must be an integer >= 0, got {n_samples!r}')
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f'dt must be a finite number > 0, got {dt!r}')
        n = int(n_samples)
        t_end = self._tau + n * dt
        if omega_end is None or n == 0 or omega_end == self._params.omega:
            return self._run(t_end, self._tau, dt, n)
        target = self._params.replace(omega=omega_end)  # validates omega_end
        self._p[eng.P_ALPHA] = (target.omega - self._params.omega) / (n * dt)
        try:
            tr = self._run(t_end, self._tau, dt, n)
        finally:
            self._p[eng.P_ALPHA] = 0.0
        # Land exactly on the target speed (the integrated Ω is within round-off of it).
        self._y[eng.Y_OMEGA] = target.omega
        if self._mode == Mode.STICK:
            self._y[3] = -target.omega * target.rd / self._y[0]
        self._params = target
        return tr

    def run_until(self, tau_end: float, dt: Optional[float] = None) -> Trajectory:
        """Integrate to tau_end, sampling every dt (no samples when dt is None)."""
        if not (math.isfinite(tau_end) and tau_end >= self._tau):
            raise ValueError(f'tau_end must be finite and >= the current time {self._tau}')
        if dt is None:
            return self._run(tau_end, self._tau, 1.0, 0)
        n = int(math.floor((tau_end - self._tau) / dt + 1e-9))
        return self._run(tau_end, self._tau, dt, n)

    #: Longest span of one engine call; longer runs are split so that the period and
    #: event buffers stay small.
    CHUNK = 2000.0

    def _run(self, t_end: float, t0: float, dt: float, n: int) -> Trajectory:
        budget = int(1000 + self.max_event_rate * (t_end - self._tau))
        parts = []
        k_done = 0
        while True:
            t_hi = min(t_end, self._tau + self.CHUNK)
            if t_hi >= t_end:
                k_hi = n
            else:
                k_hi = min(n, int(math.floor((t_hi - t0) / dt)) + 1)
            tr = self._call(t_hi, t0 + k_done * dt, dt, k_hi - k_done, budget)
            budget -= len(tr.events)
            parts.append(tr)
            k_done = k_hi
            if self._tau >= t_end:
                break
        return parts[0] if len(parts) == 1 else Trajectory.concatenate(parts)

    def _call(self, t_end: float, t0: float, dt: float, n: int, max_events: int
              ) -> Trajectory:
        span = t_end - self._tau
        samples = np.zeros((n, eng.NS))
        # The engine writes every row it counts and only those are read, so the record
        # buffers need no zeroing: sized for the worst case (megabytes on a long call),
        # zeroing them cost 3 % of a 1300 τ run; they are reused (see _record_buffer).
        events = _record_buffer('events', max(max_events, 0), eng.NE)
        periods = _record_buffer('periods', int(64 + 20.0 * span), eng.NPR)
        sections = _record_buffer('sections', int(64 + 20.0 * span), eng.NSE)
        counters = np.zeros(eng.NC)
        mode = eng.run(self._mode, self._y, self._tau, t_end, t0, dt, n, self._p, self.rtol,
                       self.atol, self._h, self.max_step, max(max_events, 0), samples,
                       events, periods, sections, self._tr, counters, self._work)
        status = int(counters[eng.C_STATUS])
        self.n_steps += int(counters[eng.C_NSTEP])
        self.n_rejected += int(counters[eng.C_NREJ])
        self.n_fev += int(counters[eng.C_NFEV])
        self.n_recoveries += int(counters[eng.C_NRECOVER])
        if status != eng.STATUS_OK:
            raise FilippovError(
                f'integration stopped at τ = {counters[eng.C_T]:.9g} in mode '
                f'{Mode(int(counters[eng.C_MODE])).name}: {_STATUS_TEXT[status]} '
                f'(params {self._params.as_dict()})', _STATUS_KIND[status],
                float(counters[eng.C_T]))
        self._mode = int(mode)
        self._tau = float(t_end)
        self._h = float(counters[eng.C_H])
        ne = int(counters[eng.C_NEVENT])
        npd = int(counters[eng.C_NPERIOD])
        if npd:
            self._last_period = periods[npd - 1].copy()
        ev = Events(events[:ne, 0].copy(), events[:ne, 1].astype(np.int8),
                    events[:ne, 2].astype(np.int8), events[:ne, 3].copy(),
                    events[:ne, 4].copy())
        nse = int(counters[eng.C_NSECTION])
        return Trajectory.from_samples(samples, ev, Periods.from_records(periods[:npd]),
                                       Sections.from_records(sections[:nse]))


def simulate(params: RotorParams, t_end: float, dt: float, start: StartSpec = 'backward',
             rtol: float = defaults.RTOL, atol: float = defaults.ATOL,
             max_step: float = defaults.MAX_STEP, t_start: float = 0.0) -> Trajectory:
    """
    Simulate from τ = 0 to t_end and return samples at k·dt for τ ≥ t_start.

    Parameters
    ----------
    params : RotorParams
        Model parameters.
    t_end, dt : float
        End time and sample interval (τ units).
    start : {'backward', 'forward'} or State
        Initial state, see :func:`initial_state`.
    rtol, atol, max_step : float
        Integrator settings.
    t_start : float
        Samples (and events, periods) before this time are discarded (a transient).

    Returns
    -------
    Trajectory
        Samples, events and periods.

    """
    sim = Simulator(params, start, rtol=rtol, atol=atol, max_step=max_step)
    parts = []
    if t_start > 0:
        k0 = int(math.ceil(t_start / dt - 1e-9))
        sim.run_until(k0 * dt)
    parts.append(sim.run_until(t_end, dt))
    return Trajectory.concatenate(parts)
