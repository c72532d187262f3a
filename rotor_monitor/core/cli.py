"""
Command line of the core: ``rotor-monitor simulate|classify|critical-speed|sweep|figures``.

``record-sim`` and ``analyze`` (recorded data) are registered from
:mod:`rotor_monitor.bag.cli`.

Every model parameter has a flag with the paper's base set as default; ``--json`` gives
machine-readable output.  A bad value exits with status 2 and a one-line message that
names the flag.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import List, Optional

import numpy as np

from rotor_monitor.core import analytic as an
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.simulate import FilippovError, simulate
from rotor_monitor.core.steady import classify

_FLAG_OF = {'omega': '--omega', 'mu': '--mu', 'gamma': '--gamma', 'beta': '--beta',
            'zeta': '--zeta', 'r0': '--r0', 'rd': '--rd'}


class UsageError(Exception):
    """A bad command-line value; the message names the flag."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2
        self.exit(2, f'{self.prog}: error: {message}\n')


def _add_model(p: argparse.ArgumentParser, with_speed: bool = True) -> None:
    d = RotorParams()
    g = p.add_argument_group("model (nondimensional, MODEL.md; defaults: the paper's base set)")
    if with_speed:
        g.add_argument('--omega', type=float, default=d.omega, help='speed Ω = ω/ω2 (%(default)s)')
    g.add_argument('--mu', type=float, default=d.mu, help='friction coefficient μ (%(default)s)')
    g.add_argument('--gamma', type=float, default=d.gamma,
                   help='cross-coupling stiffness γ = Q_s/k_b (%(default)s)')
    g.add_argument('--beta', type=float, default=d.beta,
                   help='stiffness ratio β = k_s/k_b (%(default)s)')
    g.add_argument('--zeta', type=float, default=d.zeta, help='damping ratio ζ (%(default)s)')
    g.add_argument('--r0', type=float, default=d.r0, help='clearance R0 = r0/e (%(default)s)')
    g.add_argument('--rd', type=float, default=d.rd,
                   help='disk radius Rd = r_d/e (%(default)s, = 20 R0)')
    g.add_argument('--no-unbalance', action='store_true',
                   help='switch the unbalance forcing off (the analytic results neglect it)')


def _add_run(p: argparse.ArgumentParser) -> None:
    p.add_argument('--start', choices=('backward', 'forward'), default='backward',
                   help='initial state: backward on Σs at the rolling radius (default) or a '
                        'small forward orbit')
    p.add_argument('--rtol', type=float, default=1e-9, help='integrator rtol (%(default)s)')
    p.add_argument('--atol', type=float, default=1e-12, help='integrator atol (%(default)s)')


def _params(a: argparse.Namespace, **override) -> RotorParams:
    kw = {k: getattr(a, k) for k in _FLAG_OF if hasattr(a, k)}
    kw.update(override)
    try:
        return RotorParams(unbalance=not getattr(a, 'no_unbalance', False), **kw)
    except ValueError as err:
        text = str(err)
        if 'smaller than rd' in text:  # a combination: name both flags
            flag = '--r0/--rd'
        else:
            flag = _FLAG_OF.get(text.split(' ', 1)[0], '--' + text.split(' ', 1)[0])
        raise UsageError(f'{flag}: {text}') from None


def _positive(name: str, v: float) -> float:
    if not (math.isfinite(v) and v > 0):
        raise UsageError(f'{name}: must be a finite number > 0, got {v!r}')
    return v


def _out(a: argparse.Namespace, obj: dict, text: str) -> None:
    if a.json:
        print(json.dumps(obj, allow_nan=False, default=float))
    else:
        print(text)


def cmd_classify(a: argparse.Namespace) -> int:
    """Steady state of one point."""
    p = _params(a)
    _positive('--tol', a.tol)
    _positive('--max-time', a.max_time)
    r = classify(p, start=a.start, tol=a.tol, rtol=a.rtol, atol=a.atol, max_time=a.max_time)
    d = r.as_dict()
    d['params'] = p.as_dict()
    text = (f'regime: {r.regime}\ntau_rel: {r.tau_rel:.9f}\n'
            f'whirl_frequency (mean dphi/dtau): {r.whirl_frequency:.9f} '
            f'({"backward" if r.whirl_frequency < 0 else "forward"})\n'
            f'mean_radius: {r.mean_radius:.9f} (range {r.r_min:.6f} .. {r.r_max:.6f})\n'
            f'contact_fraction: {r.contact_fraction:.6f}\nperiod: {r.period}\n'
            f'converged: {r.converged} at tau = {r.tau_end:g}\n'
            f'omega_c: {r.omega_c}  mu_lim: {r.mu_lim:.6f}')
    _out(a, d, text)
    return 0


