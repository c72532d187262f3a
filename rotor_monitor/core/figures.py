"""
Reproduction of the paper's results: figure cases, Figs. 9–11, limit friction.

``rotor-monitor figures OUTDIR`` calls :func:`make_all`, which writes PNG plots, CSV data
and ``summary.md`` (the paper's claims next to this model's converged values).
"""

from __future__ import annotations

import os
import sys
from typing import Dict, List, Optional, TextIO

import numpy as np

from rotor_monitor.core import analytic as an
from rotor_monitor.core.boundary import simulated_critical_speed, simulated_rolling_mu
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.simulate import Simulator
from rotor_monitor.core.steady import classify, tau_rel_threshold
from rotor_monitor.core.sweep import grid, Progress, read_csv, run_points, write_csv
from scipy.optimize import brentq

#: The six figure cases of docs/model.md (γ = 0.05): (figure, Ω, μ, regime the paper reports).
FIGURE_CASES = [
    (2, 0.2, 0.2, 'pure rolling (τ_rel = 1)'),
    (3, 0.8, 0.3, 'pure rolling'),
    (4, 0.9, 0.16, 'continuous crossing (τ_rel = 0)'),
    (5, 0.8, 0.16, 'continuous crossing'),
    (6, 0.4, 0.2, 'grazing–sliding stick–slip, τ_rel = 0.6478'),
    (7, 0.9, 0.2, 'grazing–sliding stick–slip'),
]
GAMMAS = (0.0, 0.05, 0.12)
REGIME_COLORS = {
    Regime.NO_CONTACT.value: '#dddddd',
    Regime.INTERMITTENT_RUB.value: '#9e9ac8',
    Regime.FORWARD_RUB.value: '#a6cee3',
    Regime.PURE_ROLLING.value: '#33a02c',
    Regime.STICK_SLIP.value: '#fdbf6f',
    Regime.CONTINUOUS_CROSSING.value: '#1f78b4',
    Regime.BACKWARD_SLIP.value: '#e31a1c',
    Regime.UNDETERMINED.value: '#000000',
}


def _plt():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    plt.rcParams.update({'figure.dpi': 120, 'font.size': 10, 'axes.grid': True,
                         'grid.alpha': 0.3})
    return plt


def _say(stream: Optional[TextIO], text: str) -> None:
    if stream is not None:
        stream.write(text + '\n')
        stream.flush()


def rolling_mu_at(omega: float, p: RotorParams) -> float:
    """Analytic μ at which Ω_c(μ) = omega (the rolling boundary at a finite speed)."""
    lim = float(an.mu_lim(p.beta, p.zeta, p.gamma))

    def f(mu: float) -> float:
        return float(an.critical_speed(mu, p.beta, p.zeta, p.gamma, p.r0, p.rd)) - omega

    return brentq(f, lim + 1e-12, 5.0, xtol=1e-14)


#: Every file :func:`make_all` writes into its folder (see :func:`output_files`).
OUTPUT_FILES = ('figure_cases.csv', 'figure_cases.png', 'threshold_fig6.csv',
                'limit_friction.csv', 'fig9_tau_rel.csv', 'fig9_tau_rel.png',
                'fig10_regime_map.csv', 'fig10_regime_map.png', 'fig11_critical_speed.csv',
                'fig11_critical_speed.png', 'summary.md')


def output_files(quick: bool = False) -> List[str]:
    """Return the names of the files :func:`make_all` writes (quick: no limit_friction.csv)."""
    return [f for f in OUTPUT_FILES if not (quick and f == 'limit_friction.csv')]


def _file(outdir: str, name: str) -> str:
    # The CLI refuses an OUTDIR holding any of OUTPUT_FILES; a file not declared there
    # would be overwritten unchecked, so writing one is a bug.
    if name not in OUTPUT_FILES:
        raise AssertionError(f'{name} is not in figures.OUTPUT_FILES')
    return os.path.join(outdir, name)


