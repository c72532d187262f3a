#!/usr/bin/env python3
"""
Score the friction estimator (rotor_monitor.friction) on runs simulated with the exact core.

Machines (the zoo below: β, ζ, R0, Rd and f_n varied), μ drawn from U(0.1, 0.4) and γ from
U(0, 0.1) per run; the estimator is given γ and the machine, never μ.  Two experiments
per run, each with a fresh estimator:

* **stick–slip**: three speeds where the core (backward start) settles into stick–slip
  with slips the detector resolves (max |V_rel| ≥ 0.12), 10 windows in all (4 + 3 + 3)
  at constant speed after a transient of 1000 τ;
* **coast-down**: from backward whirl at min(2 Ω_c, 1) down to 0.6 Ω_c in ``--coast``
  seconds (the ramp is integrated exactly by the core), every window fed in order.

Windows are 4096 samples at 10 kHz with 50 % overlap (0.41 s, hop 0.20 s).  Truth per
window from the core's exact mode samples: contact fraction and sticking fraction τ_rel.
Detector noise: τ_rel of a stick–slip window gets a bias N(0, 0.01) per speed (per run
on the coast-down) plus N(0, 0.015) per window (the dsp benchmark measures |Δτ| ≤ 0.022
in every figure-case window, up to 0.035 near the top of the band); a window whose
slips stay below |V_rel| = 0.06 reads as pure rolling (the detector's slip resolution at
1 µm probe noise); the radius gets N(0, 0.01); the regime is named from the noisy values
with the detector's thresholds (RegimeThresholds).  ``--dsp N`` also runs N stick–slip
runs of the base machine through the real WindowAnalyzer on synthetic probe signals
(1 µm noise, probes at ±45°).

Targets (issue 16): μ within 5 % after 10 stick–slip windows; the coast-down onset gives
μ within 3 %; the intervals (95 %) contain the truth in >= 90 % of runs.

Run from the repository root:  .venv/bin/python benchmarks/bench_friction.py
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import sys
import time
from typing import List, Optional, Tuple

import numpy as np

from rotor_monitor.core.analytic import critical_speed, mu_lim
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator, Trajectory
from rotor_monitor.core.steady import classify
from rotor_monitor.dsp import AnalyzerConfig, RegimeThresholds, WindowAnalyzer, WindowSpec
from rotor_monitor.friction import (FrictionConfig, FrictionEstimate, FrictionEstimator,
                                    WindowObservation)

FS = 10000.0
WINDOW = 4096
HOP = 2048
TAU_BIAS = 0.01
TAU_NOISE = 0.015
V_RESOLUTION = 0.06        # slips below this |V_rel| are not resolved: read as rolling
RADIUS_NOISE = 0.01
TRANSIENT_TAU = 1000.0
TRUTH_DT = 0.05            # truth sampling [τ] (modes are exact per sample)
MACHINES = [  # (name, params without μ, γ, Ω; f_n [Hz])
    ('base', RotorParams(beta=0.04, zeta=0.05, r0=1.05, rd=21.0), 100.0),
    ('soft-light', RotorParams(beta=0.10, zeta=0.03, r0=0.5, rd=10.0), 50.0),
    ('damped-big', RotorParams(beta=0.02, zeta=0.08, r0=2.0, rd=40.0), 200.0),
    ('stiff', RotorParams(beta=0.20, zeta=0.04, r0=1.5, rd=15.0), 80.0),
]
CANDIDATE_SPEEDS = np.linspace(0.25, 1.2, 12)


@dataclass
class Score:
    """Outcome of one experiment."""

    machine: str
    mu: float
    gamma: float
    kind: str
    est: Optional[FrictionEstimate]
    note: str = ''

    @property
    def err(self) -> float:
        """Relative error of the median."""
        return abs(self.est.mu - self.mu) / self.mu if self.est else math.nan

    @property
    def covered(self) -> bool:
        """Whether the interval contains the truth."""
        return bool(self.est and self.est.mu_lo <= self.mu <= self.est.mu_hi)


def label(contact: float, tau: float, th: RegimeThresholds = RegimeThresholds()) -> Regime:
    """Name the regime as the detector does from (noisy) window statistics."""
    if contact < th.contact_min:
        return Regime.NO_CONTACT
    if contact < th.contact_full:
        return Regime.INTERMITTENT_RUB
    if tau >= th.rolling_min:
        return Regime.PURE_ROLLING
    if tau >= th.stick_min:
        return Regime.STICK_SLIP
    return Regime.FORWARD_RUB


def windows_of(tr: Trajectory, per_window: int, window_s: float, t0: float,
               rng: np.random.Generator, bias: float) -> List[WindowObservation]:
    """Noisy observations of the 50 %-overlap windows (per_window samples) of tr."""
    out = []
    omega = tr.omega if tr.omega is not None else np.full(len(tr), np.nan)
    hop = per_window // 2
    for i, w0 in enumerate(range(0, len(tr) - per_window + 1, hop)):
        sl = slice(w0, w0 + per_window)
        m = tr.mode[sl]
        contact = float(np.mean(m != Mode.FREE))
        tau = float(np.mean(m == Mode.STICK))
        # The detector reads no sticking as none and pure rolling as rolling; its
        # error is on the extent of sticking in a stick–slip window, and slips too
        # slow to resolve read as rolling (docs/dsp.md, docs/friction.md).
        err = bias + rng.normal(0.0, TAU_NOISE) if 0.0 < tau < 1.0 else 0.0
        tau_obs = float(np.clip(tau + err, 0.0, 1.0))
        if contact == 1.0 and 0.0 < tau < 1.0 and np.abs(tr.vrel[sl]).max() < V_RESOLUTION:
            tau_obs = 1.0
        om = omega[sl]
        out.append(WindowObservation(
            stamp_s=t0 + i * 0.5 * window_s, duration_s=window_s,
            omega=float(om.mean()), regime=label(contact, tau_obs), tau_rel=tau_obs,
            radius=float(tr.r[sl].mean() + rng.normal(0.0, RADIUS_NOISE)),
            tau_sigma=TAU_NOISE, radius_sigma=RADIUS_NOISE,
            omega_first=float(om[0]), omega_last=float(om[-1])))
    return out


def new_estimator(machine: RotorParams, fn: float, gamma: float) -> FrictionEstimator:
    """Make a fresh estimator that knows the machine and γ (not μ); columns inline."""
    return FrictionEstimator(machine, MachineScale(natural_frequency_hz=fn),
                             FrictionConfig(gamma=gamma, tau_sys_sigma=TAU_BIAS),
                             background=False)


def stick_slip_speeds(p: RotorParams) -> List[float]:
    """
    Candidate speeds where the core settles into stick–slip the detector can see.

    Stick–slip from the backward start, with slips faster than twice the detector's
    slip resolution (slower ones read as pure rolling: not stick–slip windows).
    """
    out = []
    for om in CANDIDATE_SPEEDS:
        q = p.replace(omega=float(om))
        r = classify(q, max_time=4000.0)
        if r.regime == Regime.STICK_SLIP.value and 0.05 < r.tau_rel < 0.95:
            sim = Simulator(q, start='backward')
            sim.run_until(TRANSIENT_TAU)
            if np.abs(sim.advance(int(300.0 / TRUTH_DT), TRUTH_DT).vrel).max() \
                    >= 2.0 * V_RESOLUTION:
                out.append(float(om))
    return out


def pick_speeds(p: RotorParams, rng: np.random.Generator) -> Tuple[List[float], List[int]]:
    """Choose up to three stick–slip speeds and split the 10 windows among them."""
    speeds = stick_slip_speeds(p)
    if not speeds:
        return [], []
    pick = [speeds[i] for i in sorted(rng.choice(len(speeds), min(3, len(speeds)),
                                                 replace=False))]
    return pick, {3: [4, 3, 3], 2: [5, 5], 1: [10]}[len(pick)]


def run_stick_slip(name: str, machine: RotorParams, fn: float, mu: float, gamma: float,
                   rng: np.random.Generator) -> Score:
    """10 stick–slip windows at three speeds."""
    p = machine.replace(mu=mu, gamma=gamma)
    pick, counts = pick_speeds(p, rng)
    if not pick:
        return Score(name, mu, gamma, 'stick-slip', None, 'no stick-slip speed in '
                     f'{CANDIDATE_SPEEDS[0]:.2f}-{CANDIDATE_SPEEDS[-1]:.2f}')
    window_s = WINDOW / FS
    per_window = 2 * int(round(0.5 * window_s * 2 * math.pi * fn / TRUTH_DT))
    dt = window_s * 2 * math.pi * fn / per_window
    est = new_estimator(machine, fn, gamma)
    t0 = 0.0
    for om, n in zip(pick, counts):
        sim = Simulator(p.replace(omega=om), start='backward')
        sim.run_until(TRANSIENT_TAU)
        tr = sim.advance(per_window // 2 * (n + 1), dt)
        obs = windows_of(tr, per_window, window_s, t0, rng,
                         rng.normal(0.0, TAU_BIAS))[:n]
        for o in obs:
            est.update(o)
        t0 += 100.0
    est.wait()
    return Score(name, mu, gamma, 'stick-slip', est.estimate(),
                 'speeds ' + ' '.join(f'{s:.2f}' for s in pick))


def run_coast_down(name: str, machine: RotorParams, fn: float, mu: float, gamma: float,
                   coast_s: float, rng: np.random.Generator) -> Score:
    """Coast down through Ω_c from backward whirl."""
    p = machine.replace(mu=mu, gamma=gamma)
    oc = float(critical_speed(mu, p.beta, p.zeta, gamma, p.r0, p.rd))
    if not math.isfinite(oc) or oc > 0.8:
        return Score(name, mu, gamma, 'coast-down', None,
                     f'Ω_c = {oc:.3g}: no coast-down through Ω_c in reach')
    top, bottom = min(2.0 * oc, 1.0), 0.6 * oc
    window_s = WINDOW / FS
    per_window = 2 * int(round(0.5 * window_s * 2 * math.pi * fn / TRUTH_DT))
    dt = window_s * 2 * math.pi * fn / per_window
    sim = Simulator(p.replace(omega=top), start='backward')
    sim.run_until(TRANSIENT_TAU)
    n = int(coast_s * 2 * math.pi * fn / dt)
    tr = sim.advance(n, dt, omega_end=bottom)
    est = new_estimator(machine, fn, gamma)
    for o in windows_of(tr, per_window, window_s, 0.0, rng,
                        rng.normal(0.0, TAU_BIAS)):
        est.update(o)
    est.wait()
    e = est.estimate()
    step = (top - bottom) / (coast_s / (0.5 * window_s)) / oc
    note = f'Ω_c {oc:.4f}, {len(est.onsets)} onset(s), ΔΩ/Ω_c per hop {100 * step:.2f}%'
    if est.onsets:
        o = est.onsets[-1]
        note += f', bracket {o.omega_lo / oc:.4f}-{o.omega_hi / oc:.4f} Ω_c'
    return Score(name, mu, gamma, 'coast-down', e if est.onsets else None, note)


def run_dsp(machine: RotorParams, fn: float, mu: float, gamma: float,
            rng: np.random.Generator) -> Tuple[Optional[Score], List[float]]:
    """10 stick–slip windows through the real WindowAnalyzer; returns the τ_rel errors."""
    p = machine.replace(mu=mu, gamma=gamma)
    pick, counts = pick_speeds(p, rng)
    if not pick:
        return None, []
    scale = MachineScale(natural_frequency_hz=fn)
    cfg = AnalyzerConfig(sample_rate_hz=FS, window=WindowSpec(WINDOW, 0.5, 'hann'),
                         scale=scale, machine=machine.replace(gamma=gamma))
    an = WindowAnalyzer(cfg)
    est = FrictionEstimator(machine, scale, FrictionConfig(gamma=gamma), background=False)
    errs = []
    h = scale.omega2 / FS
    for om, n in zip(pick, counts):
        sim = Simulator(p.replace(omega=om), start='backward')
        sim.run_until(TRANSIENT_TAU)
        tr = sim.advance(HOP * (n + 1), h)
        e = scale.eccentricity_m
        px, py = cfg.probes.to_probes(e * tr.x, e * tr.y)
        px = px + rng.normal(0.0, 1e-6, px.size)
        py = py + rng.normal(0.0, 1e-6, py.size)
        for i in range(n):
            sl = slice(i * HOP, i * HOP + WINDOW)
            res = an.analyze(None, px[sl], py[sl], tr.theta[sl])
            errs.append(res.kinematics.stick_fraction - float(np.mean(tr.mode[sl] == Mode.STICK)))
            est.update(WindowObservation.from_window(res))
    est.wait()
    return Score('base(dsp)', mu, gamma, 'stick-slip', est.estimate(),
                 'speeds ' + ' '.join(f'{s:.2f}' for s in pick)), errs


def track(seconds: Tuple[float, float, float] = (8.0, 12.0, 30.0), every: int = 10) -> None:
    """
    Print the estimate live along one run: dwell, run-up, coast-down through Ω_c.

    Base machine, μ = 0.25, γ = 0.05 (γ given), f_n = 100 Hz; the rotor starts in
    backward whirl at Ω = 0.35, dwells, runs up to 0.8 and coasts down to 0.03.
    """
    machine, fn = MACHINES[0][1], MACHINES[0][2]
    mu, gamma = 0.25, 0.05
    p = machine.replace(mu=mu, gamma=gamma)
    scale = MachineScale(natural_frequency_hz=fn)
    window_s = WINDOW / FS
    per_window = 2 * int(round(0.5 * window_s * scale.omega2 / TRUTH_DT))
    dt = window_s * scale.omega2 / per_window
    sim = Simulator(p.replace(omega=0.35), start='backward')
    sim.run_until(TRANSIENT_TAU)
    parts = []
    for secs, target in zip(seconds, (None, 0.8, 0.03)):
        n = int(secs * scale.omega2 / dt)
        parts.append(sim.advance(n, dt, omega_end=target))
    tr = Trajectory.concatenate(parts)
    rng = np.random.default_rng(7)
    est = FrictionEstimator(machine, scale, FrictionConfig(gamma=gamma, reference_mu=0.3),
                            background=True)
    oc = float(critical_speed(mu, p.beta, p.zeta, gamma, p.r0, p.rd))
    print(f'\nlive tracking: base machine, true mu {mu}, gamma {gamma} given, Ω_c '
          f'{scale.speed_rpm(oc):.0f} rpm (truth); typed mu 0.30')
    print(f'{"t [s]":>6s} {"rpm":>6s} {"regime":16s} {"mu [interval]":>24s} '
          f'{"Ω_c [rpm]":>16s} {"speed/Ω_c":>9s} {"to Ω_c":>8s}  text / typed-mu check')
    obs = windows_of(tr, per_window, window_s, 0.0, rng, rng.normal(0.0, TAU_BIAS))
    t0 = time.perf_counter()
    busy: List[float] = []
    idle: List[float] = []
    for i, o in enumerate(obs):
        # Paced like the detector (one window per hop) so the core columns of the
        # background thread arrive as they would live.
        time.sleep(max(0.0, t0 + o.stamp_s - time.perf_counter()))
        working = est.surrogate.pending() > 0
        t1 = time.perf_counter()
        e = est.update(o)
        (busy if working else idle).append(time.perf_counter() - t1)
        if i % every == 0 or o.regime != obs[i - 1].regime:
            chk = est.check_typed(0.3)
            ocr = (f'{scale.speed_rpm(e.omega_c_lo):.0f}-{scale.speed_rpm(e.omega_c_hi):.0f}'
                   if math.isfinite(e.omega_c_hi) else f'>{scale.speed_rpm(e.omega_c_lo):.0f}')
            print(f'{o.stamp_s:6.1f} {scale.speed_rpm(o.omega):6.0f} {o.regime.value:16s} '
                  f'{e.mu:6.3f} [{e.mu_lo:.3f}, {e.mu_hi:.3f}] {ocr:>16s} '
                  f'{e.speed_ratio:9.2f} {e.rpm_to_omega_c:8.0f}  {e.text}'
                  f'{"; TYPED MU FLAGGED" if chk.flagged else ""} (pending {e.pending_columns})')
    est.wait()
    e = est.estimate()
    for name, t in (('core thread busy', busy), ('core thread idle', idle)):
        if t:
            t = 1e3 * np.array(t)
            print(f'update() with the {name}: {t.size} windows, median {np.median(t):.2f} ms, '
                  f'p99 {np.percentile(t, 99):.2f} ms, max {t.max():.2f} ms')
    print(f'core runs in the background thread: {est.surrogate.runs()}')
    print(f'final: mu {e.mu:.4f} [{e.mu_lo:.4f}, {e.mu_hi:.4f}] (truth {mu}); Ω_c '
          f'{scale.speed_rpm(e.omega_c):.0f} rpm (truth {scale.speed_rpm(oc):.0f}); '
          f'{est.check_typed(0.3).text}')


def report(scores: List[Score], title: str, target: float) -> Tuple[bool, bool, int]:
    """Print one experiment's table; returns (accuracy ok, coverage ok, scored runs)."""
    print(f'\n{title}')
    hdr = (f'{"machine":11s} {"mu":>6s} {"gamma":>6s} {"estimate":>8s} {"interval":>17s} '
           f'{"err":>7s} {"in":>3s}  note')
    print(hdr)
    print('-' * len(hdr))
    scored = [s for s in scores if s.est is not None]
    for s in scores:
        if s.est is None:
            print(f'{s.machine:11s} {s.mu:6.4f} {s.gamma:6.4f} {"-":>8s} {"-":>17s} '
                  f'{"-":>7s} {"-":>3s}  {s.note}')
            continue
        e = s.est
        print(f'{s.machine:11s} {s.mu:6.4f} {s.gamma:6.4f} {e.mu:8.4f} '
              f'[{e.mu_lo:.4f}, {e.mu_hi:.4f}] {100 * s.err:6.2f}% '
              f'{"y" if s.covered else "N":>3s}  {s.note}')
    if not scored:
        print('no scored runs')
        return False, False, 0
    err = np.array([s.err for s in scored])
    cov = np.mean([s.covered for s in scored])
    within = np.mean(err <= target)
    print(f'{len(scored)} scored runs: |err| median {100 * np.median(err):.2f}%, max '
          f'{100 * err.max():.2f}%, within {100 * target:.0f}%: {100 * within:.0f}%; '
          f'interval coverage {100 * cov:.0f}%; mean width '
          f'{100 * np.mean([(s.est.mu_hi - s.est.mu_lo) / s.mu for s in scored]):.2f}% of mu')
    return bool(err.max() <= target), bool(cov >= 0.9), len(scored)


