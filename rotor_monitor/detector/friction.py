"""
The friction estimator beside the detector: its own thread, fed window by window.

:class:`FrictionTracker` owns one :class:`rotor_monitor.friction.FrictionEstimator` and
runs every call into it (build, ``update``, ``check_typed``, ``close``) in one worker
thread: ``update`` costs about 1 ms (p99 ~9 ms while the core columns are computed),
more than the DSP of a window, so the detector only queues the window's
:class:`~rotor_monitor.friction.WindowObservation` and reads the latest
:class:`FrictionSnapshot`.  The queue is bounded: when the worker falls behind, the
oldest observation is dropped and counted (reported on /diagnostics).  A change of the
machine, its scale or γ closes the estimator and builds a new one (its columns belong
to the old machine); a new typed μ only changes the reference of its text and check.

:func:`mu_choice` is the rule of the model check: the estimate where the data bound μ on
both sides, otherwise the typed μ.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
import threading
import time
from typing import Any, Deque, List, Optional, Tuple

from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.friction import (FrictionConfig, FrictionEstimate, FrictionEstimator,
                                    TypedMuCheck, WindowObservation)
from rotor_monitor.friction.column_cache import ColumnCache
from rotor_monitor.interface.diagnostics import fmt
from rotor_monitor.viz import FrictionView

#: Observations waiting for the worker before the oldest is dropped (about 50 s of
#: windows at the default 10 kHz, 4096 samples, 50 % overlap).
QUEUE_SIZE = 256

#: Shortest wall time between two summaries [s]: live (a window every 0.2 s) each window
#: gets its own; behind a detector running 100x faster than real time the windows of
#: this interval are added in one batch (the summary and the typed-μ check cost about
#: twice the adding of a window).
SUMMARY_PERIOD_S = 0.1


@dataclass(frozen=True)
class FrictionSetup:
    """
    What an estimator is built for; a change of any field replaces the estimator.

    Attributes
    ----------
    machine : RotorParams
        β, ζ, R0, Rd (μ and Ω are not used; γ is ``gamma``).
    scale : MachineScale
        f_n, for the rpm figures.
    gamma : float or None
        γ given to the estimator; None estimates it jointly.

    """

    machine: RotorParams
    scale: MachineScale
    gamma: Optional[float]

    @classmethod
    def of(cls, machine: RotorParams, scale: MachineScale, estimate_gamma: bool
           ) -> 'FrictionSetup':
        """Set up for a machine; μ and Ω are dropped so that they never force a rebuild."""
        return cls(replace(machine, mu=0.0, omega=0.0), scale,
                   None if estimate_gamma else float(machine.gamma))


@dataclass(frozen=True)
class FrictionSnapshot:
    """
    The latest result of the worker, read by the detector.

    Attributes
    ----------
    estimate : FrictionEstimate or None
        The estimate after the last window the worker took (None before the first).
    check : TypedMuCheck or None
        The typed μ against that estimate.
    windows : int
        Observations taken by the current estimator.
    dropped : int
        Observations dropped because the worker fell behind (since the start).
    skipped : int
        Windows the estimator cannot take (negative or undefined speed; since the start).
    queued : int
        Observations waiting now.
    rebuilds : int
        Estimators built (1 after the start; one more per machine or γ change).
    error : str
        Last error of the estimator ('' if none); the worker keeps running.
    estimate_values : tuple of (str, str)
        The estimate's ``friction_*`` key/values for /diagnostics, formatted once by the
        worker (the status is built per window and per publication).

    """

    estimate: Optional[FrictionEstimate] = None
    check: Optional[TypedMuCheck] = None
    windows: int = 0
    dropped: int = 0
    skipped: int = 0
    queued: int = 0
    rebuilds: int = 0
    error: str = ''
    estimate_values: Tuple[Tuple[str, str], ...] = ()


def mu_choice(typed_mu: float, estimate: Optional[FrictionEstimate]) -> Tuple[float, str]:
    """
    Return the μ of the model check and its source, 'estimate' or 'typed'.

    The estimate is used when the data bound μ on both sides (a one-sided bound leaves
    the median to the prior), otherwise the typed μ.
    """
    if estimate is not None and estimate.mu_lower_bounded and estimate.mu_upper_bounded:
        return float(estimate.mu), 'estimate'
    return float(typed_mu), 'typed'


class FrictionTracker:
    """
    One friction estimator in its own thread, fed by a bounded queue of observations.

    Parameters
    ----------
    setup : FrictionSetup
        Machine, scale and γ of the first estimator.
    typed_mu : float
        μ configured by the user (the reference of the text, checked against the data).
    queue_size : int
        Observations kept waiting before the oldest is dropped.
    background : bool
        Compute the estimator's core columns in its own thread (False: inline in the
        worker, for tests that need every column in).
    summary_period_s : float
        Shortest wall time between two summaries (the windows in between are batched).
    cache_dir : str
        Directory of the core columns on disk ('' : none); see
        :mod:`rotor_monitor.friction.column_cache`.

    """

    def __init__(self, setup: FrictionSetup, typed_mu: float, queue_size: int = QUEUE_SIZE,
                 background: bool = True, summary_period_s: float = SUMMARY_PERIOD_S,
                 cache_dir: str = '') -> None:
        """Start the worker; the estimator is built in it."""
        #: Core columns on disk, shared by the estimators of this tracker (None: none).
        self.cache = ColumnCache(cache_dir) if cache_dir.strip() else None
        self._period = float(summary_period_s)
        self._cv = threading.Condition()
        self._queue: Deque[WindowObservation] = deque()
        self._queue_size = int(queue_size)
        self._background = background
        self._setup: Optional[FrictionSetup] = setup     # pending rebuild (None: none)
        self._typed_mu = float(typed_mu)
        self._typed_changed = False
        self._sync_requested = 0
        self._synced = 0
        self._stop = False
        self._built: Optional[FrictionSetup] = None        # setup of the current estimator
        self._dropped = 0
        self._skipped = 0
        self._snapshot = FrictionSnapshot()
        self._latest: Tuple[Any, ...] = ()    # (key, snapshot) of the last `latest`
        self._thread = threading.Thread(target=self._run, name='friction', daemon=True)
        self._thread.start()

    # -- detector side -----------------------------------------------------------------
    def submit_window(self, result: Any) -> bool:
        """
        Queue the observation of an analysed window (``rotor_monitor.dsp.WindowResult``).

        A window the estimator cannot take (a negative or undefined speed from a
        reversed or broken keyphasor) is skipped and counted, never raised.

        Returns
        -------
        bool
            Whether the window was queued.

        """
        try:
            obs = WindowObservation.from_window(result)
        except ValueError:
            with self._cv:
                self._skipped += 1
            return False
        self.submit(obs)
        return True

    def submit(self, obs: WindowObservation) -> None:
        """Queue one window's observation (never blocks; drops the oldest when full)."""
        with self._cv:
            if len(self._queue) >= self._queue_size:
                self._queue.popleft()
                self._dropped += 1
            self._queue.append(obs)
            if len(self._queue) == 1:
                # Only an empty queue has the worker waiting for an observation; while it
                # collects a batch it waits for urgent() alone, and waking it per window
                # (300 a second behind a bag analysis) would only take the GIL away.
                self._cv.notify()

    def configure(self, setup: FrictionSetup, typed_mu: float) -> None:
        """
        Apply a new configuration: a new machine or γ replaces the estimator.

        Observations still queued for the old machine are discarded (not counted as
        dropped: they belong to a model that no longer holds).
        """
        with self._cv:
            current = self._setup or self._built
            if setup != current:
                self._setup = setup
                self._queue.clear()
            if float(typed_mu) != self._typed_mu:
                self._typed_mu = float(typed_mu)
                self._typed_changed = True
            self._cv.notify()

    @property
    def latest(self) -> FrictionSnapshot:
        """Return the worker's latest snapshot (with the current queue length and drops)."""
        with self._cv:
            # The same object while nothing changed: the detector reads it several times
            # per window, and a dataclass copy costs more than the rest of the read.
            key = (self._snapshot, len(self._queue), self._dropped, self._skipped)
            if not self._latest or self._latest[0][0] is not key[0] or \
                    self._latest[0][1:] != key[1:]:
                self._latest = (key, replace(self._snapshot, queued=key[1],
                                             dropped=key[2], skipped=key[3]))
            return self._latest[1]

    def sync(self, timeout: Optional[float] = None) -> bool:
        """
        Wait until every queued observation is in and its core columns are folded.

        For tests and benchmarks (the detector never waits).  Returns False on timeout.
        """
        with self._cv:
            self._sync_requested += 1
            target = self._sync_requested
            self._cv.notify()
            return self._cv.wait_for(lambda: self._synced >= target or self._stop, timeout)

    def close(self) -> None:
        """Stop the worker and close the estimator (its core thread)."""
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        self._thread.join()

    # -- worker --------------------------------------------------------------------------
    def _run(self) -> None:
        est: Optional[FrictionEstimator] = None
        rebuilds = 0
        windows = 0
        last = -float('inf')

        def urgent() -> bool:
            return (self._stop or self._setup is not None or self._typed_changed
                    or self._sync_requested > self._synced)

        try:
            while True:
                with self._cv:
                    self._cv.wait_for(lambda: urgent() or self._queue)
                    wait = self._period - (time.monotonic() - last)
                    if wait > 0 and not urgent():
                        self._cv.wait_for(urgent, wait)   # collect a batch meanwhile
                    if self._stop:
                        return
                    setup, self._setup = self._setup, None
                    if setup is not None:
                        self._built = setup
                    # Everything waiting in one batch, summarised once: behind a detector
                    # running faster than real time the summary is most of the cost.
                    # (A rebuild first: what came after configure() is for the new one.)
                    batch = list(self._queue) if setup is None else []
                    if batch:
                        self._queue.clear()
                    typed = self._typed_mu
                    retyped, self._typed_changed = self._typed_changed, False
                    sync = (setup is None and not batch
                            and self._sync_requested > self._synced)
                    target = self._sync_requested
                error = ''
                try:
                    if setup is not None:
                        if est is not None:
                            est.close()
                        est = FrictionEstimator(
                            setup.machine, setup.scale,
                            FrictionConfig(gamma=setup.gamma, reference_mu=typed),
                            background=self._background, cache=self.cache)
                        rebuilds += 1
                        windows = 0
                    elif retyped and est is not None:
                        # The reference μ only shapes the text: keep the posterior.
                        est.config = replace(est.config, reference_mu=typed)
                    e = None
                    if est is not None:
                        if batch:
                            windows += len(batch)
                            est.add_many(batch)
                            e = est.estimate()
                        elif sync:
                            est.wait()
                        if e is None and (sync or retyped or setup is not None):
                            e = est.estimate()
                        last = time.monotonic() if e is not None else last
                    chk = est.check_typed(typed, e) if e is not None else None
                except Exception as exc:  # noqa: B902 - a core failure must not stop it
                    error, e, chk = f'{type(exc).__name__}: {exc}', None, None
                with self._cv:
                    s = self._snapshot
                    if setup is not None:
                        s = FrictionSnapshot()
                    if e is not None:
                        s = replace(s, estimate=e, check=chk,
                                    estimate_values=tuple(estimate_values(e)))
                    self._snapshot = replace(s, windows=windows, rebuilds=rebuilds,
                                             error=error or s.error)
                    if sync:
                        self._synced = target
                    self._cv.notify_all()
        finally:
            if est is not None:
                est.close()


