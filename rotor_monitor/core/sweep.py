"""Parameter sweeps of the steady state, in parallel over the local cores."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, fields
import math
import multiprocessing
import os
import sys
import time
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, TextIO

import numpy as np

from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.steady import classify, SteadyResult


class Progress:
    """
    A one-line text progress bar on a stream (stderr by default).

    Parameters
    ----------
    total : int
        Number of items.
    label : str
        Text before the bar.
    stream : file-like, optional
        Where to draw; nothing is drawn when None.

    """

    def __init__(self, total: int, label: str = '', stream: Optional[TextIO] = sys.stderr
                 ) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.stream = stream
        self.done = 0
        self.t0 = time.monotonic()
        self._last = -1.0

    def update(self, n: int = 1) -> None:
        """Advance by n items and redraw (at most 10 times a second)."""
        self.done += n
        now = time.monotonic()
        if self.stream is None or (now - self._last < 0.1 and self.done < self.total):
            return
        self._last = now
        frac = self.done / self.total
        width = 30
        bar = '#' * int(round(frac * width))
        el = now - self.t0
        eta = el / frac - el if frac > 0 else math.nan
        self.stream.write(f'\r{self.label} [{bar:<{width}}] {self.done}/{self.total} '
                          f'{el:5.1f} s (eta {eta:4.1f} s)')
        if self.done >= self.total:
            self.stream.write('\n')
        self.stream.flush()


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


def run_points(params: Sequence[RotorParams], start: str = 'backward', tol: float = 1e-6,
               max_time: float = 20000.0, workers: Optional[int] = None,
               progress: Optional[Progress] = None) -> List[SteadyResult]:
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
        # fork keeps the compiled engine of the parent and skips the interpreter start-up
        # (and the ROS wheels' re-exec hook); spawn is the portable fallback.
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context('fork' if 'fork' in methods else 'spawn')
        chunk = max(1, len(jobs) // (workers * 16))
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as ex:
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
    with open(path, encoding='utf-8') as fh:
        head = fh.readline().strip().split(',')
        rows = [line.rstrip('\n').split(',') for line in fh if line.strip()]
    cols: Dict[str, np.ndarray] = {}
    for i, name in enumerate(head):
        vals = [r[i] for r in rows]
        try:
            cols[name] = np.array([float(v) if v != '' else np.nan for v in vals])
        except ValueError:
            cols[name] = np.array(vals)
    return cols
