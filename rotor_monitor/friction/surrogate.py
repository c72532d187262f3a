"""
τ_rel(Ω, μ | γ, β, ζ, R0, Rd) from the exact core, computed lazily and cached.

Design (docs/friction.md)
-------------------------
The estimator needs, for an observed speed Ω, the whole curve μ ↦ τ_rel(Ω, μ) on its
μ grid.  One *column* is such a curve at one speed and one γ:

1. speeds are quantised to geometric bins of relative width ``omega_step`` (1 %): the
   column is computed at the bin centre, and every window of that bin uses it;
2. :func:`rotor_monitor.core.steady.classify` (backward start, unbalance on) runs on a
   coarse μ grid from 0.9 μ_c(Ω) (below which the unbalance-free analysis already rules
   backward whirl out) to ``mu_max``;
3. every interval whose two ends differ in class (no backward whirl / stick–slip / pure
   rolling) is bisected to ``mu_tol``: the band edges are root-found, not interpolated;
4. inside the stick–slip band, intervals whose midpoint departs from the chord by more
   than ``tau_tol`` are split (adaptive refinement); τ_rel is linear between samples.

A column costs 30–60 core runs of 5–15 ms.  :class:`TauRelSurrogate` computes columns in
one background thread (``background=True``, the detector's setting) so that a window
never waits for the core; ``background=False`` computes them on request (tests,
benchmarks).  Columns are cached for the life of the surrogate (one per machine), and
on disk with a :class:`~rotor_monitor.friction.column_cache.ColumnCache`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import queue
import threading
from typing import Dict, List, Optional, Tuple

import numpy as np

from rotor_monitor.core.params import RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.core.steady import classify
from rotor_monitor.friction.column_cache import ColumnCache
from rotor_monitor.friction.observations import critical_mu

#: Column classes: the core's regime from the backward start, reduced to what matters.
NO_BACKWARD, STICK_SLIP, ROLLING = 0, 1, 2

#: The core's steady-state criterion for the surrogate's runs: tol 1e-4 and irregular
#: motion judged from τ = 500 (only its regime class matters here).  On 24 columns (the
#: four machines of bench_friction, γ 0.02 and 0.08, Ω 0.3, 0.6, 1.0) tol 1e-4 gave the
#: same classes and edges as 1e-5 and τ_rel within 3.6e-5 (the detector's τ_rel error is
#: ~0.006 median), for 27 % less CPU (5.2 -> 3.8 s); both are cheaper than the defaults.
SURROGATE_STEADY = {'tol': 1e-4, 'stat_min_time': 500.0}


def regime_class(regime: str) -> int:
    """Class of a core regime: rolling, stick–slip or no (full-contact) backward whirl."""
    if regime == Regime.PURE_ROLLING.value:
        return ROLLING
    if regime == Regime.STICK_SLIP.value:
        return STICK_SLIP
    return NO_BACKWARD


@dataclass(frozen=True)
class SurrogateConfig:
    """
    Grid and tolerances of the τ_rel surrogate.

    Parameters
    ----------
    omega_step : float
        Relative width of a speed bin.
    mu_max : float
        Largest μ computed; above it the class of the last sample is assumed.
    coarse : int
        Coarse μ samples per column.
    mu_tol : float
        Width to which a change of class is bisected.
    tau_tol : float
        Largest departure of τ_rel from the chord between two samples before the interval
        is split.
    max_time : float
        ``classify`` time budget per run (τ); a run that does not settle is classified
        from its last periods.

    """

    omega_step: float = 0.01
    mu_max: float = 1.0
    coarse: int = 13
    mu_tol: float = 1e-3
    tau_tol: float = 3e-3
    max_time: float = 4000.0


@dataclass(frozen=True)
class TauRelColumn:
    """
    μ ↦ τ_rel at one speed and one γ, from core runs.

    Attributes
    ----------
    omega, gamma : float
        Speed (bin centre) and γ of the column.
    mu, tau : numpy.ndarray
        Sorted μ samples and the core's τ_rel there.
    cls : numpy.ndarray
        Class of every sample (NO_BACKWARD, STICK_SLIP, ROLLING).
    runs : int
        Core runs spent.

    """

    omega: float
    gamma: float
    mu: np.ndarray
    tau: np.ndarray
    cls: np.ndarray
    runs: int

    def evaluate(self, mu: np.ndarray) -> np.ndarray:
        """
        τ_rel of backward whirl at the μ values ``mu``; nan where none exists.

        Between two samples of the same class τ_rel is linear; between samples of
        different class (a bisected edge, ≤ ``mu_tol`` wide) the nearer sample decides.
        Below the first sample there is no backward whirl; above the last, its class.
        """
        mu = np.asarray(mu, dtype=float)
        j = np.clip(np.searchsorted(self.mu, mu, side='right'), 1, self.mu.size - 1)
        a, b = j - 1, j
        ma, mb = self.mu[a], self.mu[b]
        w = np.clip((mu - ma) / np.where(mb > ma, mb - ma, 1.0), 0.0, 1.0)
        same = self.cls[a] == self.cls[b]
        tau = np.where(same, (1 - w) * self.tau[a] + w * self.tau[b],
                       np.where(w < 0.5, self.tau[a], self.tau[b]))
        cls = np.where(same | (w < 0.5), self.cls[a], self.cls[b])
        cls = np.where(mu < self.mu[0], NO_BACKWARD, cls)
        cls = np.where(mu > self.mu[-1], self.cls[-1], cls)
        tau = np.where(mu > self.mu[-1], self.tau[-1], tau)
        return np.where(cls == NO_BACKWARD, np.nan, np.where(cls == ROLLING, 1.0, tau))

    def edges(self) -> Tuple[float, float]:
        """(lowest μ with backward whirl, lowest μ with pure rolling); nan if absent."""
        bw = self.mu[self.cls != NO_BACKWARD]
        roll = self.mu[self.cls == ROLLING]
        return (float(bw[0]) if bw.size else math.nan,
                float(roll[0]) if roll.size else math.nan)


def compute_column(machine: RotorParams, gamma: float, omega: float,
                   config: SurrogateConfig = SurrogateConfig()) -> TauRelColumn:
    """
    Compute one column with the exact core (coarse grid, bisected edges, refinement).

    Parameters
    ----------
    machine : RotorParams
        β, ζ, R0, Rd (μ, γ, Ω are set here; the unbalance flag is kept).
    gamma, omega : float
        γ and the speed of the column.
    config : SurrogateConfig
        Grid and tolerances.

    Returns
    -------
    TauRelColumn

    """
    samples: Dict[float, Tuple[int, float]] = {}

    def run(mu: float) -> Tuple[int, float]:
        if mu not in samples:
            res = classify(machine.replace(mu=float(mu), gamma=float(gamma),
                                           omega=float(omega)), max_time=config.max_time,
                           **SURROGATE_STEADY)
            samples[mu] = (regime_class(res.regime), float(res.tau_rel))
        return samples[mu]

    lo = 0.9 * float(critical_mu(omega, machine, gamma))
    lo = min(lo, config.mu_max * 0.5)
    s = np.linspace(0.0, 1.0, config.coarse)
    for mu in lo + (config.mu_max - lo) * s ** 2:
        run(float(mu))
    # Bisect class changes, then refine curved stretches of the band, until stable.
    # An interval whose midpoint lies on the chord is linear: its halves are accepted.
    linear: set = set()
    for _ in range(60):
        mus = sorted(samples)
        new: List[float] = []
        for a, b in zip(mus[:-1], mus[1:]):
            (ca, ta), (cb, tb) = samples[a], samples[b]
            if b - a <= config.mu_tol or (a, b) in linear:
                continue
            m = 0.5 * (a + b)
            if ca != cb:
                new.append(m)
            elif ca == STICK_SLIP and b - a > 4 * config.mu_tol:
                cm, tm = run(m)
                if cm == ca and abs(tm - 0.5 * (ta + tb)) <= config.tau_tol:
                    linear.update({(a, m), (m, b)})
                else:
                    new.append(m)
        if not new:
            break
        for mu in new:
            run(mu)
    mus = np.array(sorted(samples))
    cls = np.array([samples[m][0] for m in mus], dtype=np.int8)
    tau = np.array([samples[m][1] for m in mus])
    return TauRelColumn(float(omega), float(gamma), mus, tau, cls, len(samples))


class TauRelSurrogate:
    """
    Lazily computed, cached τ_rel columns of one machine, off the caller's thread.

    Parameters
    ----------
    machine : RotorParams
        β, ζ, R0, Rd of the machine.
    config : SurrogateConfig
        Speed bins, μ grid and tolerances.
    background : bool
        Compute columns in a daemon worker thread (one at a time) instead of in
        :meth:`request`.
    cache : ColumnCache, optional
        Columns on disk: read instead of computed when there, stored when computed.

    Notes
    -----
    The core releases the GIL in its compiled loop only partly; one worker keeps the
    load to one core.  :meth:`get` never blocks; :meth:`wait` does (tests, benchmarks).

    """

    def __init__(self, machine: RotorParams, config: SurrogateConfig = SurrogateConfig(),
                 background: bool = True, cache: Optional[ColumnCache] = None) -> None:
        self.machine = machine
        self.config = config
        self.background = background
        self.cache = cache
        self._columns: Dict[Tuple[float, int], TauRelColumn] = {}
        self._pending: set = set()
        self._lock = threading.Lock()
        self._queue: 'queue.Queue[Tuple[float, int]]' = queue.Queue()
        self._thread: Optional[threading.Thread] = None
        self._error: Optional[BaseException] = None
        self._closed = False

    # Speed bins -------------------------------------------------------------------
    def bin_of(self, omega: float) -> int:
        """Index of the speed bin of Ω > 0."""
        return int(round(math.log(omega) / math.log1p(self.config.omega_step)))

    def bin_centre(self, k: int) -> float:
        """Speed at the centre of bin k."""
        return (1.0 + self.config.omega_step) ** k

    # Columns ----------------------------------------------------------------------
    def get(self, gamma: float, k: int) -> Optional[TauRelColumn]:
        """Return the column of γ and speed bin k if it is ready, else None (never blocks)."""
        with self._lock:
            return self._columns.get((float(gamma), k))

    def request(self, gamma: float, k: int) -> Optional[TauRelColumn]:
        """
        Ask for a column; returns it when ready (at once without background thread).

        Raises
        ------
        RuntimeError
            If the worker thread failed on an earlier column (the message names it).

        """
        key = (float(gamma), int(k))
        with self._lock:
            if self._error is not None:
                raise RuntimeError(f'friction surrogate worker failed: {self._error!r}')
            if self._closed:
                raise RuntimeError('friction surrogate is closed')
            if key in self._columns:
                return self._columns[key]
            if key in self._pending:
                return None
            self._pending.add(key)
        if not self.background:
            self._compute(key)
            return self._columns[key]
        if self._thread is None:
            self._thread = threading.Thread(target=self._worker, name='friction-surrogate',
                                            daemon=True)
            self._thread.start()
        self._queue.put(key)
        return None

    def pending(self) -> int:
        """Columns requested and not yet computed."""
        with self._lock:
            return len(self._pending)

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Block until every requested column is ready; False on timeout."""
        if self._thread is None:
            return True
        done = threading.Event()

        def check() -> None:
            self._queue.join()
            done.set()

        threading.Thread(target=check, daemon=True).start()
        return done.wait(timeout)

    def runs(self) -> int:
        """Core runs spent so far."""
        with self._lock:
            return sum(c.runs for c in self._columns.values())

    def _compute(self, key: Tuple[float, int]) -> None:
        gamma, k = key
        try:
            col = self._cached_column(gamma, self.bin_centre(k))
        except Exception as exc:  # a core failure must reach the caller, not vanish
            with self._lock:
                self._pending.discard(key)
                self._error = exc
            if not self.background:
                raise
            return
        with self._lock:
            self._columns[key] = col
            self._pending.discard(key)

    def _cached_column(self, gamma: float, omega: float) -> TauRelColumn:
        """Return the column from the disk cache if there, else compute (and store) it."""
        if self.cache is None:
            return compute_column(self.machine, gamma, omega, self.config)
        key = self.cache.key(self.machine, gamma, omega, self.config, SURROGATE_STEADY)
        data = self.cache.load(key)
        if data is not None:
            return TauRelColumn(float(omega), float(gamma), data['mu'], data['tau'],
                                data['cls'], int(data['runs']))
        col = compute_column(self.machine, gamma, omega, self.config)
        self.cache.store(key, col.mu, col.tau, col.cls, col.runs)
        return col

    def close(self) -> None:
        """Stop the worker thread after the column it is computing (queued ones are dropped)."""
        thread = self._thread
        if thread is None:
            return
        self._closed = True
        self._queue.put(None)
        thread.join()
        self._thread = None

    def _worker(self) -> None:
        while True:
            key = self._queue.get()
            try:
                if key is None:
                    return
                if not self._closed:
                    self._compute(key)
            finally:
                self._queue.task_done()
