"""
Parameter sweeps of the steady state: serially, on a local process pool, or on Dask.

:func:`run_sweep` classifies every point of a :class:`SweepSpec` grid (any of Ω, μ, γ, β,
ζ, R0, Rd as axes) in chunks of points, one task per chunk, so that the start-up of each
worker (loading the compiled engine, ~1 s; ~10 s on a machine that compiles it first) is
paid once and not per point.  Rows are written as chunks complete — to a Parquet folder
of parts (each part written atomically) or to a CSV file — so that an interrupted sweep
is resumed where it stopped: points already in the output are not computed again.

Backends: one process (``workers=1``), the local process pool (default), a local Dask
cluster (``scheduler='local'``) or an existing one (``scheduler='tcp://HOST:8786'``).
The rows do not depend on the backend (the same compiled code classifies each point).
"""

from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
import csv
from dataclasses import dataclass, field, fields
import math
import multiprocessing
import os
import sys
from typing import (Any, Callable, Dict, Iterable, Iterator, List, Optional, Sequence,
                    TextIO, Tuple)

import numpy as np

from rotor_monitor.core import defaults
from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.steady import classify, SteadyResult

#: Parameters that may be grid axes, in grid order (the first varies fastest).
AXES = ('omega', 'mu', 'gamma', 'beta', 'zeta', 'r0', 'rd')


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


def default_workers() -> int:
    """Return the number of worker processes: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _fork_context():
    # fork keeps the compiled engine of the parent and skips the interpreter start-up
    # (and the ROS wheels' re-exec hook); spawn is the portable fallback.
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context('fork' if 'fork' in methods else 'spawn')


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

class SweepOutputError(ValueError):
    """The output cannot be used: it holds another sweep or cannot be written."""


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached (or Dask is not installed)."""


#: Settings that identify a sweep besides its points (a resumed output must match them).
SETTINGS = ('unbalance', 'start', 'tol', 'max_time')
#: Columns of a sweep row: grid index, parameters, settings, then the steady result.
RESULT_FIELDS = tuple(f.name for f in fields(SteadyResult) if f.name != 'start')
ROW_COLUMNS = ('point',) + AXES + SETTINGS + RESULT_FIELDS
_BOOL = {'unbalance', 'converged'}
_INT = {'point', 'period_multiplicity'}
_STR = {'start', 'regime', 'criterion', 'reason'}


@dataclass(frozen=True)
class SweepSpec:
    """
    A grid of parameter points and the classification settings.

    Parameters
    ----------
    base : RotorParams
        Parameters of the axes not given, and the unbalance switch.
    axes : dict
        Values of each varied parameter (names from ``AXES``); the grid is their product,
        the first of ``AXES`` varying fastest (point index row-major from the last).
    start, tol, max_time
        As for :func:`rotor_monitor.core.steady.classify`.

    """

    base: RotorParams
    axes: Dict[str, Tuple[float, ...]] = field(default_factory=dict)
    start: str = 'backward'
    tol: float = defaults.STEADY_TOL
    max_time: float = defaults.MAX_TIME

    def __post_init__(self) -> None:
        unknown = set(self.axes) - set(AXES)
        if unknown:
            raise ValueError(f'sweep axes must be among {AXES}, got {sorted(unknown)}')
        full = {a: tuple(float(v) for v in self.axes.get(a, (getattr(self.base, a),)))
                for a in AXES}
        if any(len(v) == 0 for v in full.values()):
            raise ValueError('every sweep axis needs at least one value')
        object.__setattr__(self, 'axes', full)

    def __len__(self) -> int:
        return math.prod(len(v) for v in self.axes.values())

    def values(self, i: int) -> Dict[str, float]:
        """Return the parameter values of grid point i."""
        out = {}
        for a in AXES:
            vs = self.axes[a]
            i, j = divmod(i, len(vs))
            out[a] = vs[j]
        return out

    def params(self, i: int) -> RotorParams:
        """Return the RotorParams of grid point i (validated)."""
        return self.base.replace(**self.values(i))

    def settings(self) -> Dict[str, Any]:
        """Return the settings columns of every row."""
        return {'unbalance': bool(self.base.unbalance), 'start': self.start,
                'tol': float(self.tol), 'max_time': float(self.max_time)}

    def as_task(self) -> Dict[str, Any]:
        """Return a plain, picklable description for workers."""
        return {'base': self.base.as_dict(), 'axes': {a: list(v) for a, v in self.axes.items()},
                'start': self.start, 'tol': self.tol, 'max_time': self.max_time}

    @classmethod
    def from_task(cls, d: Dict[str, Any]) -> 'SweepSpec':
        """Rebuild from :meth:`as_task`."""
        return cls(RotorParams(**d['base']), {a: tuple(v) for a, v in d['axes'].items()},
                   d['start'], d['tol'], d['max_time'])