def figure_cases(outdir: str, base: RotorParams, stream: Optional[TextIO],
                 bars: Optional[TextIO] = None) -> List[Dict]:
    """Regime and τ_rel of the six figure cases, converged in the tolerance; orbit plots."""
    rows = []
    prog = Progress(len(FIGURE_CASES), '  cases  ', bars)
    for fig, om, mu, claim in FIGURE_CASES:
        p = base.replace(omega=om, mu=mu, gamma=0.05)
        r10 = classify(p, rtol=1e-10, atol=1e-12, tol=1e-9)
        r12 = classify(p, rtol=1e-12, atol=1e-14, tol=1e-10)
        rows.append({'figure': fig, 'omega': om, 'mu': mu, 'paper': claim,
                     'regime': r12.regime, 'tau_rel': r12.tau_rel,
                     'tau_rel_rtol1e10': r10.tau_rel,
                     'tau_rel_change': abs(r12.tau_rel - r10.tau_rel),
                     'whirl_frequency': r12.whirl_frequency, 'mean_radius': r12.mean_radius,
                     'r_min': r12.r_min, 'r_max': r12.r_max, 'period': r12.period,
                     'crossings': r12.crossings, 'converged': r12.converged,
                     'omega_c': r12.omega_c})
        prog.update()
        _say(stream, f'  Fig. {fig}: Ω = {om}, μ = {mu}: {r12.regime}, '
                     f'τ_rel = {r12.tau_rel:.7f} (paper: {claim})')
    with open(_file(outdir, 'figure_cases.csv'), 'w', encoding='utf-8') as fh:
        keys = list(rows[0])
        fh.write(','.join(keys) + '\n')
        for r in rows:
            fh.write(','.join(f'"{v}"' if isinstance(v, str) else f'{v}' for v in r.values())
                     + '\n')
    plot_cases(outdir, base)
    return rows


