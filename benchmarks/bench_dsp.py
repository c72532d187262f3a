#!/usr/bin/env python3
"""
Per-window cost of the rotor_monitor.dsp pipeline against the bare complex FFT.

For each window length (1024 and 4096 by default) the whole per-window analysis
(probes → orbit, full spectrum, 1X ellipse, kinematics, folded sticking, regime,
analytic check, detection limit) runs on the same windows as a bare complex FFT of the
window's orbit (scipy's pocketfft of x + i y, the floor any full-spectrum monitor pays),
interleaved window by window so that the load of a shared machine hits both alike.
Printed: median time per window of both, their ratio (target of issue 11: at most 5x),
the split of the analysis over its stages, and the real-time factor (signal time per
window hop over processing time).

Run from the repository root:  .venv/bin/python benchmarks/bench_dsp.py [--windows N]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import List, Optional

import numpy as np

from rotor_monitor.core.params import RotorParams
from rotor_monitor.dsp import AnalyzerConfig, WindowAnalyzer, WindowSpec
from rotor_monitor.dsp.orbit import _ellipse
from rotor_monitor.dsp.orbit_front import _orbit_front
from rotor_monitor.dsp.regime import analytic_check, classify
from rotor_monitor.dsp.synthetic import rubbing_orbit
from scipy import fft as scipy_fft

FS = 10000.0


def make_record(n_win: int, n_windows: int, seed: int = 0):
    """Make a stick–slip record (synthetic, known V_rel) with 1 µm probe noise; cut windows."""
    hop = n_win // 2
    n = n_win + hop * (n_windows - 1)

    def g(psi):
        q = np.mod(psi, 2 * np.pi)
        return np.where(q < np.pi, 0.5 * q ** 2 * (np.pi - q) / 4.13, 0.0)

    orb = rubbing_orbit(n, FS, 0.4, 8.5, g)
    rng = np.random.default_rng(seed)
    cfg = AnalyzerConfig(sample_rate_hz=FS, window=WindowSpec(n_win, 0.5, 'hann'),
                         machine=RotorParams(mu=0.2, gamma=0.05))
    px, py = cfg.probes.to_probes(orb.x_m, orb.y_m)
    px = px + rng.normal(0, 1e-6, n)
    py = py + rng.normal(0, 1e-6, n)
    wins = [(orb.t[s:s + n_win], px[s:s + n_win], py[s:s + n_win], orb.phase[s:s + n_win])
            for s in range(0, n - n_win + 1, hop)]
    return cfg, wins


def stage_times(an: WindowAnalyzer, win) -> List[float]:
    """
    Time the stages of one window separately (the analyzer's own internal calls).

    Returns [probes → orbit (with the 1X fit's sums, taken in the same pass) +
    kinematics + sticking, spectrum, 1X basis (cos θ, sin θ) + ellipse, regime +
    check] [s].
    """
    t, px, py, ph = win
    e = an.config.scale.eccentricity_m
    c0 = time.perf_counter()
    th32 = ph.astype(np.float32)
    cos, sin = np.cos(th32), np.sin(th32)
    c1 = time.perf_counter()
    x, y, xy, zw, ok, af, ab, off = _orbit_front(px, py, an._inv, 1.0 / e,
                                                 an.spectrum._fft_weights, cos, sin,
                                                 an._weights)
    kin = an.kinematics._estimate_nd(xy, ph)
    c2 = time.perf_counter()
    an.spectrum._compute_weighted(zw)
    c3 = time.perf_counter()
    _ellipse(ok, af, ab, off)
    c4 = time.perf_counter()
    reg = classify(kin)
    analytic_check(an.config.machine, kin.omega_mean, reg.regime)
    c5 = time.perf_counter()
    return [c2 - c1, c3 - c2, (c1 - c0) + (c4 - c3), c5 - c4]


def bare_fft(z: np.ndarray) -> np.ndarray:
    """
    Return the reference transform: scipy.fft.fft of z, in place.

    The public function, as a monitor would call it (the analyzer itself calls the
    pocketfft transform behind it directly, :mod:`rotor_monitor.dsp._fft`).
    """
    return scipy_fft.fft(z, overwrite_x=True)


def run_length(n_win: int, n_windows: int, repeat: int) -> float:
    """Benchmark one window length; print its figures and return the cost ratio."""
    cfg, wins = make_record(n_win, n_windows)
    an = WindowAnalyzer(cfg)
    for w in wins[:5]:  # warm-up (JIT caches, first-call allocations)
        an.analyze(*w)
        bare_fft(w[1] + 1j * w[2])
    t_an, t_fft, stages = [], [], []
    methods = set()
    for _ in range(repeat):
        for w in wins:
            c0 = time.perf_counter()
            bare_fft(w[1] + 1j * w[2])
            c1 = time.perf_counter()
            res = an.analyze(*w)
            c2 = time.perf_counter()
            t_fft.append(c1 - c0)
            t_an.append(c2 - c1)
            methods.add(res.kinematics.stick_method)
            stages.append(stage_times(an, w))
    ta, tf = np.array(t_an) * 1e3, np.array(t_fft) * 1e3
    st = np.median(np.array(stages), axis=0) * 1e3
    ratio = float(np.median(ta) / np.median(tf))
    hop_s = cfg.window.hop / cfg.sample_rate_hz
    print(f'{n_win:6d} samples, {len(ta)} windows ({", ".join(sorted(methods))} sticking): '
          f'analysis {np.median(ta):.3f} ms (p90 {np.percentile(ta, 90):.3f}), bare FFT '
          f'{np.median(tf):.4f} ms -> {ratio:.1f}x the FFT; per-window ratio median '
          f'{np.median(ta / tf):.1f}x')
    print(f'        stages (median ms): orbit (+1X sums)+kinematics+sticking {st[0]:.3f}, '
          f'spectrum {st[1]:.3f}, 1X basis+ellipse {st[2]:.3f}, regime+check {st[3]:.3f}; '
          f'real time '
          f'{hop_s / (np.median(ta) * 1e-3):.0f}x at 50 % overlap')
    return ratio


def main(argv: Optional[List[str]] = None) -> int:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--windows', type=int, default=200, help='distinct windows per length')
    ap.add_argument('--repeat', type=int, default=2, help='passes over the windows')
    ap.add_argument('--lengths', default='1024,4096', help='window lengths, comma-separated')
    args = ap.parse_args(argv)
    ratios = {}
    for n in (int(v) for v in args.lengths.split(',')):
        ratios[n] = run_length(n, args.windows, args.repeat)
    for n, r in ratios.items():
        print(f'  {"PASS" if r <= 5.0 else "MISS"}  {n}: {r:.1f}x the bare FFT (target <= 5x)')
    return 0 if all(math.isfinite(r) for r in ratios.values()) else 1


if __name__ == '__main__':
    sys.exit(main())