def classify_chunk(task: Dict[str, Any], points: Sequence[int]) -> List[Dict[str, Any]]:
    """
    Classify grid points of a sweep; the task function of every backend.

    Parameters
    ----------
    task : dict
        :meth:`SweepSpec.as_task`.
    points : sequence of int
        Grid indices.

    Returns
    -------
    list of dict
        One row (``ROW_COLUMNS``) per point.

    """
    spec = SweepSpec.from_task(task)
    rows = []
    for i in points:
        r = classify(spec.params(int(i)), start=spec.start, tol=spec.tol,
                     max_time=spec.max_time).as_dict()
        row = {'point': int(i), **spec.values(int(i)), **spec.settings()}
        row.update({k: r[k] for k in RESULT_FIELDS})
        rows.append(row)
    return rows


def warm_engine() -> str:
    """Load (or compile) the engine in this process; returns host:pid (a warm-up task)."""
    classify(RotorParams(), max_time=100.0)
    return f'{os.uname().nodename}:{os.getpid()}'


# --- Output: Parquet folder of parts, or CSV ------------------------------------------

def _arrow_schema():
    import pyarrow as pa
    types = []
    for c in ROW_COLUMNS:
        if c in _BOOL:
            t = pa.bool_()
        elif c in _INT:
            t = pa.int64()
        elif c in _STR:
            t = pa.string()
        else:
            t = pa.float64()
        types.append(pa.field(c, t))
    return pa.schema(types)


def _csv_value(v: Any) -> str:
    if v is None:
        return ''
    if isinstance(v, bool):
        return '1' if v else '0'
    if isinstance(v, float):
        return repr(v)  # exact round trip
    return str(v)


def _from_csv(c: str, s: str) -> Any:
    if c in _STR:
        return s
    if s == '':
        return None
    if c in _BOOL:
        return s == '1'
    if c in _INT:
        return int(s)
    return float(s)


class SweepWriter:
    """
    Streams sweep rows to ``path`` (.parquet: a folder of parts; .csv: one file).

    Rows already in the output are read by :meth:`existing`; each :meth:`write` adds a
    chunk durably (a Parquet part is written to a temporary name and renamed; the CSV is
    flushed and synced), so that a killed sweep loses at most the chunks in flight.
    """

    def __init__(self, path: str) -> None:
        self.path = path
        self.parquet = path.endswith('.parquet')
        if not (self.parquet or path.endswith('.csv')):
            raise SweepOutputError(f'must end in .parquet or .csv, got {path!r}')
        if self.parquet and os.path.exists(path) and not os.path.isdir(path):
            raise SweepOutputError(f'{path!r} exists and is not a Parquet folder')

    def existing(self) -> List[Dict[str, Any]]:
        """Rows already written (a CSV's half-written last line is dropped)."""
        if not os.path.exists(self.path):
            return []
        if self.parquet:
            import pyarrow.parquet as pq
            parts = sorted(f for f in os.listdir(self.path)
                           if f.startswith('part-') and f.endswith('.parquet'))
            rows: List[Dict[str, Any]] = []
            for f in parts:
                rows.extend(pq.read_table(os.path.join(self.path, f)).to_pylist())
            return rows
        with open(self.path, 'rb+') as fh:
            data = fh.read()
            if data and not data.endswith(b'\n'):
                cut = data.rfind(b'\n') + 1
                fh.truncate(cut)
                data = data[:cut]
        lines = data.decode('utf-8').splitlines()
        if not lines:
            return []
        reader = csv.reader(lines)
        head = next(reader)
        if tuple(head) != ROW_COLUMNS:
            raise SweepOutputError(f'{self.path!r} exists and is not a sweep of this version '
                                   '(other columns)')
        return [{c: _from_csv(c, s) for c, s in zip(head, r)} for r in reader if r]

    def write(self, rows: List[Dict[str, Any]]) -> None:
        """Append a chunk of rows durably."""
        if not rows:
            return
        if self.parquet:
            import pyarrow as pa
            import pyarrow.parquet as pq
            os.makedirs(self.path, exist_ok=True)
            first = min(r['point'] for r in rows)
            name = os.path.join(self.path, f'part-{first:012d}.parquet')
            tmp = os.path.join(self.path, f'.part-{first:012d}.{os.getpid()}.tmp')
            pq.write_table(pa.Table.from_pylist(rows, schema=_arrow_schema()), tmp)
            os.replace(tmp, name)
            return
        new = not os.path.exists(self.path) or os.path.getsize(self.path) == 0
        with open(self.path, 'a', encoding='utf-8', newline='') as fh:
            w = csv.writer(fh, lineterminator='\n')
            if new:
                w.writerow(ROW_COLUMNS)
            for r in rows:
                w.writerow([_csv_value(r[c]) for c in ROW_COLUMNS])
            fh.flush()
            os.fsync(fh.fileno())

    def finish(self) -> None:
        """Put a complete CSV in grid order (atomically; Parquet parts are in order)."""
        if self.parquet or not os.path.exists(self.path):
            return
        rows = sorted(self.existing(), key=lambda r: r['point'])
        tmp = f'{self.path}.{os.getpid()}.tmp'
        with open(tmp, 'w', encoding='utf-8', newline='') as fh:
            w = csv.writer(fh, lineterminator='\n')
            w.writerow(ROW_COLUMNS)
            for r in rows:
                w.writerow([_csv_value(r[c]) for c in ROW_COLUMNS])
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)


