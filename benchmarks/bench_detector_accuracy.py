#!/usr/bin/env python3
"""
Score rotor_monitor.dsp window by window against the core's exact truth, on a machine zoo.

Machines (each with its own f_n, e, sample rate, window, probe layout, noise, runout):

  A  f_n  30 Hz  e 1.00 mm  12.0 kHz  400 samples/period  probes 0°/90°     noise 0.2 %
  B  f_n  60 Hz  e 0.05 mm  15.36 kHz 256 samples/period  probes 135°/45° (mirrored) 1 %
  C  f_n 100 Hz  e 0.20 mm  10.0 kHz  100 samples/period  probes 45°/135°   noise 0.5 %
  D  f_n 140 Hz  e 0.50 mm  20.48 kHz 146 samples/period  probes 20°/100° (80° apart) 2 %
  E  f_n 200 Hz  e 0.02 mm   4.0 kHz   20 samples/period  probes 45°/−45° (mirrored) 1 %

(noise: independent white noise on each probe, σ as a fraction of the clearance r0.)
Every probe also reads a mechanical runout locked to the rotor angle (1X 2 % and 2X 1 %
of the clearance, different phases per probe); it is captured at slow roll (Ω = 0.005,
keyphasor-locked, by SlowRollCompensator) from the same probes and subtracted.

Cases (nondimensional, the same on every machine; simulated by rotor_monitor.core's exact
Filippov integrator at each machine's sample rate): no contact, intermittent rub, forward
rub, pure rolling (two), stick–slip with τ_rel from 0.035 to about 0.93, a run-up through
Ω_c (μ = 0.2, Ω 0.05 → 0.30, backward whirl lost: forward rub) and a coast-down
(0.30 → 0.05 from dry whip).

Truth per window (from the exact mode samples and events): contact fraction = share of
samples with mode ≠ FREE, τ_rel = share with mode == STICK, crossings = CROSSING events,
regime = rotor_monitor.core.regimes.regime_from_stats, whirl = mean φ'.

Targets (issue 11): regime right in ≥ 95 % of all windows and ≥ 90 % of stick–slip
windows; |Δτ_rel| ≤ 0.05 in ≥ 90 % of stick–slip windows; no window wrong with high
confidence (≥ 0.5); whirl frequency within 1 % in every window that whirls.

Run from the repository root:  .venv/bin/python benchmarks/bench_detector_accuracy.py
[--quick] [--cache DIR] [--verbose]
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from dataclasses import dataclass
import hashlib
import math
import os
import sys
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

from rotor_monitor.core.modes import EventKind, Mode
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime, regime_from_stats
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.dsp import AnalyzerConfig, ProbePair, WindowAnalyzer, WindowSpec
from rotor_monitor.dsp.runout import SlowRollCompensator

TRANSIENT_TAU = 400.0
HIGH_CONFIDENCE = 0.5
SLOW_ROLL_OMEGA = 0.005


@dataclass(frozen=True)
class Machine:
    """A machine of the zoo and how it is measured."""

    name: str
    f_n_hz: float
    e_m: float
    fs_hz: float
    window: int
    probes_deg: Tuple[float, float]
    noise_frac: float  # probe noise σ / clearance
    seed: int

    @property
    def scale(self) -> MachineScale:
        """Return f_n and e."""
        return MachineScale(self.f_n_hz, self.e_m)

    @property
    def probes(self) -> ProbePair:
        """Return the probe mounting."""
        return ProbePair.from_degrees(*self.probes_deg)


MACHINES = [
    Machine('A', 30.0, 1.0e-3, 12000.0, 4096, (0.0, 90.0), 0.002, 11),
    Machine('B', 60.0, 0.05e-3, 15360.0, 4096, (135.0, 45.0), 0.01, 12),
    Machine('C', 100.0, 0.2e-3, 10000.0, 4096, (45.0, 135.0), 0.005, 13),
    Machine('D', 140.0, 0.5e-3, 20480.0, 4096, (20.0, 100.0), 0.02, 14),
    Machine('E', 200.0, 0.02e-3, 4000.0, 1024, (45.0, -45.0), 0.01, 15),
]

#: Runout of each probe as a fraction of the clearance: (harmonic, amplitude, phase).
RUNOUT = {'x': ((1, 0.02, 0.7), (2, 0.01, -1.9)), 'y': ((1, 0.02, 2.6), (2, 0.01, 0.4))}


@dataclass(frozen=True)
class Case:
    """One scored run: machine parameters, speed at start and end, start, length."""

    name: str
    params: RotorParams
    omega_end: float
    start: str = 'backward'
    ramp_tau: float = 0.0  # 0: constant speed, scored over a number of windows


BASE = RotorParams(gamma=0.05)
CASES = [
    Case('no contact', BASE.replace(gamma=0.0, mu=0.2, omega=0.1), 0.1, 'forward'),
    Case('intermittent', BASE.replace(gamma=0.0, mu=0.2, omega=0.3), 0.3, 'forward'),
    Case('forward rub', BASE.replace(gamma=0.12, mu=0.2, omega=0.3), 0.3),
    Case('rolling Ω=0.15', BASE.replace(mu=0.2, omega=0.15), 0.15),
    Case('rolling fig 3', BASE.replace(mu=0.3, omega=0.8), 0.8),
    Case('stick-slip fig 5', BASE.replace(mu=0.16, omega=0.8), 0.8),
    Case('stick-slip γ=.12 Ω=.8', BASE.replace(gamma=0.12, mu=0.25, omega=0.8), 0.8),
    Case('stick-slip Ω=.6', BASE.replace(mu=0.2, omega=0.6), 0.6),
    Case('stick-slip fig 6', BASE.replace(mu=0.2, omega=0.4), 0.4),
    Case('stick-slip fig 7', BASE.replace(mu=0.2, omega=0.9), 0.9),
    Case('stick-slip Ω=.3', BASE.replace(mu=0.2, omega=0.3), 0.3),
    Case('stick-slip μ=.3 Ω=.395', BASE.replace(mu=0.3, omega=0.395), 0.395),
    Case('run-up', BASE.replace(mu=0.2, omega=0.05), 0.30, ramp_tau=3000.0),
    Case('coast-down', BASE.replace(mu=0.2, omega=0.30), 0.05, ramp_tau=3000.0),
]


@dataclass
class WindowScore:
    """Estimate and truth of one window."""

    machine: str
    case: str
    omega: float
    truth: Regime
    est: Regime
    confidence: float
    tau_truth: float
    tau_est: float
    whirl_truth_hz: float
    whirl_est_hz: float
    swept_turns: float
    method: str
    limit_mm_s: float
    limit_rel: float
    peak_mm_s: float  # largest true |V_rel| in the window

    @property
    def below_limit(self) -> bool:
        """
        Return whether stick–slip was read as rolling with all slips below the limit.

        The statement "pure rolling; slips below <limit> cannot be excluded" is then
        true, so the window counts as right (and is counted separately).
        """
        return (self.truth == Regime.STICK_SLIP and self.est == Regime.PURE_ROLLING
                and self.peak_mm_s < self.limit_mm_s)

    @property
    def right(self) -> bool:
        """Return whether the regime (or its stated limit) agrees with the truth."""
        return self.truth == self.est or self.below_limit

    @property
    def tau_error(self) -> float:
        """|Δτ_rel| (0 for a right 'below the limit' window: τ_rel is not claimed)."""
        return 0.0 if self.below_limit else abs(self.tau_est - self.tau_truth)


def simulate(m: Machine, case: Case, n: int, cache: Optional[str]) -> Dict[str, np.ndarray]:
    """Run the core for a case at the machine's sample rate (cached on disk if asked)."""
    h = m.scale.omega2 / m.fs_hz
    path = None
    if cache:
        key = f'{m.name}_{case.name}_{n}_{case.params}_{case.omega_end}_{case.start}'
        path = os.path.join(cache, hashlib.sha1(key.encode()).hexdigest()[:16] + '.npz')
        if os.path.exists(path):
            with np.load(path) as z:
                return dict(z)
    sim = Simulator(case.params, start=case.start)
    sim.run_until(TRANSIENT_TAU)
    if case.omega_end == case.params.omega:
        tr = sim.advance(n, h)
    else:
        tr = sim.advance(n, h, omega_end=case.omega_end)
    out = {'x': tr.x, 'y': tr.y, 'theta': tr.theta, 'mode': tr.mode, 'vrel': tr.vrel,
           'dphi': tr.dphi, 'tau': tr.tau, 'ev_tau': tr.events.tau,
           'ev_kind': tr.events.kind}
    if path:
        np.savez(path, **out)
    return out


