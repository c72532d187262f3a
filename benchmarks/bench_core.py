#!/usr/bin/env python3
"""
Speed of the Filippov core, measured side by side in one run.

On (Ω, μ, γ) = (0.4, 0.2, 0.05) over 200 whirl periods at rtol 1e-10: (a) the compiled
event-driven engine against (a0) a plain compiled DOP853 event loop on the same work
(benchmarks/plain_dop853.py, the floor: µs per whirl period, steps, events), (b) a
straightforward event-driven scipy solve_ivp with a Python right-hand side
(rotor_monitor.core.reference), (c) tanh-smoothed friction with stiff solvers (Radau,
LSODA).  Then the Fig. 10 map on one and two workers (speed-up), a 20 × 20 × 5 sweep over
(Ω, μ, γ) on the process pool and on a local 2-worker Dask cluster (points per second),
and the start-up: ``rotor-monitor --help`` against ``python -c 'import numpy'`` in the
same venv, and a fresh process with and without the compiled cache.

Run: ``.venv/bin/python benchmarks/bench_core.py [--quick]``.
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import math
import os
from pathlib import Path
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

sys.path.insert(0, str(REPO / 'benchmarks'))

from plain_dop853 import run_plain  # noqa: E402, I100
from rotor_monitor.core.params import RotorParams  # noqa: E402
from rotor_monitor.core.reference import simulate_reference  # noqa: E402
from rotor_monitor.core.simulate import Simulator  # noqa: E402
from rotor_monitor.core.state import _full, initial_state, param_vector  # noqa: E402
from rotor_monitor.core.sweep import run_sweep  # noqa: E402
from rotor_monitor.core.sweep_backends import _fork_context  # noqa: E402
from rotor_monitor.core.sweep_spec import SweepSpec, warm_engine  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402, I100

P = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
#: The parts of the benchmark; --part picks some (the engine/floor comparison always runs).
PARTS = ('engine', 'reference', 'workers', 'sweep', 'startup')
RTOL, ATOL = 1e-10, 1e-12


def tau_rel_from_samples(tau, phi, theta, stick, n_last=20):
    """Stick fraction over the last n_last relative-angle periods, from samples."""
    psi = np.unwrap(theta) - np.unwrap(phi)
    k = np.floor((psi - psi[0]) / (2 * np.pi))
    edges = np.flatnonzero(np.diff(k) != 0) + 1
    if len(edges) < n_last + 1:
        return math.nan
    sl = slice(edges[-n_last - 1], edges[-1])
    return float(stick[sl].mean())


def run_engine(t_end):
    sim = Simulator(P, rtol=RTOL, atol=ATOL)
    w0, c0 = time.perf_counter(), time.thread_time()
    tr = sim.run_until(t_end)
    cpu, wall = time.thread_time() - c0, time.perf_counter() - w0
    return (cpu, wall), sim.tau_rel_last_period, sim.n_steps, len(tr.events), sim.n_fev


def run_floor(t_end, kernels='plain'):
    st = initial_state(P)
    w0, c0 = time.perf_counter(), time.thread_time()
    c = run_plain((int(st.mode), _full(st.y, P.omega)), param_vector(P), t_end, RTOL, ATOL,
                  kernels=kernels)
    return (time.thread_time() - c0, time.perf_counter() - w0), c


def engine_against_floor(t_end, periods, rounds=15):
    """
    Interleaved rounds of the engine and the plain loop; best and median of each.

    The ratio is taken on the CPU time of this thread (both are single-threaded compiled
    loops): on a shared machine the wall time also counts the time the process waited
    for a core, which differs between rounds by more than the two loops differ.  The
    wall-clock ratio is printed beside it.  The plain loop runs twice a round: with
    scipy's step and error norm as written (the floor, a0) and with the engine's own
    restructured kernels (a1): engine / a1 is the cost of the engine's bookkeeping alone.
    """
    run_engine(10.0)
    run_floor(10.0)
    run_floor(10.0, 'engine')
    te, tf, tk = [], [], []
    for _ in range(rounds):
        e = run_engine(t_end)
        f = run_floor(t_end)
        k = run_floor(t_end, 'engine')
        te.append(e[0])
        tf.append(f[0])
        tk.append(k[0])
    te, tf, tk = np.array(te), np.array(tf), np.array(tk)
    us = 1e6 / periods
    print(f'(a)  compiled engine      {te[:, 0].min() * us:7.1f} µs CPU per whirl period (median '
          f'{np.median(te[:, 0]) * us:.1f}), {e[2]} steps, {e[3]} events, {e[4]} '
          'f-evaluations')
    for label, t, c in (('(a0) plain DOP853 loop', tf, f[1]),
                        ("(a1) a0, engine's kernels", tk, k[1])):
        print(f'{label:<25}{t[:, 0].min() * us:7.1f} µs CPU per whirl period (median '
              f'{np.median(t[:, 0]) * us:.1f}), {c["steps"]} steps, {c["events"]} events, '
              f'{c["fev"]} f-evaluations')
    for k, what in ((0, 'CPU time'), (1, 'wall time')):
        print(f'     engine / plain loop ({what}, {rounds} interleaved rounds): '
              f'{te[:, k].min() / tf[:, k].min():.3f}x best, '
              f'{np.median(te[:, k]) / np.median(tf[:, k]):.3f}x median (target <= 1)')
    print(f"     engine / plain loop on the engine's kernels (CPU time): "
          f'{te[:, 0].min() / tk[:, 0].min():.3f}x best, '
          f'{np.median(te[:, 0]) / np.median(tk[:, 0]):.3f}x median (bookkeeping alone)')
    return te[:, 1].min(), e[1]


def _busy(n):
    """Run a bare CPU-bound loop (no memory traffic): the ceiling of a worker speed-up."""
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def busy_speedup(seconds=2.0, workers=2):
    """Speed-up of the bare loop from one process to ``workers`` on this machine now."""
    t0 = time.perf_counter()
    _busy(200_000)
    n = max(1, int(seconds / workers * 200_000 / (time.perf_counter() - t0)))
    t0 = time.perf_counter()
    for _ in range(workers):
        _busy(n)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    # The same kind of pool as the sweep's (forked, created inside the timing).
    with ProcessPoolExecutor(max_workers=workers, mp_context=_fork_context()) as ex:
        list(ex.map(_busy, [n] * workers))
    return t_one / (time.perf_counter() - t0)


def load_text():
    """Return the load averages (1, 5, 15 min) and the cores, as ``uptime`` shows them."""
    return (f'load average {", ".join(f"{x:.2f}" for x in os.getloadavg())} on '
            f'{len(os.sched_getaffinity(0))} cores')


def worker_speedup(n_om, n_mu):
    """
    Fig. 10 (backward start, γ = 0.05) on one and on two workers: the same points.

    Fair to both: the engine is loaded in this process first (the pool's forked workers
    inherit it, as do the sweep's; one worker runs in this process), both runs chunk the
    grid alike (64 points a task, tens of ms each), and the bare loop's speed-up is
    measured just before and after as the ceiling the shared machine allows now.
    """
    spec = SweepSpec(P, {'omega': tuple(np.linspace(0.025, 1.0, n_om)),
                         'mu': tuple(np.linspace(0.01, 0.4, n_mu))})
    warm_engine()
    print(f'Fig. 10 map {n_om} x {n_mu}: {load_text()} at the start')
    ceil_before = busy_speedup()
    t0 = time.perf_counter()
    one = run_sweep(spec, workers=1)
    t_one = time.perf_counter() - t0
    t0 = time.perf_counter()
    two = run_sweep(spec, workers=2)
    t_two = time.perf_counter() - t0
    ceil_after = busy_speedup()
    same = all(a == b or (a != a and b != b) for ra, rb in zip(one, two)
               for a, b in zip(ra.values(), rb.values()))
    speedup = t_one / t_two
    ceiling = 0.5 * (ceil_before + ceil_after)
    print(f'  one worker {t_one:.2f} s, two workers {t_two:.2f} s: speed-up {speedup:.2f}x '
          f'(target >= 1.8x); rows {"identical" if same else "DIFFER"}')
    print(f'  bare CPU loop on 2 processes: {ceil_before:.2f}x before, {ceil_after:.2f}x '
          f'after; engine speed-up / ceiling = {speedup / ceiling:.2f}; {load_text()} '
          'at the end')


def help_against_numpy(rounds=5):
    """Wall time of `rotor-monitor --help` and `python -c 'import numpy'`, interleaved."""
    exe = Path(sys.executable).with_name('rotor-monitor')
    cmd = [str(exe)] if exe.exists() else [sys.executable, '-m', 'rotor_monitor.core.cli']
    th, tn = [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        subprocess.run(cmd + ['--help'], capture_output=True, check=True)
        th.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, '-c', 'import numpy'], capture_output=True, check=True)
        tn.append(time.perf_counter() - t0)
    ratio = np.median(th) / np.median(tn)
    print(f'start-up: rotor-monitor --help {np.median(th):.3f} s, python -c "import numpy" '
          f'{np.median(tn):.3f} s (medians of {rounds}); ratio {ratio:.2f}x (target <= 1.5x)')


def sweep_rates(n_om, n_mu, n_g, workers=2):
    """Points per second of one sweep on the process pool and on a local Dask cluster."""
    spec = SweepSpec(P, {'omega': tuple(np.linspace(0.05, 1.0, n_om)),
                         'mu': tuple(np.linspace(0.05, 0.4, n_mu)),
                         'gamma': tuple(np.linspace(0.0, 0.12, n_g))})
    t0 = time.perf_counter()
    pool = run_sweep(spec, workers=workers)
    t_pool = time.perf_counter() - t0
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        client.submit(sum, [1]).result()  # the cluster is up
        t0 = time.perf_counter()
        dask = run_sweep(spec, client=client)
        t_dask = time.perf_counter() - t0
    same = all(a == b or (a != a and b != b) for ra, rb in zip(pool, dask)
               for a, b in zip(ra.values(), rb.values()))
    n = len(spec)
    print(f'sweep {n_om} x {n_mu} x {n_g} over (Ω, μ, γ) = {n} points, {workers} workers: '
          f'process pool {n / t_pool:.1f} points/s ({t_pool:.1f} s), local Dask cluster '
          f'{n / t_dask:.1f} points/s ({t_dask:.1f} s, engine warm-up included); rows '
          f'{"identical" if same else "DIFFER"}')


def run_reference(t_end):
    t0 = time.perf_counter()
    tr = simulate_reference(P, t_end, 0.005, rtol=RTOL, atol=ATOL)
    el = time.perf_counter() - t0
    return el, tau_rel_from_samples(tr.tau, tr.phi, tr.theta, tr.mode == 3)


def tanh_rhs(eps):
    p = P
    om_rd = p.omega * p.rd
    force = p.forcing

    def f(t, s):
        x, y, u, v = s
        r = math.hypot(x, y)
        ax = force * math.cos(p.omega * t) - 2 * p.zeta * u - p.beta * x - p.gamma * y
        ay = force * math.sin(p.omega * t) - 2 * p.zeta * v - p.beta * y + p.gamma * x
        if r > p.r0:
            vrel = om_rd + (x * v - y * u) / r
            n = (r - p.r0) / r
            fr = p.mu * math.tanh(vrel / eps)
            # normal force −n z, friction −i μ n tanh(V/ε) z
            ax += -n * x + fr * n * y
            ay += -n * y - fr * n * x
        return [u, v, ax, ay]
    return f


def run_tanh(method, t_end, eps, rtol):
    r = float(np.asarray(__import__('rotor_monitor.core.analytic', fromlist=['x'])
                         .rolling_radius(P.omega, P.beta, P.r0, P.rd)))
    dphi = -P.omega * P.rd / r
    s0 = [r, 0.0, 0.0, r * dphi]
    dt = 0.005
    t_eval = np.arange(0, t_end, dt)
    t0 = time.perf_counter()
    sol = solve_ivp(tanh_rhs(eps), (0, t_end), s0, method=method, rtol=rtol, atol=rtol * 1e-2,
                    t_eval=t_eval)
    el = time.perf_counter() - t0
    x, y, u, v = sol.y
    rr = np.hypot(x, y)
    phi = np.arctan2(y, x)
    vrel = P.omega * P.rd + (x * v - y * u) / rr
    # A smoothed model has no exact stick; count |V_rel| below the creep speed scale.
    stick = np.abs(vrel) < 3 * eps
    return el, tau_rel_from_samples(sol.t, phi, P.omega * sol.t, stick), sol.status


def startup_seconds(cache_dir):
    code = ('import time; t=time.perf_counter(); '
            'from rotor_monitor.core.simulate import Simulator; '
            'from rotor_monitor.core.params import RotorParams; '
            'Simulator(RotorParams()).advance(10, 0.1); print(time.perf_counter()-t)')
    env = dict(os.environ, PYTHONPATH=str(REPO))
    if cache_dir:
        env['NUMBA_CACHE_DIR'] = cache_dir
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, check=True, cwd=REPO)
    return float(out.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='skip the slow tanh/Radau runs')
    ap.add_argument('--part', action='append', choices=PARTS,
                    help='run only this part (repeatable; default: all)')
    a = ap.parse_args()
    parts = a.part or PARTS
    print(load_text())
    whirl = 0.9594  # mean |φ'| at this point (rotor-monitor classify)
    t_end = 200 * 2 * math.pi / whirl
    print(f'(Ω, μ, γ) = (0.4, 0.2, 0.05), 200 whirl periods = {t_end:.0f} τ, rtol {RTOL:g}')
    ta, tau_a = engine_against_floor(t_end, 200)
    if 'reference' in parts:
        tb, tau_b = run_reference(t_end)
        print(f'(b) solve_ivp reference  {tb * 1e3:9.2f} ms  τ_rel = {tau_b:.6f}  '
              f'ratio (b)/(a) = {tb / ta:7.1f}x (wall time; target >= 100x)')
    if not a.quick and 'reference' in parts:
        for method in ('LSODA', 'Radau'):
            for eps in (1e-2, 1e-3):
                tc, tau_c, status = run_tanh(method, t_end, eps, 1e-8)
                ok = 'within 0.01' if abs(tau_c - tau_a) <= 0.01 else 'OFF by > 0.01'
                print(f'(c) tanh ε={eps:g} {method:5s}   {tc * 1e3:9.0f} ms  τ_rel = '
                      f'{tau_c:.6f} ({ok}, rtol 1e-8, status {status})  ratio (c)/(a) = '
                      f'{tc / ta:8.0f}x')
    if 'workers' in parts:
        worker_speedup(*((30, 10) if a.quick else (60, 20)))
    if 'sweep' in parts:
        sweep_rates(*((10, 10, 5) if a.quick else (20, 20, 5)))
    if 'startup' not in parts:
        return
    help_against_numpy()
    warm = startup_seconds(None)
    with tempfile.TemporaryDirectory() as d:
        cold = startup_seconds(d)
        cached = startup_seconds(d)
    print(f'start-up of a fresh process: cold compile {cold:.2f} s, cached {cached:.2f} s '
          f'(project cache {warm:.2f} s); ratio {cold / cached:.1f}x')


if __name__ == '__main__':
    main()