def friction_values(snap: FrictionSnapshot) -> List[Tuple[str, str]]:
    """
    Return the friction key/values of /diagnostics.

    A typed μ far outside the estimate's interval is flagged in ``typed_mu_check``; the
    status's WARN clause for it is the check's text (the publication's warnings).
    """
    chk = snap.check
    kv = list(snap.estimate_values)
    kv += [
        ('typed_mu_check', ('flagged: ' if chk.flagged else 'ok: ') + chk.text
         if chk is not None else ''),
        ('friction_windows', str(snap.windows)),
        ('friction_queue', str(snap.queued)),
        ('friction_dropped', str(snap.dropped)),
        ('friction_skipped', str(snap.skipped)),
        ('friction_rebuilds', str(snap.rebuilds)),
        ('friction_error', snap.error),
    ]
    return kv


def estimate_values(e: FrictionEstimate) -> List[Tuple[str, str]]:
    """Return the estimate's ``friction_*`` key/values (ESTIMATE_KEYS and the text)."""
    # Some summaries are NumPy scalars: as Python numbers they print as numbers.
    kv = [(f'friction_{k}', fmt(getattr(e, k).item() if hasattr(getattr(e, k), 'item')
                                else getattr(e, k))) for k in ESTIMATE_KEYS]
    kv.append(('friction_text', e.text))
    return kv


