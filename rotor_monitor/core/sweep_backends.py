"""
The backends of a sweep: one process, the local process pool, or a Dask cluster.

Each yields the rows of one chunk of grid points as the chunk completes; the rows do not
depend on the backend (every one runs :func:`rotor_monitor.core.sweep_spec.classify_chunk`).
"""

from __future__ import annotations

from concurrent.futures import as_completed, ProcessPoolExecutor
import math
import multiprocessing
import os
from typing import Any, Dict, Iterator, List, Optional

from rotor_monitor.core.sweep_spec import classify_chunk, warm_engine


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


class SchedulerError(RuntimeError):
    """The Dask scheduler cannot be reached (or Dask is not installed)."""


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
