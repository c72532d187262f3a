#!/usr/bin/env python3
"""
Score the per-window estimates of rotor_monitor.dsp against the simulator's exact truth.

Cases: the six figure cases of MODEL.md (γ = 0.05, started in backward whirl), a
run-up through Ω_c (μ = 0.2, Ω 0.05 → 0.30, started in backward whirl, which does not
survive below Ω_c: the rotor settles into forward rub) and a coast-down through Ω_c
(Ω 0.30 → 0.05 from dry whip, which is lost near Ω_c).

Probe signals: MachineScale defaults (f_n = 100 Hz, e = 0.2 mm), 10 kHz, probes at 45°
and 135°, independent white noise of 1 µm rms on each probe, keyphasor phase = the
rotor angle θ.  Windows of 4096 samples, 50 % overlap, Hann.

Truth per window (from the exact mode samples and events of the simulator):
contact fraction = fraction of samples with mode ≠ FREE, τ_rel = fraction with
mode == STICK, crossings = CROSSING events inside the window, mean V_rel over contact,
regime = rotor_monitor.core.regimes.regime_from_stats of these, whirl speed = mean φ'.

Speed ramps are integrated exactly by the core (``Simulator.advance(..., omega_end=...)``:
Ω is a state of the integrator), so the truth has no artefacts of speed steps.

Targets (issue 4): regime right in ≥ 95 % of the windows, |τ_rel est − truth| ≤ 0.05,
whirl frequency within 1 %.

Run from the repository root:  .venv/bin/python benchmarks/bench_detector_accuracy.py
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import sys
import time
from typing import List, Optional, Tuple

import numpy as np

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.core.simulate import Simulator, Trajectory
from rotor_monitor.dsp import AnalyzerConfig, WindowAnalyzer, WindowSpec

FS = 10000.0
NOISE_M = 1e-6
TRANSIENT_TAU = 400.0
RAMP_BLOCK = 50
FIGURE_CASES = [  # (paper figure, Ω, μ)
    (2, 0.2, 0.2), (3, 0.8, 0.3), (4, 0.9, 0.16), (5, 0.8, 0.16), (6, 0.4, 0.2),
    (7, 0.9, 0.2)]


@dataclass
class Case:
    """One scored run: name, machine, speed profile (Ω at start and end), duration."""

    name: str
    params: RotorParams
    omega_start: float
    omega_end: float
    duration_s: float


@dataclass
class WindowScore:
    """Estimate and truth of one window."""

    omega: float
    truth: Regime
    est: Regime
    confidence: float
    tau_truth: float
    tau_est: float
    whirl_truth_hz: float
    whirl_est_hz: float
    method: str


def simulate_case(case: Case, scale: MachineScale) -> Tuple[Trajectory, np.ndarray]:
    """
    Run the simulator for a case.

    Returns the trajectory and the sample index of every speed step (empty for constant
    speed).
    """
    h = scale.omega2 / FS
    p = case.params.replace(omega=case.omega_start)
    sim = Simulator(p, start='backward')
    sim.run_until(TRANSIENT_TAU)
    n = int(round(case.duration_s * FS))
    if case.omega_start == case.omega_end:
        return sim.advance(n, h), np.zeros(0, dtype=int)
    return sim.advance(n, h, omega_end=case.omega_end), np.zeros(0, dtype=int)


def probe_signals(tr: Trajectory, an: WindowAnalyzer, scale: MachineScale,
                  rng: np.random.Generator) -> Tuple[np.ndarray, np.ndarray]:
    """Probe readings [m] of the trajectory with white probe noise."""
    e = scale.eccentricity_m
    px, py = an.config.probes.to_probes(e * tr.x, e * tr.y)
    return (px + rng.normal(0.0, NOISE_M, px.size), py + rng.normal(0.0, NOISE_M, py.size))


def truth_of(tr: Trajectory, sl: slice, steps: np.ndarray, n: int
             ) -> Tuple[Regime, float, float]:
    """Truth regime, τ_rel and mean φ' of the samples in ``sl``."""
    m = tr.mode[sl]
    contact = m != Mode.FREE
    cf = float(np.mean(contact))
    tau_rel = float(np.mean(m == Mode.STICK))
    t0, t1 = tr.tau[sl.start], tr.tau[sl.stop - 1]
    ev = (tr.events.tau >= t0) & (tr.events.tau <= t1)
    crossings = int(np.count_nonzero(tr.events.kind[ev] == EventKind.CROSSING))
    mean_vrel = float(tr.vrel[sl][contact].mean()) if contact.any() else 0.0
    n_steps = int(np.count_nonzero((steps >= sl.start) & (steps < sl.stop)))
    one_tol = (n_steps + 1) / n if steps.size else 1e-9
    regime = regime_from_stats(cf, tau_rel, crossings, mean_vrel, one_tol=one_tol)
    return regime, tau_rel, float(np.mean(tr.dphi[sl]))