def main(argv: Optional[List[str]] = None) -> int:
    """Run the experiments; exit 1 if a target is missed."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[1])
    ap.add_argument('--runs', type=int, default=6, help='runs per machine')
    ap.add_argument('--coast', type=float, default=30.0, help='coast-down duration [s]')
    ap.add_argument('--dsp', type=int, default=0,
                    help='stick-slip runs of the base machine through the WindowAnalyzer')
    ap.add_argument('--seed', type=int, default=16)
    ap.add_argument('--track', action='store_true',
                    help='only print the estimate live along one run-up and coast-down')
    args = ap.parse_args(argv)
    if args.track:
        track()
        return 0
    rng = np.random.default_rng(args.seed)
    t_start = time.perf_counter()
    ss: List[Score] = []
    cd: List[Score] = []
    unconstrained = []
    for name, machine, fn in MACHINES:
        for _ in range(args.runs):
            mu, gamma = float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.0, 0.1))
            ss.append(run_stick_slip(name, machine, fn, mu, gamma, rng))
            cd.append(run_coast_down(name, machine, fn, mu, gamma, args.coast, rng))
            if ss[-1].est is None and cd[-1].est is None:
                unconstrained.append((name, machine, fn, mu, gamma))
    t_core = time.perf_counter() - t_start
    ok_ss, cov_ss, n_ss = report(ss, 'stick-slip: mu after 10 stick-slip windows', 0.05)
    ok_cd, cov_cd, n_cd = report(cd, f'coast-down: mu from the onset ({args.coast:g} s '
                                     'coast-down, all windows fed)', 0.03)
    targets = [('mu within 5% after 10 stick-slip windows (every scored run)', ok_ss),
               ('coast-down onset gives mu within 3% (every scored run)', ok_cd),
               ('stick-slip intervals contain the truth in >= 90% of runs', cov_ss),
               ('coast-down intervals contain the truth in >= 90% of runs', cov_cd)]
    print(f'\nruns with neither stick-slip in reach nor Ω_c <= 0.8 (μ ≤ μ_lim or nearly): '
          f'{len(unconstrained)}')
    for name, machine, fn, mu, gamma in unconstrained:
        est = new_estimator(machine, fn, gamma)
        ml = float(mu_lim(machine.beta, machine.zeta, gamma))
        print(f'  {name:11s} mu {mu:.3f} gamma {gamma:.3f} (mu_lim {ml:.3f}): '
              f'{est.estimate().text}')
    if args.dsp:
        dsp_scores, errs = [], []
        name, machine, fn = MACHINES[0]
        while len(dsp_scores) < args.dsp:
            mu, gamma = float(rng.uniform(0.15, 0.4)), float(rng.uniform(0.0, 0.1))
            s, e = run_dsp(machine, fn, mu, gamma, rng)
            if s is not None:
                dsp_scores.append(s)
                errs += e
        report(dsp_scores, 'stick-slip through the real WindowAnalyzer (base machine)', 0.05)
        errs = np.abs(errs)
        print(f'detector tau_rel error over {errs.size} windows: median {np.median(errs):.4f}, '
              f'p95 {np.percentile(errs, 95):.4f}, max {errs.max():.4f}')
    print(f'\nscored: {n_ss} stick-slip, {n_cd} coast-down runs; elapsed '
          f'{time.perf_counter() - t_start:.1f} s ({t_core:.1f} s for the zoo)')
    for what, passed in targets:
        print(f'  {"PASS" if passed else "MISS"}  {what}')
    return 0 if all(p for _, p in targets) else 1


if __name__ == '__main__':
    sys.exit(main())
