"""
A plain compiled DOP853 event loop of the rotor/stator Filippov system: the speed floor.

The least an exact event-driven integrator must do: DOP853 steps with scipy's error
control (scipy's ``rk_step`` and error norm compiled as written, on the engine's tableau
and right-hand sides), the event functions at every step end, a root on the dense output
where one changed sign, and the engine's switching rule.  No samples, no period or
section statistics, no grazing checks inside a step.  ``benchmarks/bench_core.py`` runs
it beside the engine on the same work, and once more with the engine's own step kernels
(``kernels='engine'``): that pair isolates the engine's bookkeeping.
"""

import math

import numba as nb
import numpy as np

from rotor_monitor.core import engine as eng

G_FLOOR = eng.G_FLOOR
A, B, E3, E5 = eng.A, eng.B, eng.E3, eng.E5


@eng._jit
def rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new):
    """One DOP853 step as scipy's ``rk_step`` writes it: fills K[0..12], y_new, f_new."""
    n = y.shape[0]
    for i in range(n):
        K[0, i] = f[i]
    for s in range(1, eng.N_STAGES):
        for i in range(n):
            acc = 0.0
            for j in range(s):
                acc += K[j, i] * A[s, j]
            ytmp[i] = y[i] + acc * h
        eng.rhs(mode, ytmp, p, K[s])
    for i in range(n):
        acc = 0.0
        for j in range(eng.N_STAGES):
            acc += K[j, i] * B[j]
        y_new[i] = y[i] + h * acc
    eng.rhs(mode, y_new, p, f_new)
    for i in range(n):
        K[eng.N_STAGES, i] = f_new[i]


@eng._jit
def error_norm(mode, K, h, y, y_new, rtol, atol):
    """Return scipy's DOP853 error norm as written (∫R dτ in free flight as the engine)."""
    n = y.shape[0]
    e5 = 0.0
    e3 = 0.0
    for i in range(n):
        if i == 5 and mode == eng.MODE_FREE:
            sc = atol + abs(y_new[i] - y[i]) * rtol
        else:
            sc = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        a5 = 0.0
        a3 = 0.0
        for j in range(eng.N_STAGES + 1):
            a5 += K[j, i] * E5[j]
            a3 += K[j, i] * E3[j]
        a5 /= sc
        a3 /= sc
        e5 += a5 * a5
        e3 += a3 * a3
    if e5 == 0.0 and e3 == 0.0:
        return 0.0
    return abs(h) * e5 / math.sqrt((e5 + 0.01 * e3) * n)


@nb.njit(cache=True, inline='always')
def _step(engine_kernels, mode, y, f, h, p, K, ytmp, y_new, f_new, rtol, atol):
    """One step and its error norm, by the plain kernels or by the engine's."""
    if engine_kernels:
        eng._rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new)
        return eng._error_norm(mode, K, h, y, y_new, rtol, atol)
    rk_step(mode, y, f, h, p, K, ytmp, y_new, f_new)
    return error_norm(mode, K, h, y, y_new, rtol, atol)


@nb.njit(cache=True)
def plain_run(mode, y, t, t_end, p, rtol, atol, h_abs, max_step, work, counters,
              engine_kernels=False):
    """Integrate (mode, y) from t to t_end; counters: steps, rejected, events, f-evals."""
    K = work[0:eng.N_STAGES_EXT]
    F = work[eng.N_STAGES_EXT:eng.N_STAGES_EXT + eng.N_DENSE]
    base = eng.N_STAGES_EXT + eng.N_DENSE
    f, y_new, f_new, ytmp = work[base], work[base + 1], work[base + 2], work[base + 3]
    g_old, g_new, gtmp, ystop = work[base + 4], work[base + 5], work[base + 6], work[base + 7]
    eng.rhs(mode, y, p, f)
    counters[3] += 1
    while t < t_end:
        ne = eng.n_events(mode)
        eng.event_values(mode, y, p, g_old)
        h_abs = min(h_abs, max_step)
        while True:
            h = min(h_abs, t_end - t)
            err = _step(engine_kernels, mode, y, f, h, p, K, ytmp, y_new, f_new, rtol, atol)
            counters[3] += eng.N_STAGES
            if err < 1.0:
                factor = eng.MAX_FACTOR if err == 0.0 else min(
                    eng.MAX_FACTOR, eng.SAFETY * err ** eng.ERROR_EXPONENT)
                h_next = h * factor
                break
            h_abs = h * max(eng.MIN_FACTOR, eng.SAFETY * err ** eng.ERROR_EXPONENT)
            counters[1] += 1
        counters[0] += 1
        if mode == eng.MODE_STICK:
            y_new[3] = -y_new[eng.Y_OMEGA] * p[eng.P_RD] / y_new[0]
        eng.event_values(mode, y_new, p, g_new)
        first = -1
        t_ev = t + h
        dense = False
        for i in range(ne):
            if g_new[i] > 0.0:
                continue
            if g_old[i] <= G_FLOOR:  # started on the surface and ended past it
                tr_i = t
            else:
                if not dense:
                    eng._dense_prepare(mode, t, y, h, y_new, f_new, p, K, ytmp, F)
                    counters[3] += eng.N_STAGES_EXT - eng.N_STAGES - 1
                    dense = True
                tr_i = eng._find_root(i, mode, t, t + h, g_old[i], g_new[i], t, h, y, F, p,
                                      ytmp, gtmp)
            if first < 0 or tr_i < t_ev:
                first, t_ev = i, tr_i
        if first < 0:
            for i in range(eng.NY):
                y[i] = y_new[i]
                f[i] = f_new[i]
            t += h
            h_abs = h_next
            continue
        if t_ev == t:
            for i in range(eng.NY):
                ystop[i] = y[i]
        else:
            eng._dense_eval(t_ev, t, h, y, F, ystop)
            if mode == eng.MODE_STICK:
                ystop[3] = -ystop[eng.Y_OMEGA] * p[eng.P_RD] / ystop[0]
        mode, kind = eng._transition(mode, first, ystop, p, y)
        if kind >= 0:
            counters[2] += 1
        t = t_ev
        eng.rhs(mode, y, p, f)
        counters[3] += 1
        h_abs = max(min(h_next, h_abs), 1e-6)
    return mode


def run_plain(sim_state, params_vector, t_end, rtol, atol, max_step=0.5, kernels='plain'):
    """
    Run the plain loop from a Simulator's (mode, y) to t_end; returns the counters.

    ``kernels`` is 'plain' (scipy's step and error norm as written) or 'engine' (the
    engine's restructured ones, bit-identical results).
    """
    mode, y = sim_state
    work = np.zeros((40, eng.NY))
    counters = np.zeros(4)
    plain_run(int(mode), np.array(y, dtype=float), 0.0, float(t_end), params_vector,
              rtol, atol, 0.01, max_step, work, counters, kernels == 'engine')
    return {'steps': int(counters[0]), 'rejected': int(counters[1]),
            'events': int(counters[2]), 'fev': int(counters[3])}


if __name__ == '__main__':  # pragma: no cover
    import time

    from rotor_monitor.core.params import RotorParams
    from rotor_monitor.core.state import _full, initial_state, param_vector

    p = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
    st = initial_state(p)
    t_end = 200 * 2 * math.pi / 0.9594
    args = ((int(st.mode), _full(st.y, p.omega)), param_vector(p), t_end, 1e-10, 1e-12)
    run_plain(*args)
    t0 = time.perf_counter()
    c = run_plain(*args)
    print(c, f'{(time.perf_counter() - t0) / 200 * 1e6:.1f} µs per whirl period')