def score_case(case: Case, scale: MachineScale, seed: int, sg_window: int = 7
               ) -> List[WindowScore]:
    """Simulate one case and score every window."""
    cfg = AnalyzerConfig(sample_rate_hz=FS, window=WindowSpec(4096, 0.5, 'hann'),
                         scale=scale, machine=case.params, sg_window=sg_window)
    an = WindowAnalyzer(cfg)
    tr, steps = simulate_case(case, scale)
    px, py = probe_signals(tr, an, scale, np.random.default_rng(seed))
    n, hop = cfg.window.length, cfg.window.hop
    t = np.arange(len(tr)) / FS
    out = []
    for w0 in range(0, len(tr) - n + 1, hop):
        sl = slice(w0, w0 + n)
        res = an.analyze(t[sl], px[sl], py[sl], tr.theta[sl])
        truth, tau_t, dphi_t = truth_of(tr, sl, steps, n)
        k = res.kinematics
        out.append(WindowScore(k.omega_mean, truth, res.regime.regime, res.regime.confidence,
                               tau_t, k.stick_fraction, dphi_t * scale.natural_frequency_hz,
                               k.whirl_hz, k.stick_method))
    return out


def main(argv: Optional[List[str]] = None) -> int:
    """Run all cases, print per-case and overall figures; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--seconds', type=float, default=2.5,
                    help='signal length of each constant-speed case [s]')
    ap.add_argument('--ramp-seconds', type=float, default=10.0,
                    help='length of the run-up and the coast-down [s]')
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--sg-window', type=int, default=AnalyzerConfig().sg_window,
                    help='Savitzky-Golay window of the kinematics [samples]')
    ap.add_argument('--verbose', action='store_true', help='print every window')
    args = ap.parse_args(argv)
    scale = MachineScale()
    base = RotorParams(gamma=0.05)
    cases = [Case(f'fig {f} Ω={om} μ={mu}', base.replace(mu=mu, omega=om), om, om,
                  args.seconds) for f, om, mu in FIGURE_CASES]
    oc = float(critical_speed(0.2, base.beta, base.zeta, base.gamma, base.r0, base.rd))
    cases.append(Case(f'run-up μ=0.2 Ω 0.05→0.30 (Ω_c={oc:.3f})', base.replace(mu=0.2),
                      0.05, 0.30, args.ramp_seconds))
    cases.append(Case(f'coast-down μ=0.2 Ω 0.30→0.05 (Ω_c={oc:.3f})', base.replace(mu=0.2),
                      0.30, 0.05, args.ramp_seconds))
    hdr = (f'{"case":44s} {"win":>4s} {"regime ok":>9s} {"|Δτ| max":>9s} {"|Δτ| p95":>9s} '
           f'{"whirl err max":>13s}  truth regimes')
    print(hdr)
    print('-' * len(hdr))
    everything: List[WindowScore] = []
    figures: List[WindowScore] = []
    t_start = time.perf_counter()
    for i, case in enumerate(cases):
        scores = score_case(case, scale, args.seed + i, args.sg_window)
        everything += scores
        if case.name.startswith('fig'):
            figures += scores
        ok = np.array([s.truth == s.est for s in scores])
        dtau = np.array([abs(s.tau_est - s.tau_truth) for s in scores])
        werr = np.array([abs(s.whirl_est_hz - s.whirl_truth_hz) / abs(s.whirl_truth_hz)
                         for s in scores])
        kinds = sorted({s.truth.value for s in scores})
        print(f'{case.name:44s} {len(scores):4d} {100 * ok.mean():8.1f}% {dtau.max():9.4f} '
              f'{np.percentile(dtau, 95):9.4f} {100 * werr.max():12.3f}%  {", ".join(kinds)}')
        if args.verbose or not ok.all():
            for s in scores:
                if args.verbose or s.truth != s.est:
                    print(f'    Ω={s.omega:.3f} truth {s.truth.value:20s} est '
                          f'{s.est.value:20s} conf {s.confidence:.2f} τ {s.tau_truth:.3f} '
                          f'est {s.tau_est:.3f} ({s.method}) whirl {s.whirl_truth_hz:8.2f} '
                          f'est {s.whirl_est_hz:8.2f} Hz')
    ok = np.array([s.truth == s.est for s in everything])
    dtau = np.array([abs(s.tau_est - s.tau_truth) for s in everything])
    werr = np.array([abs(s.whirl_est_hz - s.whirl_truth_hz) / abs(s.whirl_truth_hz)
                     for s in everything])
    print('-' * len(hdr))
    print(f'{"all":44s} {len(everything):4d} {100 * ok.mean():8.1f}% {dtau.max():9.4f} '
          f'{np.percentile(dtau, 95):9.4f} {100 * werr.max():12.3f}%')
    print(f'windows within |Δτ| ≤ 0.05: {100 * np.mean(dtau <= 0.05):.1f}%; whirl within 1 %: '
          f'{100 * np.mean(werr <= 0.01):.1f}%; elapsed {time.perf_counter() - t_start:.1f} s')
    f_dtau = np.array([abs(s.tau_est - s.tau_truth) for s in figures])
    targets = [('regime right in >= 95% of all windows', ok.mean() >= 0.95),
               ('|tau_rel est - truth| <= 0.05 in every window of the figure cases',
                bool(f_dtau.max() <= 0.05)),
               ('|tau_rel est - truth| <= 0.05 in every window, ramps included',
                bool(dtau.max() <= 0.05)),
               ('whirl frequency within 1% in every window', bool(werr.max() <= 0.01))]
    for name, passed in targets:
        print(f'  {"PASS" if passed else "MISS"}  {name}')
    return 0 if all(p for _, p in targets) else 1


if __name__ == '__main__':
    sys.exit(main())