def probe_signals(m: Machine, tr: Dict[str, np.ndarray], rng: np.random.Generator,
                  gain_error: Tuple[float, float] = (0.0, 0.0)
                  ) -> Tuple[np.ndarray, np.ndarray]:
    """
    Probe readings [m]: the shaft displacement, the runout of each probe and noise.

    ``gain_error``: each probe's scale-factor error (reading = (1 + g) × gap change), as
    a probe calibrated to a tolerance reads; the detector is told the nominal gain.
    """
    e = m.e_m
    clearance = BASE.r0 * e
    px, py = m.probes.to_probes(e * tr['x'], e * tr['y'])
    px, py = (1.0 + gain_error[0]) * px, (1.0 + gain_error[1]) * py
    th = tr['theta']
    for k, amp, ph in RUNOUT['x']:
        px = px + amp * clearance * np.cos(k * th + ph)
    for k, amp, ph in RUNOUT['y']:
        py = py + amp * clearance * np.cos(k * th + ph)
    s = m.noise_frac * clearance
    return px + rng.normal(0.0, s, px.size), py + rng.normal(0.0, s, py.size)


def truth_of(tr: Dict[str, np.ndarray], sl: slice) -> Tuple[Regime, float, float]:
    """Truth regime, τ_rel and mean φ' of the samples in ``sl``."""
    mode = tr['mode'][sl]
    contact = mode != Mode.FREE
    cf = float(np.mean(contact))
    tau_rel = float(np.mean(mode == Mode.STICK))
    t0, t1 = tr['tau'][sl.start], tr['tau'][sl.stop - 1]
    ev = (tr['ev_tau'] >= t0) & (tr['ev_tau'] <= t1)
    crossings = int(np.count_nonzero(tr['ev_kind'][ev] == EventKind.CROSSING))
    mean_vrel = float(tr['vrel'][sl][contact].mean()) if contact.any() else 0.0
    regime = regime_from_stats(cf, tau_rel, crossings, mean_vrel, one_tol=1e-9)
    return regime, tau_rel, float(np.mean(tr['dphi'][sl]))