def plot_cases(outdir: str, base: RotorParams) -> None:
    """Orbits and V_rel / Lie-derivative histories of the six cases (paper Figs. 2–7)."""
    plt = _plt()
    fig, axes = plt.subplots(3, 4, figsize=(16, 11))
    for k, (num, om, mu, claim) in enumerate(FIGURE_CASES):
        p = base.replace(omega=om, mu=mu, gamma=0.05)
        sim = Simulator(p, rtol=1e-10)
        sim.run_until(1500.0)
        last = sim.last_period
        period = last.period[0] if last is not None else 10.0
        # The orbit over three whirl revolutions, the time history over two periods.
        whirl = abs(last.whirl_speed[0]) if last is not None else 1.0
        n_orbit = int(np.ceil(3 * 2 * np.pi / whirl / period)) * 2000
        tr = sim.advance(n_orbit, period / 2000)
        ax = axes[k // 2, 2 * (k % 2)]
        ang = np.linspace(0, 2 * np.pi, 400)
        ax.plot(p.r0 * np.cos(ang), p.r0 * np.sin(ang), 'k-', lw=1.5, label='clearance R0')
        stick = tr.mode == Mode.STICK
        ax.plot(np.where(stick, np.nan, tr.x), np.where(stick, np.nan, tr.y), '-',
                color='#1f78b4', lw=1.2, label='slip')
        ax.plot(np.where(stick, tr.x, np.nan), np.where(stick, tr.y, np.nan), '-',
                color='#33a02c', lw=2.0, label='pure rolling (on Σs)')
        ax.set_aspect('equal')
        ax.set_xlabel('X = x/e')
        ax.set_ylabel('Y = y/e')
        ax.set_title(f'Fig. {num}: Ω = {om}, μ = {mu}')
        ax.legend(loc='upper right', fontsize=7)
        ax2 = axes[k // 2, 2 * (k % 2) + 1]
        two = slice(0, 4000)  # two relative-angle periods
        stick = stick[two]
        x = np.stack([tr.r, tr.dr, tr.phi, tr.dphi, tr.theta], axis=-1)[two]
        t = tr.tau[two] - tr.tau[0]
        ax2.plot(t, tr.vrel[two], color='k', lw=1.2, label='V_rel')
        ax2.plot(t, an.lf1h(x, p), color='#e31a1c', lw=1, label='L_F1 H')
        ax2.plot(t, an.lf2h(x, p), color='#ff7f00', lw=1, label='L_F2 H')
        ax2.fill_between(t, 0, 1, where=stick, color='#33a02c', alpha=0.2,
                         transform=ax2.get_xaxis_transform(), label='on Σs')
        ax2.axhline(0, color='grey', lw=0.8)
        ax2.set_xlabel('τ − τ0')
        ax2.set_ylabel('V_rel, L_F H')
        ax2.set_title(f'steady: τ_rel = {sim.tau_rel_last_period:.4f}')
        ax2.legend(loc='upper right', fontsize=7)
    fig.suptitle('Figure cases of Lu et al. (2024), γ = 0.05, β = 0.04, ζ = 0.05, '
                 'R0 = 1.05, Rd = 21 — exact Filippov simulation')
    fig.tight_layout()
    fig.savefig(_file(outdir, 'figure_cases.png'))
    plt.close(fig)


def threshold_study(outdir: str, base: RotorParams) -> List[tuple]:
    """Compute what a |V_rel| < ε threshold would report as τ_rel at the Fig. 6 case."""
    p = base.replace(omega=0.4, mu=0.2, gamma=0.05)
    eps = np.array([1e-6, 1e-4, 1e-3, 3e-3, 1e-2, 1.2e-2, 1.5e-2, 2e-2, 5e-2, 1e-1])
    vals = tau_rel_threshold(p, eps)
    with open(_file(outdir, 'threshold_fig6.csv'), 'w', encoding='utf-8') as fh:
        fh.write('vrel_threshold,vrel_threshold_over_omega_rd,tau_rel_threshold\n')
        for e, v in zip(eps, vals):
            fh.write(f'{e:.6g},{e / (p.omega * p.rd):.6g},{v:.7f}\n')
    return list(zip(eps, vals))


def limit_friction(outdir: str, base: RotorParams, stream: Optional[TextIO],
                   bars: Optional[TextIO] = None) -> List[Dict]:
    """μ_lim (analytic) and the simulated rolling boundary μ_b(Ω) for Ω = 1, 10, 100."""
    rows = []
    prog = Progress(3 * len(GAMMAS), '  μ_lim  ', bars)
    for g in GAMMAS:
        p = base.replace(gamma=g)
        lim = float(an.mu_lim(p.beta, p.zeta, g))
        for om in (1.0, 10.0, 100.0):
            q = p.replace(omega=om)
            sim_mu = simulated_rolling_mu(q, lim, 0.6, 1e-7)
            rows.append({'gamma': g, 'mu_lim': lim, 'omega': om,
                         'mu_rolling_analytic': rolling_mu_at(om, q),
                         'mu_rolling_simulated': sim_mu})
            prog.update()
        _say(stream, f'  γ = {g}: μ_lim = {lim:.5f}; rolling boundary at Ω = 1: '
                     f'{rows[-3]["mu_rolling_simulated"]:.5f} (simulated), '
                     f'{rows[-3]["mu_rolling_analytic"]:.5f} (Eq. 19)')
    with open(_file(outdir, 'limit_friction.csv'), 'w', encoding='utf-8') as fh:
        fh.write('gamma,mu_lim,omega,mu_rolling_analytic,mu_rolling_simulated\n')
        for r in rows:
            fh.write(','.join(f'{v:.8g}' for v in r.values()) + '\n')
    return rows


def fig9(outdir: str, base: RotorParams, n: int, workers: Optional[int],
         stream: Optional[TextIO]) -> str:
    """τ_rel versus Ω at μ = 0.3 for γ = 0, 0.05, 0.12 (paper Fig. 9)."""
    omegas = np.linspace(0.03, 1.0, n)
    params = [base.replace(omega=float(o), mu=0.3, gamma=g) for g in GAMMAS for o in omegas]
    prog = Progress(len(params), '  Fig. 9 ', stream)
    res = run_points(params, workers=workers, progress=prog)
    path = _file(outdir, 'fig9_tau_rel.csv')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('gamma,omega,tau_rel,regime,whirl_frequency,mean_radius,converged,omega_c\n')
        for q, r in zip(params, res):
            fh.write(f'{q.gamma},{q.omega:.8g},{r.tau_rel:.8g},{r.regime},'
                     f'{r.whirl_frequency:.8g},{r.mean_radius:.8g},{int(r.converged)},'
                     f'{"" if r.omega_c is None else f"{r.omega_c:.8g}"}\n')
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5))
    colors = {0.0: 'k', 0.05: '#1f78b4', 0.12: '#e31a1c'}
    for g in GAMMAS:
        sel = [(q.omega, r) for q, r in zip(params, res) if q.gamma == g]
        om = np.array([s[0] for s in sel])
        tau = np.array([s[1].tau_rel for s in sel])
        backward = np.array([s[1].whirl_frequency < 0 for s in sel])
        ax.plot(om, np.where(backward, tau, np.nan), 'o-', ms=3, color=colors[g],
                label=f'γ = {g} (simulated, backward whirl)')
        oc = float(an.critical_speed(0.3, base.beta, base.zeta, g, base.r0, base.rd))
        ax.axvline(oc, color=colors[g], ls='--', lw=1,
                   label=f'Ω_c(μ = 0.3, γ = {g}) = {oc:.3f} (Eq. 19)')
    ax.set_xlabel('Ω = ω/ω2')
    ax.set_ylabel('τ_rel (fraction of the period on Σs)')
    ax.set_ylim(-0.02, 1.05)
    ax.set_title('Fig. 9: relative sliding time versus speed, μ = 0.3')
    ax.legend(fontsize=8, loc='lower left')
    fig.tight_layout()
    fig.savefig(_file(outdir, 'fig9_tau_rel.png'))
    plt.close(fig)
    return path


