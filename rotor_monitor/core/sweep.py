"""
Parameter sweeps of the steady state: serially, on a local process pool, or on Dask.

:func:`run_sweep` classifies every point of a :class:`SweepSpec` grid (any of Ω, μ, γ, β,
ζ, R0, Rd as axes) in chunks of points, one task per chunk, so that the start-up of each
worker (loading the compiled engine, ~1 s; ~10 s on a machine that compiles it first) is
paid once and not per point.  Rows are written as chunks complete — to a Parquet folder
of parts (each part written atomically) or to a CSV file — so that an interrupted sweep
is resumed where it stopped: points already in the output are not computed again.
A point whose integration fails is a row of its own (its regime the failure kind, see
:func:`rotor_monitor.core.sweep_spec.classify_chunk`) and the sweep goes on.

Backends: one process (``workers=1``), the local process pool (default), a local Dask
cluster (``scheduler='local'``) or an existing one (``scheduler='tcp://HOST:8786'``).
The rows do not depend on the backend (the same compiled code classifies each point).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
import csv
from dataclasses import dataclass, fields
import math
import sys
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, TextIO

import numpy as np

from rotor_monitor.core import defaults
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.steady import classify, SteadyResult
from rotor_monitor.core.sweep_backends import (_chunks, _dask, _dask_client, _dask_workers,
                                               _fork_context, _pool, _serial, default_workers)
from rotor_monitor.core.sweep_output import _done_points, SweepWriter
from rotor_monitor.core.sweep_spec import SweepSpec


class Progress:
    """
    A progress bar with rate and ETA (tqdm) on a terminal, nothing elsewhere.

    Parameters
    ----------
    total : int
        Number of items.
    label : str
        Text before the bar.
    stream : file-like, optional
        Where to draw; nothing is drawn when None or when it is not a terminal.
    initial : int
        Items already done (a resumed sweep).

    """

    def __init__(self, total: int, label: str = '', stream: Optional[TextIO] = sys.stderr,
                 initial: int = 0) -> None:
        self.total = max(int(total), 1)
        self.done = int(initial)
        self._bar = None
        isatty = getattr(stream, 'isatty', None)
        if stream is not None and isatty is not None and isatty():
            from tqdm import tqdm
            self._bar = tqdm(total=self.total, initial=self.done, desc=label.strip(),
                             file=stream, unit='pt', dynamic_ncols=True, smoothing=0.05)

    def update(self, n: int = 1) -> None:
        """Advance by n items."""
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
            if self.done >= self.total:
                self.close()

    def close(self) -> None:
        """Finish the bar (a no-op when nothing is drawn)."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


@dataclass
class SweepPoint:
    """One point of a sweep: its parameters and steady result."""

    omega: float
    mu: float
    gamma: float
    result: SteadyResult


def _classify_one(args) -> Dict[str, Any]:
    params, start, tol, max_time = args
    r = classify(params, start=start, tol=tol, max_time=max_time)
    return r.as_dict()