def capture_slow_roll(m: Machine, cache: Optional[str],
                      gain_error: Tuple[float, float] = (0.0, 0.0)) -> SlowRollCompensator:
    """Capture the runout of the machine's probes at slow roll (Ω = 0.005)."""
    speed_hz = SLOW_ROLL_OMEGA * m.f_n_hz
    comp = SlowRollCompensator((0.5 * speed_hz, 2.0 * speed_hz), harmonics=4,
                               revolutions=3.0)
    h = m.scale.omega2 / m.fs_hz
    n = int(math.ceil(3.2 * 2 * math.pi / SLOW_ROLL_OMEGA / h))
    n = m.window * int(math.ceil(n / m.window))
    case = Case('slow roll', BASE.replace(gamma=0.0, mu=0.2, omega=SLOW_ROLL_OMEGA),
                SLOW_ROLL_OMEGA, 'forward')
    tr = simulate(m, case, n, cache)
    px, py = probe_signals(m, tr, np.random.default_rng(m.seed + 1000), gain_error)
    for w0 in range(0, n - m.window + 1, m.window):
        sl = slice(w0, w0 + m.window)
        comp.capture(px[sl], py[sl], tr['theta'][sl], speed_hz)
    return comp


def score_case(m: Machine, case: Case, comp: SlowRollCompensator, n_windows: int,
               ramp_scale: float, seed: int, cache: Optional[str],
               gain_error: Tuple[float, float] = (0.0, 0.0), **settings
               ) -> List[WindowScore]:
    """Simulate one case on one machine and score every window."""
    cfg = AnalyzerConfig(sample_rate_hz=m.fs_hz, window=WindowSpec(m.window, 0.5, 'hann'),
                         probes=m.probes, scale=m.scale, machine=case.params, **settings)
    an = WindowAnalyzer(cfg, runout=comp)
    hop = cfg.window.hop
    h = m.scale.omega2 / m.fs_hz
    if case.ramp_tau:
        n = max(m.window + hop, int(case.ramp_tau * ramp_scale / h))
    else:
        n = m.window + hop * (n_windows - 1)
    tr = simulate(m, case, n, cache)
    px, py = probe_signals(m, tr, np.random.default_rng(seed), gain_error)
    t = np.arange(n) / m.fs_hz
    v_unit = m.e_m * m.scale.omega2
    out = []
    for w0 in range(0, n - m.window + 1, hop):
        sl = slice(w0, w0 + m.window)
        res = an.analyze(t[sl], px[sl], py[sl], tr['theta'][sl])
        truth, tau_t, dphi_t = truth_of(tr, sl)
        k = res.kinematics
        out.append(WindowScore(m.name, case.name, k.omega_mean, truth, res.regime.regime,
                               res.regime.confidence, tau_t, k.stick_fraction,
                               dphi_t * m.f_n_hz, k.whirl_hz,
                               abs(dphi_t) * m.window * h / (2 * math.pi), k.stick_method,
                               res.detection_limit_m_s * 1e3, res.detection_limit_rel,
                               float(np.abs(tr['vrel'][sl]).max()) * v_unit * 1e3))
    return out


