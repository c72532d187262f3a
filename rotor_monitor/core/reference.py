"""
Plain-scipy reference integrator: ``solve_ivp`` (DOP853) per smooth segment.

A straightforward event-driven implementation of the same Filippov system as
:mod:`rotor_monitor.core.engine`, built only from scipy and Python: the right-hand sides
and switching rules are the engine's functions run as plain Python (``.py_func``), the
stepping, dense output and event location are scipy's (``solve_ivp`` with terminal
events and ``brentq``).  It is slow — a Python call per stage — and serves as the tested
reference that the compiled engine must match, and as the benchmark baseline.
"""

from __future__ import annotations

import math
from typing import List

import numpy as np

from rotor_monitor.core import engine as eng
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.simulate import FilippovError
from rotor_monitor.core.state import initial_state, param_vector, StartSpec
from rotor_monitor.core.trajectory import Events, Trajectory
from scipy.integrate import solve_ivp

_rhs = eng.rhs.py_func
_event_values = eng.event_values.py_func
_n_events = eng.n_events.py_func
_write_sample = eng._write_sample.py_func


def _transition(mode, idx, y, p, ynew):
    # The engine's switching rule, run as plain Python (it calls other jitted helpers,
    # which numba dispatchers also run from Python).
    return eng._transition.py_func(mode, idx, y, p, ynew)


def simulate_reference(params: RotorParams, t_end: float, dt: float,
                       start: StartSpec = 'backward', rtol: float = 1e-9,
                       atol: float = 1e-12, max_step: float = 0.5,
                       max_events: int = 100000, alpha: float = 0.0) -> Trajectory:
    """
    Simulate with scipy's solve_ivp, one call per smooth segment.

    Parameters
    ----------
    params : RotorParams
        Model parameters.
    t_end, dt : float
        End time and sample interval; samples at k·dt < t_end.
    start : {'backward', 'forward'} or State
        Initial state (see :func:`rotor_monitor.core.state.initial_state`).
    rtol, atol, max_step : float
        solve_ivp settings.
    max_events : int
        Event budget.
    alpha : float
        dΩ/dτ of a linear speed ramp starting at ``params.omega`` (0: constant speed).

    Returns
    -------
    Trajectory
        Samples and events (no period statistics).

    """
    p = param_vector(params)
    p[eng.P_ALPHA] = alpha
    st = initial_state(params, start)
    mode = int(st.mode)
    y = np.zeros(eng.NY)
    y[:5] = st.y
    y[eng.Y_OMEGA] = params.omega
    t = 0.0
    n = int(math.floor(t_end / dt + 1e-9))
    ts_all = np.arange(n) * dt
    samples = np.zeros((n, eng.NS))
    k = 0
    ev_rows: List[tuple] = []
    out = np.zeros(eng.NY)
    g = np.zeros(3)
    zeno = 0
    seg_start = 0.0
    while t < t_end:
        m = mode

        def fun(_t, yy, m=m):
            d = np.empty(eng.NY)
            _rhs(m, yy, p, d)
            return d

        t0 = t
        events = []
        for i in range(_n_events(m)):
            def ev(tt, yy, i=i, m=m, t0=t0):
                yy = np.array(yy, dtype=float)
                if m == eng.MODE_STICK:
                    yy[3] = -yy[eng.Y_OMEGA] * p[eng.P_RD] / yy[0]
                _event_values(m, yy, p, g)
                # At the segment start a surface the orbit sits on counts as +0, so that
                # a first step ending on its wrong side is an event (missed switching).
                return max(g[i], 0.0) if tt == t0 else g[i]
            ev.terminal = True
            ev.direction = -1
            events.append(ev)
        sol = solve_ivp(fun, (t, t_end), y, method='DOP853', rtol=rtol, atol=atol,
                        max_step=max_step, events=events, dense_output=True)
        if sol.status == -1:
            raise FilippovError(f'solve_ivp failed at τ = {sol.t[-1]}: {sol.message}')
        if sol.status == 1:
            hits = [(te[0], i) for i, te in enumerate(sol.t_events) if len(te)]
            t_stop, idx = min(hits)
        else:
            t_stop, idx = sol.t[-1], -1
        while k < n and ts_all[k] <= t_stop:
            yy = sol.sol(ts_all[k])
            if m == eng.MODE_STICK:
                yy[3] = -yy[eng.Y_OMEGA] * p[eng.P_RD] / yy[0]
            _write_sample(m, ts_all[k], yy, p, samples[k])
            k += 1
        if idx < 0:
            break
        yev = np.array(sol.sol(t_stop), dtype=float)
        if m == eng.MODE_STICK:
            yev[3] = -yev[eng.Y_OMEGA] * p[eng.P_RD] / yev[0]
        new_mode, kind = _transition(m, idx, yev, p, out)
        if t_stop - seg_start <= 1e-12 * max(1.0, abs(t_stop)):
            zeno += 1
            if zeno > 16:
                raise FilippovError(f'Zeno point at τ = {t_stop}')
        else:
            zeno = 0
        if kind >= 0:
            if new_mode == eng.MODE_FREE:
                ex, ey = out[0], out[1]
            else:
                ex, ey = out[0] * math.cos(out[2]), out[0] * math.sin(out[2])
            ev_rows.append((t_stop, kind, new_mode, ex, ey))
            if len(ev_rows) > max_events:
                raise FilippovError('event budget exhausted')
        mode = int(new_mode)
        y = out.copy()
        t = t_stop
        seg_start = t
    ev = np.array(ev_rows, dtype=float).reshape(-1, eng.NE)
    events_out = Events(ev[:, 0], ev[:, 1].astype(np.int8), ev[:, 2].astype(np.int8),
                        ev[:, 3], ev[:, 4])
    return Trajectory.from_samples(samples[:k], events_out, None)
