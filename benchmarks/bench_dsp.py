#!/usr/bin/env python3
"""
Per-window cost of the rotor_monitor.dsp pipeline against a naive version.

Both versions run the whole per-window analysis of 4096 samples (probes → orbit, full
spectrum, 1X ellipse, kinematics, folded sticking, regime, analytic check) on the same
windows, interleaved window by window so that the load of a shared machine hits both
alike.  The fast version is :class:`rotor_monitor.dsp.WindowAnalyzer` (window function and
Savitzky–Golay operators built once); the naive one builds the window with
scipy.signal.get_window and calls scipy.signal.savgol_filter afresh on every window.
Printed: median and 90th percentile per window, the ratio naive / fast, the split of the
fast time over the stages, and the real-time factor (signal time per window hop over
processing time).  Target (issue 4): at most 0.5 ms median per window.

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
from rotor_monitor.dsp.orbit import _demodulate, radius_stats
from rotor_monitor.dsp.regime import analytic_check, classify
from rotor_monitor.dsp.synthetic import rubbing_orbit

# scipy.signal is imported where used: at module level the ament (alphabetical) and the
# google (application last) import orders would disagree about its place.

FS = 10000.0
N = 4096


class NaiveSavitzkyGolay:
    """Same interface as SavitzkyGolay, but savgol_filter is called on every use."""

    def __init__(self, window_length: int, polyorder: int, delta: float) -> None:
        from scipy import signal
        self.window_length, self.polyorder, self.delta = window_length, polyorder, delta
        self.derivative_gain = float(np.linalg.norm(signal.savgol_coeffs(
            window_length, polyorder, deriv=1, delta=delta)))

    def apply(self, a: np.ndarray, deriv: int = 0) -> np.ndarray:
        """Filter along the last axis with scipy.signal.savgol_filter (mode 'interp')."""
        from scipy import signal
        return signal.savgol_filter(a, self.window_length, self.polyorder, deriv=deriv,
                                    delta=self.delta, mode='interp', axis=-1)


class NaiveWindowAnalyzer(WindowAnalyzer):
    """WindowAnalyzer that rebuilds its window and calls savgol_filter for every window."""

    def __init__(self, config: AnalyzerConfig) -> None:
        super().__init__(config)
        sg = self.kinematics.sg
        self.kinematics.sg = NaiveSavitzkyGolay(sg.window_length, sg.polyorder, sg.delta)

    def analyze(self, t, probe_x, probe_y, phase):  # noqa: D102 - same as the base class
        from scipy import signal
        w = signal.get_window(self.config.window.window, self.length, fftbins=True)
        self.spectrum._scaled_window = w / w.sum()
        self._weights = w
        return super().analyze(t, probe_x, probe_y, phase)


def make_record(n_windows: int, seed: int = 0):
    """Make a stick–slip record (synthetic, known V_rel) with 1 µm probe noise; cut windows."""
    hop = N // 2
    n = N + hop * (n_windows - 1)

    def g(psi):
        q = np.mod(psi, 2 * np.pi)
        return np.where(q < np.pi, 0.5 * q ** 2 * (np.pi - q) / 4.13, 0.0)

    orb = rubbing_orbit(n, FS, 0.4, 8.5, g)
    rng = np.random.default_rng(seed)
    cfg = AnalyzerConfig(sample_rate_hz=FS, window=WindowSpec(N, 0.5, 'hann'),
                         machine=RotorParams(mu=0.2, gamma=0.05))
    px, py = cfg.probes.to_probes(orb.x_m, orb.y_m)
    px = px + rng.normal(0, 1e-6, n)
    py = py + rng.normal(0, 1e-6, n)
    wins = [(orb.t[s:s + N], px[s:s + N], py[s:s + N], orb.phase[s:s + N])
            for s in range(0, n - N + 1, hop)]
    return cfg, wins


def stage_times(an: WindowAnalyzer, win) -> List[float]:
    """
    Time the stages of one window separately.

    Returns [probes + kinematics, spectrum, 1X + orbit, regime + check] in seconds.
    """
    t, px, py, ph = win
    m = an._inv
    c0 = time.perf_counter()
    x = m[0, 0] * px + m[0, 1] * py
    y = m[1, 0] * px + m[1, 1] * py
    kin = an.kinematics._estimate(x, y, ph)
    c1 = time.perf_counter()
    an.spectrum._compute(x + 1j * y)
    c2 = time.perf_counter()
    th32 = ph.astype(np.float32)
    _demodulate(x, y, np.cos(th32).astype(float), np.sin(th32).astype(float), an._weights)
    radius_stats(kin.r * 2e-4, 1e-3)
    c3 = time.perf_counter()
    reg = classify(kin)
    analytic_check(an.config.machine, kin.omega_mean, reg.regime)
    c4 = time.perf_counter()
    return [c1 - c0, c2 - c1, c3 - c2, c4 - c3]


def main(argv: Optional[List[str]] = None) -> int:
    """Run the benchmark and print the figures."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--windows', type=int, default=200, help='distinct windows')
    ap.add_argument('--repeat', type=int, default=2, help='passes over the windows')
    args = ap.parse_args(argv)
    cfg, wins = make_record(args.windows)
    fast = WindowAnalyzer(cfg)
    naive = NaiveWindowAnalyzer(cfg)
    for w in wins[:5]:  # warm-up (first-call allocations, caches)
        fast.analyze(*w)
        naive.analyze(*w)
    t_fast, t_naive, stages = [], [], []
    agree = 0
    for _ in range(args.repeat):
        for w in wins:
            c0 = time.perf_counter()
            a = fast.analyze(*w)
            c1 = time.perf_counter()
            b = naive.analyze(*w)
            c2 = time.perf_counter()
            t_fast.append(c1 - c0)
            t_naive.append(c2 - c1)
            agree += a.regime.regime == b.regime.regime and math.isclose(
                a.kinematics.stick_fraction, b.kinematics.stick_fraction, abs_tol=1e-9)
            stages.append(stage_times(fast, w))
    tf, tn = np.array(t_fast) * 1e3, np.array(t_naive) * 1e3
    st = np.median(np.array(stages), axis=0) * 1e3
    hop_s = cfg.window.hop / cfg.sample_rate_hz
    print(f'per-window analysis of {N} samples at {FS:g} Hz, {len(tf)} windows '
          f'(interleaved fast / naive)')
    print(f'{"":28s} {"median ms":>10s} {"p90 ms":>8s}')
    print(f'{"fast (precomputed)":28s} {np.median(tf):10.3f} {np.percentile(tf, 90):8.3f}')
    print(f'{"naive (savgol_filter each)":28s} {np.median(tn):10.3f} '
          f'{np.percentile(tn, 90):8.3f}')
    print(f'ratio naive / fast (median): {np.median(tn) / np.median(tf):.2f}x   '
          f'(per-window ratio, median: {np.median(tn / tf):.2f}x)')
    print(f'fast stages (median ms): kinematics+sticking {st[0]:.3f}, spectrum {st[1]:.3f}, '
          f'1X+orbit {st[2]:.3f}, regime+check {st[3]:.3f}')
    print(f'real-time factor at {cfg.window.overlap:.0%} overlap: '
          f'{hop_s / (np.median(tf) * 1e-3):.0f}x (hop {hop_s * 1e3:.1f} ms of signal per '
          f'window)')
    print(f'results identical in {agree}/{len(tf)} windows; target 0.5 ms median: '
          f'{"PASS" if np.median(tf) <= 0.5 else "MISS"} ({np.median(tf):.3f} ms on this '
          f'machine, shared)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