def read_sweep(path: str) -> List[Dict[str, Any]]:
    """Read the rows of a sweep output (.parquet folder or .csv), sorted by grid point."""
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    return sorted(SweepWriter(path).existing(), key=lambda r: r['point'])


def _done_points(spec: SweepSpec, rows: List[Dict[str, Any]]) -> Dict[int, Dict[str, Any]]:
    """Rows of this sweep by point; any row of another sweep refuses the output."""
    settings = spec.settings()
    done = {}
    for r in rows:
        i = r['point']
        if not (isinstance(i, int) and 0 <= i < len(spec)):
            raise SweepOutputError(f'holds another sweep (point {i} is off this grid); '
                                   'choose another output or remove it')
        want = {**spec.values(i), **settings}
        if any(r[k] != v for k, v in want.items()):
            raise SweepOutputError(f'holds another sweep (point {i} has other parameters or '
                                   'settings); choose another output or remove it')
        done[i] = r
    return done


# --- Backends -----------------------------------------------------------------------

def _chunks(todo: List[int], size: int) -> List[List[int]]:
    """
    Split the points into chunks of about ``size``, each a stride through the grid.

    Neighbouring grid points cost alike (an irregular region runs to the τ budget), so
    strided chunks spread the expensive points over all workers instead of leaving one
    worker with a chunk of them at the end.
    """
    n = max(1, math.ceil(len(todo) / size))
    return [todo[j::n] for j in range(n) if todo[j::n]]


def _serial(task, chunks) -> Iterator[List[Dict[str, Any]]]:
    for c in chunks:
        yield classify_chunk(task, c)


def _pool(task, chunks, workers: int) -> Iterator[List[Dict[str, Any]]]:
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=_fork_context())
    try:
        futures = [ex.submit(classify_chunk, task, c) for c in chunks]
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        # An interrupted sweep stops at once: queued chunks are dropped (the output keeps
        # what completed, and a rerun resumes from there).
        ex.shutdown(wait=False, cancel_futures=True)


def _dask_client(scheduler: str, workers: Optional[int], connect_timeout: float):
    try:
        from distributed import Client, LocalCluster
    except ImportError as err:  # pragma: no cover - a dependency
        raise SchedulerError(f'Dask is not installed ({err}); pip install "dask[distributed]"'
                             ) from None
    if scheduler == 'local':
        cluster = LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                               processes=True, dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout=connect_timeout), None
    except (OSError, TimeoutError, ValueError) as err:
        raise SchedulerError(f'cannot reach {scheduler} within {connect_timeout:g} s '
                             f'({type(err).__name__}: {err})') from None


def _dask(task, chunks, client) -> Iterator[List[Dict[str, Any]]]:
    from distributed import as_completed as dask_completed
    # Warm every worker once (load or compile the engine) before the chunks.
    addrs = list(client.scheduler_info()['workers'])
    warm = [client.submit(warm_engine, workers=[a], allow_other_workers=False, pure=False)
            for a in addrs]
    client.gather(warm)
    futures = [client.submit(classify_chunk, task, c, pure=False) for c in chunks]
    try:
        for fut in dask_completed(futures):
            yield fut.result()
            fut.release()
    finally:
        client.cancel(futures)


def _dask_workers(client) -> int:
    info = client.scheduler_info()['workers']
    return max(1, sum(int(w.get('nthreads', 1)) for w in info.values()))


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
