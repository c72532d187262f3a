"""
Command line: ``rotor-monitor classify|critical-speed|simulate|sweep|figures`` (the core).

``record-sim`` and ``analyze`` (recorded data) are registered from
:mod:`rotor_monitor.bag.commands`.

Every model parameter has a flag with the paper's base set as default; ``--json`` gives
machine-readable output.  The contract: exit status 0 on success; 2 with one line on
stderr that names the flag for a bad value (or an output that cannot be written); 1 with
one line when the integration itself fails (Zeno point, divergence) in ``classify`` or
``simulate`` (``sweep`` records such a point as a row and goes on).  Never a traceback.

Only what a verb needs is imported, and only when it runs: ``--help`` and
``critical-speed`` load neither numba nor scipy.integrate (``rotor-monitor --help`` starts
about as fast as ``python -c 'import numpy'``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from typing import Any, Dict, List, Optional
import warnings

from rotor_monitor.core import defaults
from rotor_monitor.core.cli_outputs import (cannot_write, check_writable, refuse_existing,
                                            UsageError, write_trajectory)
from rotor_monitor.core.one_line_parser import OneLineParser
from rotor_monitor.core.params import RotorParams

#: The model flags, in the order of the sweep axes.
_FLAG_OF = {'omega': '--omega', 'mu': '--mu', 'gamma': '--gamma', 'beta': '--beta',
            'zeta': '--zeta', 'r0': '--r0', 'rd': '--rd'}
_HELP_OF = {'omega': 'speed Ω = ω/ω2', 'mu': 'friction coefficient μ',
            'gamma': 'cross-coupling stiffness γ = Q_s/k_b', 'beta': 'stiffness ratio β = k_s/k_b',
            'zeta': 'damping ratio ζ', 'r0': 'clearance R0 = r0/e',
            'rd': 'disk radius Rd = r_d/e (default 20 R0)'}
_START_HELP = ('initial state: backward on Σs at the rolling radius (default) or a small '
               'forward orbit')
#: Most samples one ``simulate`` may write.
MAX_SAMPLES = 5e7
#: Largest sweep grid.
MAX_POINTS = 10_000_000


def _add_model(p: argparse.ArgumentParser, with_speed: bool = True, axes: bool = False
               ) -> None:
    d = RotorParams()
    title = "model (nondimensional, docs/model.md; defaults: the paper's base set)"
    if axes:
        title += '; each VALUE, START:STOP:COUNT or a comma list (grid axes)'
    g = p.add_argument_group(title)
    for name, flag in _FLAG_OF.items():
        if name == 'omega' and not with_speed:
            continue
        g.add_argument(flag, type=str if axes else float, default=getattr(d, name),
                       metavar='AXIS' if axes else 'X',
                       help=f'{_HELP_OF[name]} ({getattr(d, name):g})')
    g.add_argument('--no-unbalance', action='store_true',
                   help='switch the unbalance forcing off (the analytic results neglect it)')


def _add_run(p: argparse.ArgumentParser) -> None:
    p.add_argument('--start', choices=('backward', 'forward'), default='backward',
                   help=_START_HELP)
    p.add_argument('--rtol', type=float, default=defaults.RTOL,
                   help='integrator rtol, > 1e-14 (%(default)g)')
    p.add_argument('--atol', type=float, default=defaults.ATOL,
                   help='integrator atol, > 0 (%(default)g)')


def _add_steady(p: argparse.ArgumentParser) -> None:
    p.add_argument('--tol', type=float, default=defaults.STEADY_TOL,
                   help='steady-state tolerance, relative (%(default)g)')
    p.add_argument('--max-time', type=float, default=defaults.MAX_TIME,
                   help='τ budget of one classification (%(default)g)')


def _params(a: argparse.Namespace, **values: float) -> RotorParams:
    kw = {k: getattr(a, k) for k in _FLAG_OF if hasattr(a, k)}
    kw.update(values)
    try:
        return RotorParams(unbalance=not getattr(a, 'no_unbalance', False), **kw)
    except ValueError as err:
        text = str(err)
        if 'smaller than rd' in text:  # a combination: name both flags
            flag = '--r0/--rd'
        else:
            flag = _FLAG_OF.get(text.split(' ', 1)[0], '--' + text.split(' ', 1)[0])
        raise UsageError(f'{flag}: {text}') from None


def _positive(flag: str, v: float, lo: float = 0.0) -> float:
    if not (math.isfinite(v) and v > lo):
        raise UsageError(f'{flag}: must be a finite number > {lo:g}, got {v!r}')
    return v


def _check_run(a: argparse.Namespace) -> None:
    _positive('--rtol', a.rtol, 1e-14)
    _positive('--atol', a.atol)


def _check_steady(a: argparse.Namespace) -> None:
    _positive('--tol', a.tol)
    _positive('--max-time', a.max_time)


def _workers(a: argparse.Namespace) -> Optional[int]:
    if a.workers is not None and a.workers < 1:
        raise UsageError(f'--workers: must be >= 1, got {a.workers}')
    return a.workers


def _out(a: argparse.Namespace, obj: dict, text: str) -> None:
    if a.json:
        print(json.dumps(obj, allow_nan=False, default=_json_default))
    else:
        print(text)


def _json_default(v: Any) -> Any:
    """Encode numpy scalars; a non-finite number becomes null (JSON has no NaN)."""
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_or_none(d: Dict[str, Any]) -> Dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in d.items()}


def cmd_classify(a: argparse.Namespace) -> int:
    """Steady state of one point."""
    p = _params(a)
    _check_run(a)
    _check_steady(a)
    from rotor_monitor.core.steady import classify
    r = classify(p, start=a.start, tol=a.tol, rtol=a.rtol, atol=a.atol, max_time=a.max_time)
    d = _finite_or_none(r.as_dict())
    d['params'] = p.as_dict()
    text = (f'regime: {r.regime}\ntau_rel: {r.tau_rel:.9f}\n'
            f'whirl_frequency (mean dphi/dtau): {r.whirl_frequency:.9f} '
            f'({"backward" if r.whirl_frequency < 0 else "forward"})\n'
            f'mean_radius: {r.mean_radius:.9f} (range {r.r_min:.6f} .. {r.r_max:.6f})\n'
            f'contact_fraction: {r.contact_fraction:.6f}\nperiod: {r.period}\n'
            f'converged: {r.converged} at tau = {r.tau_end:g} ({r.criterion}: {r.reason})\n'
            f'omega_c: {r.omega_c}  mu_lim: {r.mu_lim:.6f}')
    _out(a, d, text)
    return 0


def cmd_critical(a: argparse.Namespace) -> int:
    """Analytic Ω_c (Eq. 19) and μ_lim."""
    p = _params(a, omega=0.0)
    from rotor_monitor.core import analytic as an
    oc = float(an.critical_speed(p.mu, p.beta, p.zeta, p.gamma, p.r0, p.rd))
    lim = float(an.mu_lim(p.beta, p.zeta, p.gamma))
    oc_v = None if not math.isfinite(oc) else oc
    d = {'omega_c': oc_v, 'mu_lim': lim, 'mu': p.mu, 'gamma': p.gamma, 'beta': p.beta,
         'zeta': p.zeta, 'r0': p.r0, 'rd': p.rd}
    if oc_v is None:
        text = (f'mu = {p.mu} <= mu_lim = {lim:.6f}: no continuous pure rolling at any speed')
    else:
        r = float(an.rolling_radius(oc, p.beta, p.r0, p.rd))
        d['rolling_radius_at_omega_c'] = r if math.isfinite(r) else None
        text = (f'omega_c: {oc:.9f}  (pure rolling holds for Omega >= omega_c, unbalance '
                f'neglected)\nmu_lim: {lim:.9f}\nrolling radius at omega_c: {r:.6f}')
    _out(a, d, text)
    return 0


def cmd_simulate(a: argparse.Namespace) -> int:
    """Trajectory and events to CSV or .npz."""
    p = _params(a)
    _check_run(a)
    _positive('--t-end', a.t_end)
    _positive('--dt', a.dt)
    if not (math.isfinite(a.t_start) and 0 <= a.t_start < a.t_end):
        raise UsageError(f'--t-start: must be in [0, --t-end), got {a.t_start!r}')
    if (a.t_end - a.t_start) / a.dt > MAX_SAMPLES:
        raise UsageError(f'--dt: {(a.t_end - a.t_start) / a.dt:.3g} samples is more than '
                         f'{MAX_SAMPLES:g}')
    ext = os.path.splitext(a.output)[1].lower()
    if ext not in ('.csv', '.npz'):
        raise UsageError(f'--output: must end in .csv or .npz, got {a.output!r}')
    check_writable('--output', a.output)
    ev_path = a.output if ext == '.npz' else os.path.splitext(a.output)[0] + '_events.csv'
    refuse_existing(a.output, '--output:')
    if ev_path != a.output:
        refuse_existing(ev_path, '--output: its events file')
    from rotor_monitor.core.simulate import simulate
    tr = simulate(p, a.t_end, a.dt, start=a.start, rtol=a.rtol, atol=a.atol,
                  t_start=a.t_start)
    try:
        write_trajectory(tr, p, a.output, ev_path)
    except OSError as err:  # e.g. a folder that refuses files (/proc), a full disk
        raise cannot_write('--output', a.output, err) from None
    ev = tr.events
    d = {'output': a.output, 'events': ev_path, 'samples': len(tr), 'n_events': len(ev),
         'params': p.as_dict()}
    _out(a, d, f'wrote {len(tr)} samples to {a.output} and {len(ev)} events to {ev_path}')
    return 0


def parse_axis(text: str, flag: str) -> List[float]:
    """
    Parse a sweep axis: VALUE, START:STOP:COUNT (inclusive, evenly spaced) or a,b,c.

    Raises
    ------
    UsageError
        Naming ``flag``, for anything else (and for non-finite numbers).

    """
    bad = UsageError(f'{flag}: expected VALUE, START:STOP:COUNT or a comma list, '
                     f'got {text!r}')
    try:
        if ':' in text:
            parts = [float(v) for v in text.split(':')]
            if len(parts) != 3 or not all(math.isfinite(v) for v in parts) or \
                    parts[2] < 1 or parts[2] != int(parts[2]) or parts[2] > MAX_POINTS:
                raise bad
            n = int(parts[2])
            lo, hi = parts[0], parts[1]
            return [lo] if n == 1 else [lo + (hi - lo) * i / (n - 1) for i in range(n)]
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise bad from None
    if not values or not all(math.isfinite(v) for v in values):
        raise bad
    return values


def cmd_sweep(a: argparse.Namespace) -> int:
    """Steady results on a grid of any of Ω, μ, γ, β, ζ, R0, Rd (in parallel)."""
    axes = {name: parse_axis(str(getattr(a, name)), flag) for name, flag in _FLAG_OF.items()}
    size = 1
    for v in axes.values():
        size *= len(v)
    if size > MAX_POINTS:
        raise UsageError(f'--omega ... --rd: {size} points is more than {MAX_POINTS}')
    firsts = {k: vs[0] for k, vs in axes.items()}
    for name, values in axes.items():  # every value of every axis, with the others' first
        for v in values:
            _params(a, **{**firsts, name: v})
    _check_steady(a)
    workers = _workers(a)
    if a.chunk_size is not None and a.chunk_size < 1:
        raise UsageError(f'--chunk-size: must be >= 1, got {a.chunk_size}')
    if a.output:
        if not a.output.endswith(('.csv', '.parquet')):
            raise UsageError(f'--output: must end in .csv or .parquet, got {a.output!r}')
        check_writable('--output', a.output)
    scheduler = a.scheduler
    if scheduler is not None and scheduler != 'local' and '://' not in scheduler:
        raise UsageError(f'--scheduler: expected local or an address such as '
                         f'tcp://HOST:8786, got {scheduler!r}')
    from rotor_monitor.core import sweep as sw
    from rotor_monitor.core.sweep_backends import SchedulerError
    from rotor_monitor.core.sweep_output import SweepOutputError
    from rotor_monitor.core.sweep_spec import SweepSpec
    spec = SweepSpec(base=_params(a, **firsts), axes={k: tuple(v) for k, v in axes.items()},
                     start=a.start, tol=a.tol, max_time=a.max_time)
    _positive('--connect-timeout', a.connect_timeout)
    quiet = a.quiet or a.json or not sys.stderr.isatty()
    collect = a.json or not a.output  # a sweep to a file keeps memory flat
    try:
        rows = sw.run_sweep(spec, output=a.output, workers=workers, scheduler=scheduler,
                            chunk_size=a.chunk_size, quiet=quiet,
                            connect_timeout=a.connect_timeout, collect=collect)
    except SweepOutputError as err:
        raise UsageError(f'--output: {err}') from None
    except SchedulerError as err:
        raise UsageError(f'--scheduler: {err}') from None
    except OSError as err:  # e.g. a folder that refuses files (/proc), a full disk
        if not a.output:
            raise
        raise cannot_write('--output', a.output, err) from None
    if not collect:
        print(f'{len(spec)} points in {a.output}')
        return 0
    varied = [k for k, v in axes.items() if len(v) > 1] or ['omega']
    head = ' '.join(f'{k:>8}' for k in varied)
    lines = [f'{head} {"regime":>20} {"tau_rel":>10} {"whirl":>9} {"mean_R":>10} conv']
    for r in rows:
        vals = ' '.join(f'{r[k]:8.4g}' for k in varied)
        lines.append(f'{vals} {r["regime"]:>20} {r["tau_rel"]:10.6f} '
                     f'{r["whirl_frequency"]:9.5f} {r["mean_radius"]:10.5g} '
                     f'{"yes" if r["converged"] else "no"}')
    _out(a, {'points': [_finite_or_none(r) for r in rows], 'output': a.output},
         '\n'.join(lines))
    return 0


def cmd_figures(a: argparse.Namespace) -> int:
    """All reproduction figures into OUTDIR."""
    workers = _workers(a)
    if os.path.exists(a.outdir) and not os.path.isdir(a.outdir):
        raise UsageError(f'outdir: {a.outdir!r} exists and is not a folder')
    parent = os.path.dirname(os.path.abspath(a.outdir))
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise UsageError(f'outdir: cannot create {a.outdir!r} in {parent!r}')
    from rotor_monitor.core.figures import make_all, output_files
    if os.path.isdir(a.outdir):  # an empty or unrelated folder is fine
        for name in output_files(a.quick):
            refuse_existing(os.path.join(a.outdir, name), 'outdir: file')
    quiet = a.quiet or a.json or not sys.stderr.isatty()
    try:
        path = make_all(a.outdir, quick=a.quick, workers=workers,
                        stream=None if a.json else sys.stderr, progress=not quiet)
    except OSError as err:
        raise cannot_write('outdir', a.outdir, err) from None
    _out(a, {'outdir': a.outdir, 'summary': path}, f'summary: {path}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``rotor-monitor``."""
    top = OneLineParser(prog='rotor-monitor')
    sub = top.add_subparsers(dest='command', required=True, parser_class=OneLineParser,
                             metavar='VERB')

    p = sub.add_parser('classify', help='steady regime, τ_rel, whirl, radius of one point')
    _add_model(p)
    _add_run(p)
    _add_steady(p)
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

    p = sub.add_parser('sweep', help='steady results on a parameter grid, in parallel or on '
                                     'a Dask cluster')
    _add_model(p, axes=True)
    p.set_defaults(omega='0.1:1:10', mu='0.3')
    p.add_argument('--start', choices=('backward', 'forward'), default='backward',
                   help=_START_HELP + ', for every point')
    _add_steady(p)
    p.add_argument('--workers', type=int, default=None,
                   help='processes on this machine (default: all cores); with '
                        '--scheduler local, the workers of the local Dask cluster')
    p.add_argument('--scheduler', default=None, metavar='ADDRESS',
                   help='run on a Dask cluster: tcp://HOST:8786 (started with `dask '
                        'scheduler` and `dask worker`), or local for a local cluster')
    p.add_argument('--connect-timeout', type=float, default=10.0,
                   help='seconds to reach the scheduler (%(default)s)')
    p.add_argument('--chunk-size', type=int, default=None,
                   help='points per task (default: about 8 tasks per worker, <= 64)')
    p.add_argument('-o', '--output', default=None,
                   help='stream the rows to this .parquet (a folder of parts) or .csv as '
                        'they complete; an existing output of the same sweep is resumed')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress bar')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser('figures', help="reproduce the paper's figures into OUTDIR")
    p.add_argument('outdir', metavar='OUTDIR',
                   help='folder for the PNG figures, their CSV tables and summary.md '
                        '(created if missing; refused if it holds any of those files)')
    p.add_argument('--quick', action='store_true', help='coarse grids (a quick look)')
    p.add_argument('--workers', type=int, default=None, help='processes (default: all cores)')
    p.add_argument('-q', '--quiet', action='store_true', help='no progress bars')
    p.add_argument('--json', action='store_true', help='print a JSON summary')
    p.set_defaults(func=cmd_figures)

    from rotor_monitor.bag.commands import add_commands  # record-sim, analyze (recorded data)
    add_commands(sub)
    # Listed from the parsers themselves, so that a new verb cannot be left out.
    top.description = ('Friction-induced backward whirl of a rotor rubbing on its stator: '
                       'the exact Filippov model and the monitor on recorded data. Verbs: '
                       f'{", ".join(sub.choices)}; rotor-monitor VERB --help for each.')
    return top