def _boundaries(omegas: np.ndarray, mus: np.ndarray, regime: np.ndarray):
    """μ_l(Ω), μ_u(Ω): lowest and highest μ of the stick–slip band in each column."""
    lo = np.full(len(omegas), np.nan)
    hi = np.full(len(omegas), np.nan)
    for j in range(len(omegas)):
        col = regime[:, j] == Regime.STICK_SLIP.value
        if col.any():
            lo[j] = mus[col].min()
            hi[j] = mus[col].max()
    return lo, hi


def fig10(outdir: str, base: RotorParams, n_omega: int, n_mu: int, workers: Optional[int],
          stream: Optional[TextIO], gamma: float = 0.05) -> str:
    """Ω–μ regime map with τ_rel, μ_l/μ_u and the analytic rolling boundary (Fig. 10)."""
    omegas = np.linspace(0.025, 1.0, n_omega)
    mus = np.linspace(0.01, 0.4, n_mu)
    pts = grid(base, omegas, mus, gamma=gamma, workers=workers,
               progress=Progress(n_omega * n_mu, '  Fig. 10', stream))
    path = _file(outdir, 'fig10_regime_map.csv')
    write_csv(path, pts)
    cols = read_csv(path)
    regime = cols['regime'].reshape(n_mu, n_omega)
    tau = cols['tau_rel'].reshape(n_mu, n_omega)
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(15, 6))
    from matplotlib.colors import ListedColormap
    names = [r for r in REGIME_COLORS if (regime == r).any()]
    idx = np.vectorize(names.index)(regime)
    cmap = ListedColormap([REGIME_COLORS[r] for r in names])
    do = omegas[1] - omegas[0]
    dm = mus[1] - mus[0]
    ext = (omegas[0] - do / 2, omegas[-1] + do / 2, mus[0] - dm / 2, mus[-1] + dm / 2)
    axes[0].imshow(idx, origin='lower', aspect='auto', extent=ext, cmap=cmap,
                   vmin=-0.5, vmax=len(names) - 0.5, interpolation='nearest')
    for r in names:
        axes[0].plot([], [], 's', color=REGIME_COLORS[r], ms=8, label=r.replace('_', ' '))
    im = axes[1].imshow(np.where(np.char.startswith(regime.astype(str), 'forward'), np.nan, tau),
                        origin='lower', aspect='auto', extent=ext, cmap='viridis', vmin=0,
                        vmax=1, interpolation='nearest')
    fig.colorbar(im, ax=axes[1], label='τ_rel')
    conv = cols['converged'].reshape(n_mu, n_omega) > 0
    og, mg = np.meshgrid(omegas, mus)
    if (~conv).any():
        axes[0].plot(og[~conv], mg[~conv], 'kx', ms=4, label='not converged (chaotic?)')
    lo, hi = _boundaries(omegas, mus, regime)
    mu_line = np.linspace(float(an.mu_lim(base.beta, base.zeta, gamma)) + 1e-4, 0.4, 400)
    oc = an.critical_speed(mu_line, base.beta, base.zeta, gamma, base.r0, base.rd)
    for ax in axes:
        ax.plot(omegas, lo, 'k.-', lw=1.2, ms=3, label='μ_l(Ω) (simulated)')
        ax.plot(omegas, hi, 'k^-', lw=1.2, ms=3, label='μ_u(Ω) (simulated)')
        ax.plot(oc, mu_line, '--', color='#d62728', lw=2,
                label='Ω_c(μ), Eq. 19 (no unbalance)')
        ax.axhline(float(an.mu_lim(base.beta, base.zeta, gamma)), color='m', ls=':',
                   label='μ_lim')
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
        ax.set_xlabel('Ω = ω/ω2')
        ax.set_ylabel('μ')
    axes[0].set_title(f'Fig. 10: steady regime (backward start), γ = {gamma}')
    axes[1].set_title('τ_rel of backward whirl (forward rub blank)')
    axes[0].legend(fontsize=7, loc='lower right', framealpha=0.9)
    fig.tight_layout()
    fig.savefig(_file(outdir, 'fig10_regime_map.png'))
    plt.close(fig)
    return path


