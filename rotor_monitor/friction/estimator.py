"""
Online estimate of the rub friction μ (γ given or jointly) from the detector's windows.

The posterior lives on a fixed (γ, μ) grid with a uniform prior.  Each kind of window
adds one log-likelihood term (docs/friction.md):

* **τ_rel of backward whirl** (stick–slip and pure-rolling windows), grouped by speed
  bin: the mean τ̄ of the n windows of a bin against the core's τ_rel(Ω, μ, γ) from
  :class:`~rotor_monitor.friction.surrogate.TauRelSurrogate`, Gaussian with
  σ² = σ_w²/n + σ_sys² (repeated windows at one speed share the detector's bias, so
  they do not shrink it), plus a small outlier floor for misread windows; where the
  core has no backward whirl the floor alone remains.
* **the closed-form rolling bound** of each pure-rolling window, μ ≥ (2ζΩRd + γR)/(R − R0)
  with the measured radius, as a soft step (it is available before the core column);
* **a coast-down onset** (backward whirl lost between two consecutive windows on a
  falling speed): Ω_c(μ, γ) of Eq. (19) inside the bracket, soft edges of 1 %.

Windows without backward whirl add nothing (forward/backward coexistence).  The per
window cost is a few vector operations on the grid (no core runs: those happen in the
surrogate's thread); :meth:`FrictionEstimator.update` returns at once and folds in the
τ_rel terms of earlier windows as their columns arrive.  This module decides which windows
make which terms (speed bins, rolling windows, coast-down onsets, the core columns);
the grid, the terms' likelihoods and the summary are
:class:`~rotor_monitor.friction.posterior.FrictionPosterior`'s.
"""

from __future__ import annotations

from collections import OrderedDict
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.friction.column_cache import ColumnCache
from rotor_monitor.friction.config import FrictionConfig
from rotor_monitor.friction.estimate import FrictionEstimate, TypedMuCheck
from rotor_monitor.friction.observations import CoastDownOnset, LOST_REGIMES, WindowObservation
from rotor_monitor.friction.posterior import FrictionPosterior
from rotor_monitor.friction.surrogate import SurrogateConfig, TauRelSurrogate
from rotor_monitor.friction.terms import _TauBin

#: Grid rows of core columns kept (each n_mu floats).
ROW_CACHE = 64


