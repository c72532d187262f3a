#!/usr/bin/env python3
"""
How detectable are the zoo's near-rolling slips at all? An upper bound from the exact truth.

For the stick–slip cases next to the rolling boundary (τ_rel 0.86 and 0.955, whose
windows the detector reads as "pure rolling; slips below L cannot be excluded") and,
for comparison, a clear stick–slip case and the two pure-rolling cases, every machine of
benchmarks/bench_detector_accuracy.py is simulated with the core's exact Filippov
integrator and one window is taken.  From the truth:

* ``peak`` and ``mean``: the largest and the mean V_rel of the window over Ω Rd;
* ``R(ψ) p-p``: the peak-to-peak modulation of the true radius over the relative angle
  ψ = θ − φ (32 bins) over the mean radius.  Pure rolling with unbalance is *not* a
  constant-radius orbit: the unbalance turns at ψ' relative to the contact point and
  modulates the normal force, so R (and φ' = −Ω Rd / R) vary with ψ by about as much
  in pure rolling as in the near-rolling stick–slip; a modulation at the ψ period is
  no sign of slip;
* the SNR of an **oracle matched filter**: a slip moves the whirl angle away from the
  rolling constraint φ' = −Ω Rd / R by δφ(τ) = ∫ V_rel / R dτ (a staircase, one step per
  ψ turn).  Knowing that signal exactly, with the exact R, the best test against the
  probes' white noise (angle noise σ / R per sample) has SNR = |P⊥ δφ| / σ_φ, P⊥ the
  projection off the nuisance terms.  Three variants: nuisance = an angle offset only
  (probe gains and r_d known to better than 1e-5: not a real machine), offset + trend
  (r_d / gain unknown at that level), offset + trend + gain (the rolling angle's own
  shape scaled by an unknown probe gain: what a real machine allows);
* ``mean-slip``: the mean V_rel against the noise of the window-mean radius (the
  calibrated test of "is the mean V_rel zero").

An SNR below about 3 means no estimator, however clever, tells the window from pure
rolling in that window's noise; the oracle knows the slip's shape and the exact radius,
so a real detector does worse.

Run from the repository root:  .venv/bin/python benchmarks/bench_slip_detectability.py
[--cache DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import List, Optional

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import bench_detector_accuracy as zoo  # noqa: E402, I100  (the zoo: machines, cases)
from rotor_monitor.core.modes import Mode  # noqa: E402

CASES = ['stick-slip Ω=.3', 'stick-slip μ=.3 Ω=.395', 'stick-slip fig 7', 'rolling fig 3',
         'rolling Ω=0.15']


def cumulative(f: np.ndarray, h: float) -> np.ndarray:
    """Return the trapezoidal running integral of f sampled at spacing h (starts at 0)."""
    return np.concatenate(([0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * h)))


def matched_snr(signal: np.ndarray, noise: np.ndarray, nuisance: List[np.ndarray]
                ) -> float:
    """Return |P⊥ s| / σ of a known signal s after a weighted fit of the nuisance columns."""
    w = 1.0 / noise
    a = np.column_stack(nuisance) * w[:, None]
    coef, *_ = np.linalg.lstsq(a, signal * w, rcond=None)
    return float(np.linalg.norm(signal * w - a @ coef))


def main(argv: Optional[List[str]] = None) -> int:
    """Print the detectability table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--cache', default=None, help='directory of cached simulations')
    args = ap.parse_args(argv)
    if args.cache:
        os.makedirs(args.cache, exist_ok=True)
    cases = {c.name: c for c in zoo.CASES}
    print('| machine | case | τ_rel | peak V/ΩRd | mean V/ΩRd | R(ψ) p-p | SNR offset+trend+gain '
          '| SNR offset+trend | SNR offset only | SNR mean-slip |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    for m in zoo.MACHINES:
        h = m.scale.omega2 / m.fs_hz
        n = m.window
        for name in CASES:
            case = cases[name]
            tr = zoo.simulate(m, case, n + (n // 2) * 5, args.cache)
            x, y, v = tr['x'][:n], tr['y'][:n], tr['vrel'][:n]
            r = np.hypot(x, y)
            roll = case.params.omega * case.params.rd
            sigma = m.noise_frac * case.params.r0  # probe noise, nondimensional
            s_phi = sigma / r
            delta_phi = cumulative(v / r, h)
            one, ramp, gain = np.ones(n), np.arange(n, dtype=float), cumulative(1.0 / r, h)
            snr = [matched_snr(delta_phi, s_phi, cols)
                   for cols in ([one, ramp, gain], [one, ramp], [one])]
            snr_mean = abs(v.mean()) / (roll * sigma / np.sqrt(n) / r.mean())
            psi = np.unwrap(tr['theta'][:n] - np.arctan2(y, x))
            b = ((psi - psi.min()) % (2 * np.pi) / (2 * np.pi) * 32).astype(int)
            prof = np.array([r[b == j].mean() for j in range(32) if np.any(b == j)])
            print(f'| {m.name} | {name} | {np.mean(tr["mode"][:n] == Mode.STICK):.3f} | '
                  f'{np.abs(v).max() / roll:.2e} | {v.mean() / roll:+.2e} | '
                  f'{(prof.max() - prof.min()) / r.mean():.3f} | {snr[0]:.2f} | '
                  f'{snr[1]:.2f} | {snr[2]:.2f} | {snr_mean:.2f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
