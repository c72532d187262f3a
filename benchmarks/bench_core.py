#!/usr/bin/env python3
"""
Speed of the Filippov core, measured side by side in one run.

(a) the compiled event-driven engine, (b) a straightforward event-driven scipy solve_ivp
with a Python right-hand side (rotor_monitor.core.reference), (c) tanh-smoothed friction
with stiff solvers (Radau, LSODA), on (Ω, μ, γ) = (0.4, 0.2, 0.05) over 200 whirl periods
at rtol 1e-10; then the Fig. 10 map (60 × 40, documented steady-state criterion) on one and
on all cores, and the start-up of a fresh process with and without the compiled cache.

Run: ``.venv/bin/python benchmarks/bench_core.py [--quick]``.
"""

import argparse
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

from rotor_monitor.core.params import RotorParams  # noqa: E402
from rotor_monitor.core.reference import simulate_reference  # noqa: E402
from rotor_monitor.core.simulate import Simulator  # noqa: E402
from rotor_monitor.core.sweep import grid, run_points  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402, I100

P = RotorParams(omega=0.4, mu=0.2, gamma=0.05)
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
    t0 = time.perf_counter()
    sim.run_until(t_end)
    el = time.perf_counter() - t0
    return el, sim.tau_rel_last_period, sim.n_steps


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
    a = ap.parse_args()
    whirl = 0.9594  # mean |φ'| at this point (rotor-monitor classify)
    t_end = 200 * 2 * math.pi / whirl
    print(f'(Ω, μ, γ) = (0.4, 0.2, 0.05), 200 whirl periods = {t_end:.0f} τ, rtol {RTOL:g}')
    run_engine(10.0)  # compile or load the cache outside the timing
    ta, tau_a, steps = min(run_engine(t_end) for _ in range(5))
    tb, tau_b = run_reference(t_end)
    print(f'(a) compiled engine      {ta * 1e3:9.2f} ms  τ_rel = {tau_a:.6f}  '
          f'({steps} steps)')
    print(f'(b) solve_ivp reference  {tb * 1e3:9.2f} ms  τ_rel = {tau_b:.6f}  '
          f'ratio (b)/(a) = {tb / ta:7.1f}x  (target >= 100x)')
    if not a.quick:
        for method in ('LSODA', 'Radau'):
            for eps in (1e-2, 1e-3):
                tc, tau_c, status = run_tanh(method, t_end, eps, 1e-8)
                ok = 'within 0.01' if abs(tau_c - tau_a) <= 0.01 else 'OFF by > 0.01'
                print(f'(c) tanh ε={eps:g} {method:5s}   {tc * 1e3:9.0f} ms  τ_rel = '
                      f'{tau_c:.6f} ({ok}, rtol 1e-8, status {status})  ratio (c)/(a) = '
                      f'{tc / ta:8.0f}x')
    omegas = np.linspace(0.025, 1.0, 60)
    mus = np.linspace(0.01, 0.4, 40)
    ncpu = len(os.sched_getaffinity(0))
    t0 = time.perf_counter()
    grid(P, omegas, mus, workers=ncpu)
    t_all = time.perf_counter() - t0
    t0 = time.perf_counter()
    run_points([P.replace(omega=float(o), mu=float(m)) for m in mus[::4] for o in omegas],
               workers=1)
    t_one = (time.perf_counter() - t0) * 4
    print(f'Fig. 10 map 60 x 40: {t_all:.2f} s wall on {ncpu} cores (target <= 30 s, aim 15 s);'
          f' one core (1/4 of the rows, scaled) {t_one:.2f} s; parallel speed-up '
          f'{t_one / t_all:.2f}x')
    warm = startup_seconds(None)
    with tempfile.TemporaryDirectory() as d:
        cold = startup_seconds(d)
        cached = startup_seconds(d)
    print(f'start-up of a fresh process: cold compile {cold:.2f} s, cached {cached:.2f} s '
          f'(project cache {warm:.2f} s); ratio {cold / cached:.1f}x')


if __name__ == '__main__':
    main()