class FrictionEstimator:
    """
    Posterior of μ (and γ) updated window by window; cheap per window.

    Parameters
    ----------
    machine : RotorParams
        β, ζ, R0, Rd of the machine (γ comes from ``config.gamma``; μ and Ω unused).
    scale : MachineScale
        f_n, for the rpm figures.
    config : FrictionConfig
        Prior, grid, error model.
    surrogate : TauRelSurrogate, optional
        Shared core columns; default: a new one for this machine in a background thread.
    background : bool
        Background thread for a new surrogate (False computes columns inline: tests and
        benchmarks).
    cache : ColumnCache, optional
        Columns on disk for a new surrogate (restarts reuse them).

    Examples
    --------
    >>> est = FrictionEstimator(RotorParams(), MachineScale())        # doctest: +SKIP
    >>> e = est.update(WindowObservation.from_window(window_result))  # doctest: +SKIP
    >>> e.mu, e.mu_lo, e.mu_hi, e.text                                # doctest: +SKIP

    """

    def __init__(self, machine: RotorParams, scale: MachineScale = MachineScale(),
                 config: FrictionConfig = FrictionConfig(),
                 surrogate: Optional[TauRelSurrogate] = None, background: bool = True,
                 cache: Optional[ColumnCache] = None) -> None:
        self.machine = machine
        self.scale = scale
        self.config = config
        self._owns_surrogate = surrogate is None
        self.surrogate = surrogate if surrogate is not None else TauRelSurrogate(
            machine, SurrogateConfig(mu_max=config.mu_range[1]), background=background,
            cache=cache)
        #: The (γ, μ) grid, its terms and its summary.
        self.grid = FrictionPosterior(machine, scale, config)
        self.mu_grid, self.gamma_grid = self.grid.mu_grid, self.grid.gamma_grid
        self._tau_bins: Dict[Tuple[bool, int], _TauBin] = {}
        self.onsets: List[CoastDownOnset] = []
        self._waiting: set = set()
        # Grid rows of recently used columns (a bin and its neighbour): bounded, since a
        # long run-up passes hundreds of speed bins.
        self._row_cache: 'OrderedDict[Tuple[float, int], np.ndarray]' = OrderedDict()
        self._backward_run: List[WindowObservation] = []
        self._windows = 0
        self._backward = 0
        self._omega = 0.0

    # Updates --------------------------------------------------------------------------
    def update(self, obs: WindowObservation) -> FrictionEstimate:
        """
        Take one window and return the estimate (never waits for the core).

        Parameters
        ----------
        obs : WindowObservation
            The window (see :meth:`WindowObservation.from_window`).

        Returns
        -------
        FrictionEstimate

        Raises
        ------
        TypeError
            If ``obs`` is not a WindowObservation.

        """
        self.add(obs)
        return self.estimate()

    def add_many(self, observations: Sequence[WindowObservation]) -> None:
        """
        Take several windows in order, then fold in their τ_rel terms once.

        The same posterior as :meth:`add` window by window (a bin's term depends only on
        its sums): a caller behind the detector (a batch of 30 windows when it runs 100x
        real time) recomputes each touched bin's term once instead of once per window.

        Raises
        ------
        TypeError
            If an observation is not a WindowObservation.

        """
        for obs in observations:
            self._add(obs)
        self._fold_ready()

    def add(self, obs: WindowObservation) -> None:
        """
        Take one window without summarising (:meth:`update` is this plus :meth:`estimate`).

        A caller with several windows waiting (a worker behind the detector) adds them all
        and summarises once: the summary is most of the per-window cost.

        Raises
        ------
        TypeError
            If ``obs`` is not a WindowObservation.

        """
        self._add(obs)
        self._fold_ready()

    def _add(self, obs: WindowObservation) -> None:
        """Take one window's sums and terms; its τ_rel term waits for :meth:`_fold_ready`."""
        if not isinstance(obs, WindowObservation):
            raise TypeError(f'friction estimator: expected a WindowObservation, got '
                            f'{type(obs).__name__}')
        self._windows += 1
        self._omega = obs.omega
        run = self._backward_run
        if run and obs.stamp_s - run[-1].stamp_s > self.config.max_gap * max(
                run[-1].duration_s, 1e-12):
            run.clear()   # a gap: the next loss is not an onset of this run
        if obs.backward and obs.omega > 1e-3:
            self._backward += 1
            rolling = obs.regime == Regime.PURE_ROLLING
            # A rolling window proves rolling at its highest speed only (on a coast-down
            # the rolling may end inside the window); stick–slip is binned by its mean.
            om = (max(obs.omega_first, obs.omega_last, obs.omega) + self._lag(obs)
                  if rolling else obs.omega)
            self._add_tau(obs, om, rolling)
            if rolling:
                self.grid.add_rolling_bound(obs, om)
            run.append(obs)
        elif obs.regime in LOST_REGIMES and run:
            last = run[-1]
            if len(run) >= self.config.min_backward_run and obs.omega < last.omega:
                lo = min(obs.omega_last, obs.omega_first, obs.omega)
                hi = max(last.omega_first, last.omega_last, last.omega)
                onset = CoastDownOnset(lo, hi + self._lag(last), obs.stamp_s)
                self.grid.add_onset(onset)
                self.onsets.append(onset)
            run.clear()

    def close(self) -> None:
        """Stop the core thread of the estimator's own surrogate (before replacing it)."""
        if self._owns_surrogate:
            self.surrogate.close()

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Block until the core columns of all windows so far are in; False on timeout."""
        ok = self.surrogate.wait(timeout)
        self._fold_ready()
        return ok

    def _lag(self, obs: WindowObservation) -> float:
        """Speed lost in ``lag_tau`` at the window's falling ramp rate (0 if not falling)."""
        tau = obs.duration_s * self.scale.omega2
        drop = obs.omega_first - obs.omega_last
        return self.config.lag_tau * drop / tau if drop > 0 and tau > 0 else 0.0

    def _bin(self, omega: float) -> Tuple[int, float]:
        """Lower speed bin k of Ω and the weight of bin k + 1 (linear in log Ω)."""
        x = math.log(omega) / math.log1p(self.surrogate.config.omega_step)
        k = math.floor(x)
        return k, x - k

    def _add_tau(self, obs: WindowObservation, omega: float, rolling: bool) -> None:
        k, _ = self._bin(omega)
        b = self._tau_bins.setdefault((rolling, k), _TauBin(rolling))
        if rolling and b.n:
            return   # one rolling window per bin says all that rolling there says
        b.n += 1
        b.omega_sum += omega
        b.tau_sum += obs.tau_rel
        b.var_sum += obs.tau_sigma ** 2
        self._waiting.add((rolling, k))
        for g in self.gamma_grid:
            for kk in (k, k + 1):
                self.surrogate.request(float(g), kk)

    def _rows(self, k: int, w: float) -> Optional[np.ndarray]:
        """Core τ_rel on the grid between speed bins k and k + 1 (nan: no backward)."""
        rows = []
        for g in self.gamma_grid:
            r0, r1 = self._column_row(float(g), k), self._column_row(float(g), k + 1)
            if r0 is None or r1 is None:
                return None
            both = np.isfinite(r0) & np.isfinite(r1)
            rows.append(np.where(both, (1 - w) * r0 + w * r1, r0 if w < 0.5 else r1))
        return np.stack(rows)

    def _column_row(self, gamma: float, k: int) -> Optional[np.ndarray]:
        key = (gamma, k)
        row = self._row_cache.get(key)
        if row is None:
            col = self.surrogate.get(gamma, k)
            if col is None:
                return None
            row = self._row_cache[key] = col.evaluate(self.mu_grid)
            while len(self._row_cache) > ROW_CACHE:
                self._row_cache.popitem(last=False)
        else:
            self._row_cache.move_to_end(key)
        return row

    def _fold_ready(self) -> None:
        for key in sorted(self._waiting):
            b = self._tau_bins[key]
            k, w = self._bin(b.omega)
            rows = self._rows(k, w)
            if rows is None:
                continue
            self.grid.set_tau_term(b, rows)
            self._waiting.discard(key)

    # Summaries ------------------------------------------------------------------------
    def posterior(self) -> np.ndarray:
        """Normalised posterior on the (γ, μ) grid, shape (n_gamma, n_mu)."""
        return self.grid.posterior()

    def estimate(self) -> FrictionEstimate:
        """Summarise the windows folded in so far (μ, γ, Ω_c, margin, text)."""
        return self.grid.summary(self._omega, self._windows, self._backward,
                                 len(self.onsets), len(self._waiting))

    def whip_speed(self, mu: float) -> float:
        """Ω_c at friction μ for the median γ (inf where μ ≤ μ_lim)."""
        g = float(self.estimate().gamma) if self.gamma_grid.size > 1 else float(
            self.gamma_grid[0])
        return self.grid.whip_speed(mu, g)

    def check_typed(self, mu: float, estimate: Optional[FrictionEstimate] = None
                    ) -> TypedMuCheck:
        """
        Whether a typed μ is far outside the estimate (for the detector's model check).

        Parameters
        ----------
        mu : float
            The μ configured by the user.
        estimate : FrictionEstimate, optional
            The latest estimate (saves recomputing it).

        Returns
        -------
        TypedMuCheck

        """
        if isinstance(mu, bool) or not isinstance(mu, (int, float)) or not math.isfinite(mu):
            raise ValueError(f'typed mu must be a finite number, got {mu!r}')
        return self.grid.check_typed(mu, estimate if estimate is not None else self.estimate())