def run_points(params: Sequence[RotorParams], start: str = 'backward',
               tol: float = defaults.STEADY_TOL, max_time: float = defaults.MAX_TIME,
               workers: Optional[int] = None, progress: Optional[Progress] = None
               ) -> List[SteadyResult]:
    """
    Classify many parameter points, in parallel processes when workers > 1.

    Parameters
    ----------
    params : sequence of RotorParams
        The points.
    start, tol, max_time
        As for :func:`rotor_monitor.core.steady.classify`.
    workers : int, optional
        Worker processes (default: all cores available to this process; 1 runs serially).
    progress : Progress, optional
        Progress bar to advance.

    Returns
    -------
    list of SteadyResult
        In the order of ``params``.

    """
    jobs = [(p, start, tol, max_time) for p in params]
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    out: List[Dict[str, Any]] = []
    if workers == 1 or len(jobs) < 2:
        for j in jobs:
            out.append(_classify_one(j))
            if progress:
                progress.update()
    else:
        chunk = max(1, len(jobs) // (workers * 16))
        with ProcessPoolExecutor(max_workers=workers, mp_context=_fork_context()) as ex:
            for d in ex.map(_classify_one, jobs, chunksize=chunk):
                out.append(d)
                if progress:
                    progress.update()
    names = {f.name for f in fields(SteadyResult)}
    return [SteadyResult(**{k: v for k, v in d.items() if k in names}) for d in out]


def grid(base: RotorParams, omegas: Iterable[float], mus: Iterable[float],
         gamma: Optional[float] = None, **kw) -> List[SweepPoint]:
    """Classify every point of an Ω × μ mesh (Ω varies fastest) around base parameters."""
    g = base.gamma if gamma is None else gamma
    pts = [(float(o), float(m)) for m in mus for o in omegas]
    params = [base.replace(omega=o, mu=m, gamma=g) for o, m in pts]
    res = run_points(params, **kw)
    return [SweepPoint(o, m, g, r) for (o, m), r in zip(pts, res)]


CSV_COLUMNS = ('omega', 'mu', 'gamma', 'regime', 'tau_rel', 'whirl_frequency', 'mean_radius',
               'r_min', 'r_max', 'contact_fraction', 'period', 'crossings', 'converged',
               'omega_c', 'mu_lim', 'start')


def write_csv(path: str, points: Sequence[SweepPoint],
              fmt: Callable[[Any], str] = lambda v: '' if v is None else repr(v)) -> None:
    """Write sweep points as CSV (one row per point, columns ``CSV_COLUMNS``)."""
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(','.join(CSV_COLUMNS) + '\n')
        for pt in points:
            d = pt.result.as_dict()
            d.update(omega=pt.omega, mu=pt.mu, gamma=pt.gamma)
            row = []
            for c in CSV_COLUMNS:
                v = d[c]
                if isinstance(v, float):
                    row.append(f'{v:.10g}')
                elif isinstance(v, bool):
                    row.append('1' if v else '0')
                else:
                    row.append(fmt(v) if v is None else str(v))
            fh.write(','.join(row) + '\n')


def read_csv(path: str) -> Dict[str, np.ndarray]:
    """Read a sweep CSV back into column arrays (numbers as float, text as str)."""
    with open(path, encoding='utf-8', newline='') as fh:
        reader = csv.reader(fh)
        head = next(reader)
        rows = [r for r in reader if r]
    cols: Dict[str, np.ndarray] = {}
    for i, name in enumerate(head):
        vals = [r[i] for r in rows]
        try:
            cols[name] = np.array([float(v) if v != '' else np.nan for v in vals])
        except ValueError:
            cols[name] = np.array(vals)
    return cols


# --- Sweeps over any axes, chunked, streamed and resumable ----------------------------

def run_sweep(spec: SweepSpec, output: Optional[str] = None, workers: Optional[int] = None,
              scheduler: Optional[str] = None, chunk_size: Optional[int] = None,
              quiet: bool = True, connect_timeout: float = 10.0, client=None,
              collect: bool = True) -> List[Dict[str, Any]]:
    """
    Classify every point of a sweep, streaming rows to ``output`` as chunks complete.

    Parameters
    ----------
    spec : SweepSpec
        The grid and settings.
    output : str, optional
        ``.parquet`` (folder of parts) or ``.csv``; an existing output of the same sweep
        is resumed (its points are skipped), one of another sweep is refused.
    workers : int, optional
        Local processes (default: all cores; 1: serial in this process); with
        ``scheduler='local'`` the workers of the local Dask cluster.
    scheduler : str, optional
        ``'local'`` or a Dask scheduler address (``tcp://HOST:8786``).
    chunk_size : int, optional
        Points per task (default: about 8 tasks per worker, at most 64 points).
    quiet : bool
        No progress bar (it is drawn only on a terminal anyway).
    connect_timeout : float
        Seconds to reach a remote scheduler.
    client : distributed.Client, optional
        An existing Dask client to use instead of ``scheduler``.
    collect : bool
        Return all rows (False: return [] and keep memory flat for huge sweeps).

    Returns
    -------
    list of dict
        The rows (``ROW_COLUMNS``), sorted by grid point, resumed ones included.

    Raises
    ------
    SweepOutputError
        The output holds another sweep or is not a sweep output.
    SchedulerError
        The scheduler cannot be reached.

    """
    n = len(spec)
    for i in (0, n - 1):
        spec.params(i)  # validates the corners early (each point is validated again)
    writer = SweepWriter(output) if output else None
    done = _done_points(spec, writer.existing()) if writer else {}
    todo = [i for i in range(n) if i not in done]
    rows = dict(done) if collect else {}
    own = None
    if client is None and scheduler is not None:
        client, own = _dask_client(scheduler, workers, connect_timeout)
        own = (client, own)
    try:
        if client is not None:
            n_workers = _dask_workers(client)
        else:
            n_workers = default_workers() if workers is None else int(workers)
            if n_workers < 1:
                raise ValueError(f'workers must be >= 1, got {n_workers}')
        size = chunk_size or max(1, min(64, math.ceil(len(todo) / (8 * n_workers))))
        chunks = _chunks(todo, size)
        task = spec.as_task()
        if client is not None:
            results = _dask(task, chunks, client)
        elif n_workers == 1 or len(chunks) < 2:
            results = _serial(task, chunks)
        else:
            results = _pool(task, chunks, min(n_workers, len(chunks)))
        prog = Progress(n, 'sweep', None if quiet else sys.stderr, initial=len(done))
        try:
            for chunk_rows in results:
                if writer:
                    writer.write(chunk_rows)
                if collect:
                    rows.update((r['point'], r) for r in chunk_rows)
                prog.update(len(chunk_rows))
        finally:
            prog.close()
        if writer:
            writer.finish()
    finally:
        if own is not None:
            own[0].close()
            if own[1] is not None:
                own[1].close()
    return [rows[i] for i in sorted(rows)]