def cmd_critical(a: argparse.Namespace) -> int:
    """Analytic Ω_c (Eq. 19) and μ_lim."""
    p = _params(a, omega=0.0)
    oc = float(an.critical_speed(p.mu, p.beta, p.zeta, p.gamma, p.r0, p.rd))
    lim = float(an.mu_lim(p.beta, p.zeta, p.gamma))
    oc_v = None if math.isnan(oc) else oc
    d = {'omega_c': oc_v, 'mu_lim': lim, 'mu': p.mu, 'gamma': p.gamma, 'beta': p.beta,
         'zeta': p.zeta, 'r0': p.r0, 'rd': p.rd}
    if oc_v is None:
        text = (f'mu = {p.mu} <= mu_lim = {lim:.6f}: no continuous pure rolling at any speed')
    else:
        r = float(an.rolling_radius(oc, p.beta, p.r0, p.rd))
        d['rolling_radius_at_omega_c'] = r
        text = (f'omega_c: {oc:.9f}  (pure rolling holds for Omega >= omega_c, unbalance '
                f'neglected)\nmu_lim: {lim:.9f}\nrolling radius at omega_c: {r:.6f}')
    _out(a, d, text)
    return 0


def cmd_simulate(a: argparse.Namespace) -> int:
    """Trajectory and events to CSV or .npz."""
    p = _params(a)
    _positive('--t-end', a.t_end)
    _positive('--dt', a.dt)
    if not (math.isfinite(a.t_start) and 0 <= a.t_start < a.t_end):
        raise UsageError(f'--t-start: must be in [0, --t-end), got {a.t_start!r}')
    if a.t_end / a.dt > 5e7:
        raise UsageError(f'--dt: {a.t_end / a.dt:.3g} samples is more than 5e7')
    ext = os.path.splitext(a.output)[1].lower()
    if ext not in ('.csv', '.npz'):
        raise UsageError(f'--output: must end in .csv or .npz, got {a.output!r}')
    tr = simulate(p, a.t_end, a.dt, start=a.start, rtol=a.rtol, atol=a.atol,
                  t_start=a.t_start)
    cols = ('tau', 'x', 'y', 'r', 'dr', 'phi', 'dphi', 'theta', 'vrel', 'mode')
    ev = tr.events
    if ext == '.npz':
        np.savez_compressed(a.output, **{c: getattr(tr, c) for c in cols},
                            event_tau=ev.tau, event_kind=ev.kind, event_mode=ev.mode,
                            params=json.dumps(p.as_dict()))
        ev_path = a.output
    else:
        data = np.column_stack([getattr(tr, c) for c in cols])
        np.savetxt(a.output, data, delimiter=',', header=','.join(cols), comments='',
                   fmt=['%.12g'] * 9 + ['%d'])
        ev_path = os.path.splitext(a.output)[0] + '_events.csv'
        from rotor_monitor.core.modes import EventKind, Mode
        with open(ev_path, 'w', encoding='utf-8') as fh:
            fh.write('tau,kind,mode_after,x,y\n')
            for t, k, m, x, y in zip(ev.tau, ev.kind, ev.mode, ev.x, ev.y):
                fh.write(f'{t:.15g},{EventKind(int(k)).name.lower()},'
                         f'{Mode(int(m)).name.lower()},{x:.12g},{y:.12g}\n')
    d = {'output': a.output, 'events': ev_path, 'samples': len(tr), 'n_events': len(ev),
         'params': p.as_dict()}
    _out(a, d, f'wrote {len(tr)} samples to {a.output} and {len(ev)} events to {ev_path}')
    return 0


def _range(text: str, flag: str) -> np.ndarray:
    try:
        parts = [float(v) for v in text.split(':')]
    except ValueError:
        raise UsageError(f'{flag}: expected VALUE or START:STOP:COUNT, got {text!r}') from None
    if len(parts) == 1:
        return np.array(parts)
    if len(parts) != 3 or parts[2] < 1 or parts[2] != int(parts[2]) or not all(
            math.isfinite(v) for v in parts):
        raise UsageError(f'{flag}: expected VALUE or START:STOP:COUNT, got {text!r}')
    return np.linspace(parts[0], parts[1], int(parts[2]))