def summarize(label: str, scores: List[WindowScore]) -> str:
    """One table row: windows, share right, |Δτ| quantiles, whirl error, limits."""
    ok = np.array([s.right for s in scores])
    strict = np.array([s.truth == s.est for s in scores])
    dtau = np.array([s.tau_error for s in scores])
    whirl = [abs(s.whirl_est_hz - s.whirl_truth_hz) / abs(s.whirl_truth_hz) for s in scores
             if s.swept_turns >= 1.0]
    lim = np.array([s.limit_mm_s for s in scores])
    rel = np.array([s.limit_rel for s in scores])
    bad = sum(1 for s in scores if not s.right and s.confidence >= HIGH_CONFIDENCE)
    return (f'| {label:30s} | {len(scores):4d} | {100 * ok.mean():6.1f} | '
            f'{100 * strict.mean():6.1f} | '
            f'{np.percentile(dtau, 50):.3f} | {np.percentile(dtau, 90):.3f} | '
            f'{dtau.max():.3f} | {100 * max(whirl, default=0.0):6.3f} | '
            f'{np.nanmedian(lim):8.3g} | {100 * np.nanmedian(rel):6.3f} | {bad:3d} |')


def print_by_regime(label: str, scores: List[WindowScore]) -> None:
    """Print one row per true regime and one for all of ``scores``."""
    by_regime = defaultdict(list)
    for s in scores:
        by_regime[s.truth.value].append(s)
    for reg, part in sorted(by_regime.items()):
        print(summarize(f'{label} {reg}', part))
    print(summarize(f'{label} all' if label != 'all' else 'all', scores))


HEADER = ('| machine / regime (truth)       | win  | right% | strict% | Δτ p50 | Δτ p90 '
          '| Δτ max | whirl err% | limit mm/s | limit %ΩRd | hi-conf wrong |')