def fig11(outdir: str, base: RotorParams, n_sim: int, stream: Optional[TextIO]) -> str:
    """Ω_c(μ) for γ = 0, 0.05, 0.12 with μ_lim and simulated boundary points (Fig. 11)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    colors = {0.0: 'k', 0.05: '#1f78b4', 0.12: '#e31a1c'}
    path = _file(outdir, 'fig11_critical_speed.csv')
    prog = Progress(len(GAMMAS) * n_sim, '  Fig. 11', stream)
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write('gamma,mu,omega_c_analytic,omega_c_simulated,mu_lim\n')
        for g in GAMMAS:
            lim = float(an.mu_lim(base.beta, base.zeta, g))
            mu = np.linspace(lim + 2e-3, 0.4, 300)
            oc = an.critical_speed(mu, base.beta, base.zeta, g, base.r0, base.rd)
            ax.plot(mu, oc, '-', color=colors[g], lw=1.5, label=f'Eq. 19, γ = {g}')
            ax.axvline(lim, color=colors[g], ls='--', lw=1,
                       label=f'μ_lim = 2ζ√(β+1) + γ = {lim:.3f}')
            pts = np.linspace(lim + 0.02, 0.4, n_sim)
            sims = []
            for m in pts:
                q = base.replace(mu=float(m), gamma=g)
                a = float(an.critical_speed(m, base.beta, base.zeta, g, base.r0, base.rd))
                s = simulated_critical_speed(q, 0.7 * a, 1.3 * a, 1e-6 * a)
                sims.append(s)
                fh.write(f'{g},{m:.8g},{a:.10g},{s:.10g},{lim:.10g}\n')
                prog.update()
            ax.plot(pts, sims, 'o', mfc='none', color=colors[g], ms=6,
                    label=f'simulated boundary, γ = {g}')
    ax.set_ylim(0, 1.0)
    ax.set_xlim(0.08, 0.4)
    ax.set_xlabel('μ')
    ax.set_ylabel('Ω_c = ω_c/ω2')
    ax.set_title('Fig. 11: critical speed of continuous pure rolling')
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(_file(outdir, 'fig11_critical_speed.png'))
    plt.close(fig)
    return path


def make_all(outdir: str, base: Optional[RotorParams] = None, quick: bool = False,
             workers: Optional[int] = None, stream: Optional[TextIO] = sys.stderr,
             progress: bool = True) -> str:
    """
    Write every figure, its CSV and summary.md into outdir; return the summary path.

    Parameters
    ----------
    outdir : str
        Output folder (created).
    base : RotorParams, optional
        Base parameters (the paper's set by default).
    quick : bool
        Coarser grids (for tests): Fig. 10 on 15 × 10, Fig. 9 with 12 speeds.
    workers : int, optional
        Worker processes for the sweeps (all cores by default).
    stream : file-like, optional
        Log output.
    progress : bool
        Progress bars with rate and ETA on ``stream`` (drawn only on a terminal).

    """
    base = base or RotorParams()
    bars = stream if progress else None
    os.makedirs(outdir, exist_ok=True)
    _say(stream, 'Figure cases (Figs. 2–7):')
    cases = figure_cases(outdir, base, stream, bars)
    thr = threshold_study(outdir, base)
    _say(stream, 'Limit friction coefficients:')
    lims = limit_friction(outdir, base, stream, bars) if not quick else []
    fig9(outdir, base, 12 if quick else 60, workers, bars)
    fig10(outdir, base, 15 if quick else 60, 10 if quick else 40, workers, bars)
    fig11(outdir, base, 2 if quick else 6, bars)
    path = _file(outdir, 'summary.md')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(summary_markdown(cases, thr, lims))
    _say(stream, f'wrote {outdir}/: figure_cases.png, fig9_tau_rel.png, '
                 f'fig10_regime_map.png, fig11_critical_speed.png, CSV files, summary.md')
    return path


def summary_markdown(cases: List[Dict], thr: List[tuple], lims: List[Dict]) -> str:
    """Put the paper's claims next to this model's converged values, as Markdown."""
    out = ['# Paper results next to rotor_monitor\n',
           'Exact event-driven Filippov simulation of the model in docs/model.md, backward start '
           'on Σs at the rolling radius, τ_rel from located events (rtol 1e-12; the change '
           'from rtol 1e-10 is shown).\n',
           "| Fig. | Ω | μ | paper | this model | τ_rel | Δ(rtol) | mean φ' | R range |",
           '|---|---|---|---|---|---|---|---|---|']
    for c in cases:
        out.append(f"| {c['figure']} | {c['omega']} | {c['mu']} | {c['paper']} | "
                   f"{c['regime'].replace('_', ' ')} | {c['tau_rel']:.6f} | "
                   f"{c['tau_rel_change']:.1e} | {c['whirl_frequency']:.4f} | "
                   f"{c['r_min']:.3f}–{c['r_max']:.3f} |")
    out.append('\nA |V_rel| < ε threshold instead of exact events, Fig. 6 case '
               '(ε relative to Ω Rd = 8.4):\n')
    out.append('| ε | ε/(Ω Rd) | τ_rel by threshold |')
    out.append('|---|---|---|')
    for e, v in thr:
        out.append(f'| {e:.3g} | {e / 8.4:.2e} | {v:.4f} |')
    if lims:
        out.append('\nLimit friction coefficient (rolling possible above it):\n')
        out.append('| γ | μ_lim (analytic) | Ω | μ boundary, Eq. 19 | μ boundary, simulated |')
        out.append('|---|---|---|---|---|')
        for r in lims:
            out.append(f"| {r['gamma']} | {r['mu_lim']:.5f} | {r['omega']:g} | "
                       f"{r['mu_rolling_analytic']:.6f} | {r['mu_rolling_simulated']:.6f} |")
    return '\n'.join(out) + '\n'