def friction_view(snap: FrictionSnapshot, typed_mu: float, scale: MachineScale
                  ) -> Optional[FrictionView]:
    """Return what the Rerun screen draws of the latest estimate (None before one)."""
    e = snap.estimate
    if e is None:
        return None
    return FrictionView(
        mu=float(e.mu), mu_lo=float(e.mu_lo), mu_hi=float(e.mu_hi), typed_mu=float(typed_mu),
        speed_ratio=float(e.speed_ratio), speed_ratio_lo=float(e.speed_ratio_lo),
        speed_ratio_hi=float(e.speed_ratio_hi), omega_c_rpm=float(e.omega_c_rpm),
        omega_c_lo_rpm=float(scale.speed_rpm(e.omega_c_lo)),
        omega_c_hi_rpm=float(scale.speed_rpm(e.omega_c_hi)),
        rpm_to_omega_c=float(e.rpm_to_omega_c))


#: Fields of FrictionEstimate published as ``friction_<field>`` (docs/detector.md).
ESTIMATE_KEYS = (
    'mu', 'mu_lo', 'mu_hi', 'mu_min', 'mu_max', 'mu_lower_bounded', 'mu_upper_bounded',
    'gamma', 'gamma_lo', 'gamma_hi', 'mu_lim', 'mu_lim_lo', 'mu_lim_hi',
    'omega_c', 'omega_c_lo', 'omega_c_hi', 'omega_c_rpm', 'speed_ratio', 'speed_ratio_lo',
    'speed_ratio_hi', 'rpm_to_omega_c', 'rpm_to_omega_c_lo', 'rpm_to_omega_c_hi',
    'p_whip_possible', 'onsets', 'pending_columns')