def main(argv: Optional[List[str]] = None) -> int:
    """Run the zoo, print the table; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--quick', action='store_true',
                    help='fewer windows per case and shorter ramps (about 3x faster)')
    ap.add_argument('--cache', default=None,
                    help='directory to keep the simulated runs in (reused when present)')
    ap.add_argument('--machines', default=''.join(m.name for m in MACHINES),
                    help='machines to run, e.g. ACE')
    ap.add_argument('--verbose', action='store_true', help='print every wrong window')
    ap.add_argument('--gain-error', default='0,0', metavar='GX,GY',
                    help='scale-factor error of the X and Y probe, e.g. 0.01,-0.01 (the '
                         'detector assumes the nominal gain)')
    ap.add_argument('--span-bins', type=float, default=AnalyzerConfig().span_bins,
                    help='AnalyzerConfig.span_bins (slope-fit span in ψ bins)')
    ap.add_argument('--fold-bins', type=int, default=AnalyzerConfig().fold_bins,
                    help='AnalyzerConfig.fold_bins')
    ap.add_argument('--departure-exponent', type=float,
                    default=AnalyzerConfig().departure_exponent)
    ap.add_argument('--smooth-bins', type=int, default=AnalyzerConfig().smooth_bins)
    ap.add_argument('--k-sigma', type=float, default=AnalyzerConfig().k_sigma)
    ap.add_argument('--target-rel', type=float, default=AnalyzerConfig().fold_target_rel)
    ap.add_argument('--hysteresis', type=float, default=AnalyzerConfig().fold_hysteresis)
    args = ap.parse_args(argv)
    try:
        gx, gy = (float(v) for v in args.gain_error.split(','))
    except ValueError:
        ap.error(f'--gain-error wants two numbers GX,GY, got {args.gain_error!r}')
    settings = {'span_bins': args.span_bins, 'fold_bins': args.fold_bins,
                'departure_exponent': args.departure_exponent,
                'smooth_bins': args.smooth_bins, 'k_sigma': args.k_sigma,
                'fold_hysteresis': args.hysteresis, 'fold_target_rel': args.target_rel}
    if args.cache:
        os.makedirs(args.cache, exist_ok=True)
    n_windows, ramp_scale = (3, 0.5) if args.quick else (6, 1.0)
    everything: List[WindowScore] = []
    t_start = time.perf_counter()
    print(HEADER)
    print('|' + '|'.join('-' * (len(c)) for c in HEADER.split('|')[1:-1]) + '|')
    for m in [m for m in MACHINES if m.name in args.machines]:
        comp = capture_slow_roll(m, args.cache, (gx, gy))
        per_machine: List[WindowScore] = []
        for i, case in enumerate(CASES):
            per_machine += score_case(m, case, comp, n_windows, ramp_scale, m.seed * 100 + i,
                                      args.cache, (gx, gy), **settings)
        everything += per_machine
        spp = m.fs_hz / m.f_n_hz
        print(f'| **{m.name}** f_n {m.f_n_hz:g} Hz, e {m.e_m * 1e3:g} mm, {spp:.0f} spp, '
              f'noise {100 * m.noise_frac:g} %, runout vector 1X '
              f'{abs(comp.vector_m[0][0]) * 1e6:.2f}/{abs(comp.vector_m[0][1]) * 1e6:.2f} µm '
              f'({"active" if comp.active else "inactive"}) | | | | | | | | | |')
        print_by_regime(m.name, per_machine)
        if args.verbose:
            for s in per_machine:
                if not s.right or (s.truth == Regime.STICK_SLIP and s.tau_error > 0.05):
                    print(f'    {s.case:24s} Ω={s.omega:.3f} truth {s.truth.value:19s} est '
                          f'{s.est.value:19s} conf {s.confidence:.2f} τ {s.tau_truth:.3f} '
                          f'est {s.tau_est:.3f} ({s.method}) lim {s.limit_mm_s:.3g} mm/s '
                          f'peak {s.peak_mm_s:.3g} mm/s')
    print_by_regime('all', everything)
    ok = np.array([s.right for s in everything])
    ss = [s for s in everything if s.truth == Regime.STICK_SLIP]
    ss_ok = np.mean([s.right for s in ss]) if ss else 1.0
    ss_tau = np.mean([s.tau_error <= 0.05 for s in ss]) if ss else 1.0
    bad = [s for s in everything if not s.right and s.confidence >= HIGH_CONFIDENCE]
    below = sum(s.below_limit for s in everything)
    whirl = [abs(s.whirl_est_hz - s.whirl_truth_hz) / abs(s.whirl_truth_hz)
             for s in everything if s.swept_turns >= 1.0]
    strict_tau = np.mean([abs(s.tau_est - s.tau_truth) <= 0.05 for s in ss]) if ss else 1.0
    strict_ss = np.mean([s.est == s.truth for s in ss]) if ss else 1.0
    print(f'strict (rolling with slips below the limit counted wrong): regime right in '
          f'{100 * np.mean([s.truth == s.est for s in everything]):.1f}% of all windows, '
          f'{100 * strict_ss:.1f}% of stick-slip windows; |dtau_rel| <= 0.05 in '
          f'{100 * strict_tau:.1f}% of stick-slip windows')
    print(f'{len(everything)} windows, {len(ss)} stick-slip ({below} of them read as rolling '
          f'with all slips below the stated limit: right, not in strict%); elapsed '
          f'{time.perf_counter() - t_start:.0f} s')
    targets = [
        (f'regime right in >= 95% of all windows ({100 * ok.mean():.1f}%)', ok.mean() >= 0.95),
        (f'regime right in >= 90% of stick-slip windows ({100 * ss_ok:.1f}%)', ss_ok >= 0.90),
        (f'|dtau_rel| <= 0.05 in >= 90% of stick-slip windows ({100 * ss_tau:.1f}%)',
         ss_tau >= 0.90),
        (f'no window wrong with confidence >= {HIGH_CONFIDENCE} ({len(bad)})', not bad),
        (f'whirl frequency within 1% in every whirling window (max '
         f'{100 * max(whirl, default=0):.3f}%)', max(whirl, default=0) <= 0.01)]
    for name, passed in targets:
        print(f'  {"PASS" if passed else "MISS"}  {name}')
    for s in bad:
        print(f'    high-confidence miss: {s.machine} {s.case} Ω={s.omega:.3f} truth '
              f'{s.truth.value} est {s.est.value} conf {s.confidence:.2f}')
    return 0 if all(p for _, p in targets) else 1


if __name__ == '__main__':
    sys.exit(main())