def _one_line(text: str) -> str:
    return ' '.join(str(text).split())


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``rotor-monitor``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    # Overflow and invalid-value warnings of numpy would add lines to the one-line
    # contract; their results (inf, NaN) are checked and reported instead.
    warnings.simplefilter('ignore', RuntimeWarning)
    try:
        return int(args.func(args) or 0)
    except UsageError as err:
        sys.stderr.write(f'rotor-monitor {args.command}: error: {_one_line(err)}\n')
        return 2
    except KeyboardInterrupt:
        sys.stderr.write('\nrotor-monitor: interrupted\n')
        return 130
    except Exception as err:  # the contract: one line, never a traceback
        from rotor_monitor.core.simulate import FilippovError
        if isinstance(err, FilippovError):
            sys.stderr.write(f'rotor-monitor {args.command}: {_one_line(err)}\n')
            return 1
        if isinstance(err, (ValueError, OSError)):
            sys.stderr.write(f'rotor-monitor {args.command}: error: {_one_line(err)}\n')
            return 2
        if os.environ.get('ROTOR_MONITOR_DEBUG'):
            raise
        sys.stderr.write(f'rotor-monitor {args.command}: internal error: '
                         f'{type(err).__name__}: {_one_line(err)} (ROTOR_MONITOR_DEBUG=1 '
                         'shows the traceback)\n')
        return 1


if __name__ == '__main__':  # pragma: no cover
    # Run the imported module's main, not this __main__ copy's: the verbs of
    # rotor_monitor.bag raise rotor_monitor.core.cli.UsageError, which is another class
    # than __main__.UsageError (their errors were reported as internal errors).
    from rotor_monitor.core.cli import main as _main
    sys.exit(_main())