def cmd_sweep(a: argparse.Namespace) -> int:
    """Steady results on an Ω × μ grid (in parallel)."""
    from rotor_monitor.core.sweep import CSV_COLUMNS, grid, Progress, write_csv
    omegas = _range(a.omega, '--omega')
    mus = _range(a.mu, '--mu')
    base = _params(a, omega=float(omegas[0]), mu=float(mus[0]))
    for o in omegas:
        _params(a, omega=float(o), mu=float(mus[0]))
    for m in mus:
        _params(a, omega=float(omegas[0]), mu=float(m))
    if a.workers is not None and a.workers < 1:
        raise UsageError(f'--workers: must be >= 1, got {a.workers}')
    prog = Progress(len(omegas) * len(mus), 'sweep', None if a.quiet else sys.stderr)
    pts = grid(base, omegas, mus, start=a.start, tol=a.tol, workers=a.workers, progress=prog)
    if a.output:
        write_csv(a.output, pts)
    rows = []
    for pt in pts:
        d = pt.result.as_dict()
        d.update(omega=pt.omega, mu=pt.mu, gamma=pt.gamma)
        rows.append({k: d[k] for k in CSV_COLUMNS})
    lines = [f'{"omega":>8} {"mu":>8} {"regime":>20} {"tau_rel":>10} {"whirl":>9}']
    for r in rows:
        lines.append(f'{r["omega"]:8.4f} {r["mu"]:8.4f} {r["regime"]:>20} '
                     f'{r["tau_rel"]:10.6f} {r["whirl_frequency"]:9.5f}')
    _out(a, {'points': rows, 'output': a.output}, '\n'.join(lines))
    return 0


def cmd_figures(a: argparse.Namespace) -> int:
    """All reproduction figures into OUTDIR."""
    from rotor_monitor.core.figures import make_all
    if a.workers is not None and a.workers < 1:
        raise UsageError(f'--workers: must be >= 1, got {a.workers}')
    path = make_all(a.outdir, quick=a.quick, workers=a.workers)
    _out(a, {'outdir': a.outdir, 'summary': path}, f'summary: {path}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``rotor-monitor``."""
    top = _Parser(prog='rotor-monitor', description=__doc__.split('\n')[0])
    sub = top.add_subparsers(dest='command', required=True, parser_class=_Parser)

    p = sub.add_parser('classify', help='steady regime, τ_rel, whirl, radius of one point')
    _add_model(p)
    _add_run(p)
    p.add_argument('--tol', type=float, default=1e-6, help='steady-state tolerance')
    p.add_argument('--max-time', type=float, default=20000.0, help='τ budget')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_classify)

    p = sub.add_parser('critical-speed', help='analytic Ω_c (Eq. 19) and μ_lim')
    _add_model(p, with_speed=False)
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_critical)

    p = sub.add_parser('simulate', help='write the trajectory and events to CSV or .npz')
    _add_model(p)
    _add_run(p)
    p.add_argument('--t-end', type=float, default=200.0, help='end time τ (%(default)s)')
    p.add_argument('--dt', type=float, default=0.01, help='sample interval (%(default)s)')
    p.add_argument('--t-start', type=float, default=0.0,
                   help='discard samples before this τ (transient)')
    p.add_argument('-o', '--output', default='trajectory.csv',
                   help='output file, .csv (plus _events.csv) or .npz')
    p.add_argument('--json', action='store_true', help='print a JSON summary')
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser('sweep', help='steady results on an Ω × μ grid, in parallel')
    _add_model(p)
    p.set_defaults(omega='0.1:1:10', mu='0.3')
    for act in p._actions:
        if act.dest in ('omega', 'mu'):
            act.type = str
            act.help = f'{act.help.split(" (")[0]}: VALUE or START:STOP:COUNT'
    p.add_argument('--start', choices=('backward', 'forward'), default='backward')
    p.add_argument('--tol', type=float, default=1e-6, help='steady-state tolerance')
    p.add_argument('--workers', type=int, default=None, help='processes (default: all cores)')
    p.add_argument('-o', '--output', default=None, help='write the points to this CSV')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser('figures', help="reproduce the paper's figures into OUTDIR")
    p.add_argument('outdir')
    p.add_argument('--quick', action='store_true', help='coarse grids (a quick look)')
    p.add_argument('--workers', type=int, default=None, help='processes (default: all cores)')
    p.add_argument('--json', action='store_true', help='print a JSON summary')
    p.set_defaults(func=cmd_figures)

    from rotor_monitor.bag.cli import add_commands  # record-sim, analyze (recorded data)
    add_commands(sub)
    return top


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``rotor-monitor``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UsageError as err:
        sys.stderr.write(f'rotor-monitor {args.command}: error: {err}\n')
        return 2
    except FilippovError as err:
        sys.stderr.write(f'rotor-monitor {args.command}: {err}\n')
        return 1
    except KeyboardInterrupt:
        sys.stderr.write('\ninterrupted\n')
        return 130


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
