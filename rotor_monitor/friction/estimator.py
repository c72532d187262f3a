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
τ_rel terms of earlier windows as their columns arrive.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import replace
import math
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
from rotor_monitor.core.analytic import critical_speed, mu_lim, rolling_radius
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.core.regimes import Regime
from rotor_monitor.friction.config import FrictionConfig
from rotor_monitor.friction.estimate import FrictionEstimate, TypedMuCheck
from rotor_monitor.friction.observations import (CoastDownOnset, LOST_REGIMES,
                                                 rolling_bound, rolling_bound_slope,
                                                 WindowObservation)
from rotor_monitor.friction.surrogate import SurrogateConfig, TauRelSurrogate
from rotor_monitor.friction.terms import _RollingBound, _TauBin
from scipy.ndimage import maximum_filter1d
from scipy.special import log_ndtr, ndtr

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

    Examples
    --------
    >>> est = FrictionEstimator(RotorParams(), MachineScale())        # doctest: +SKIP
    >>> e = est.update(WindowObservation.from_window(window_result))  # doctest: +SKIP
    >>> e.mu, e.mu_lo, e.mu_hi, e.text                                # doctest: +SKIP

    """

    def __init__(self, machine: RotorParams, scale: MachineScale = MachineScale(),
                 config: FrictionConfig = FrictionConfig(),
                 surrogate: Optional[TauRelSurrogate] = None, background: bool = True
                 ) -> None:
        self.machine = machine
        self.scale = scale
        self.config = config
        self._owns_surrogate = surrogate is None
        self.surrogate = surrogate if surrogate is not None else TauRelSurrogate(
            machine, SurrogateConfig(mu_max=config.mu_range[1]), background=background)
        self.mu_grid = np.linspace(*config.mu_range, config.n_mu)
        if config.gamma is None:
            self.gamma_grid = np.linspace(*config.gamma_range, config.n_gamma)
        else:
            self.gamma_grid = np.array([float(config.gamma)])
        g = self.gamma_grid[:, None]
        m = self.mu_grid[None, :]
        oc = critical_speed(m, machine.beta, machine.zeta, g, machine.r0, machine.rd)
        self._omega_c = np.where(np.isnan(oc), np.inf, oc)
        self._oc_order = np.argsort(self._omega_c, axis=None, kind='stable')
        self._mu_lim = mu_lim(machine.beta, machine.zeta, self.gamma_grid)
        self._tau_bins: Dict[Tuple[bool, int], _TauBin] = {}
        self._rolling_best: Optional[_RollingBound] = None
        self._onset_terms: List[np.ndarray] = []
        self.onsets: List[CoastDownOnset] = []
        self._waiting: set = set()
        # Grid rows of recently used columns (a bin and its neighbour): bounded, since a
        # long run-up passes hundreds of speed bins.
        self._row_cache: 'OrderedDict[Tuple[float, int], np.ndarray]' = OrderedDict()
        self._backward_run: List[WindowObservation] = []
        self._windows = 0
        self._backward = 0
        self._omega = 0.0
        self._total = np.zeros((self.gamma_grid.size, self.mu_grid.size))
        self._s1 = np.zeros_like(self._total)
        self._s0 = np.zeros_like(self._total)
        self._common = np.zeros_like(self._total)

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
                self._add_rolling_bound(obs, om)
            run.append(obs)
        elif obs.regime in LOST_REGIMES and run:
            last = run[-1]
            if len(run) >= self.config.min_backward_run and obs.omega < last.omega:
                lo = min(obs.omega_last, obs.omega_first, obs.omega)
                hi = max(last.omega_first, last.omega_last, last.omega)
                self._add_onset(CoastDownOnset(lo, hi + self._lag(last), obs.stamp_s))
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
            self._set_term(b, self._tau_loglik(b, rows))
            self._waiting.discard(key)

    def _set_term(self, holder, loglik: np.ndarray) -> None:
        if holder.loglik is not None:
            self._total -= holder.loglik
        holder.loglik = loglik
        self._total += loglik

    def _tau_loglik(self, b: _TauBin, rows: np.ndarray) -> np.ndarray:
        cfg = self.config
        sigma = math.sqrt(b.var_sum / b.n ** 2 + cfg.tau_sys_sigma ** 2)
        finite = np.isfinite(rows)
        model = np.where(finite, rows, 0.0)
        if b.rolling:
            # The probability of a rolling reading, not a Gaussian on a value at 1.
            p = ndtr((model - cfg.rolling_reads_from) / sigma)
        else:
            tau = b.tau_sum / b.n
            resid = tau - model
            p = np.exp(-0.5 * (resid / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi))
            # Sums of the common-bias marginalisation over the bins that fit (not outliers).
            fit = finite & (np.abs(resid) < 4.0 * sigma)
            self._set_common(b, np.where(fit, resid / sigma ** 2, 0.0),
                             np.where(fit, 1.0 / sigma ** 2, 0.0))
        like = (1.0 - cfg.outlier) * np.where(finite, p, 0.0) + cfg.outlier
        if b.rolling and cfg.edge_points > 0:
            # Only rolling readings: a dilated stick–slip term would not match the
            # common-bias term, which is built from the undilated residuals.
            like = maximum_filter1d(like, 2 * cfg.edge_points + 1, axis=1, mode='nearest')
        return np.log(like)

    def _set_common(self, b: '_TauBin', s1: np.ndarray, s0: np.ndarray) -> None:
        """
        Replace bin b's share of the common-bias term.

        With residuals r_i (σ_i) of the stick–slip bins and a common bias b ~ N(0, σ_c²),
        log L = Σ −r_i²/2σ_i² + σ_c² S1² / 2(1 + σ_c² S0) − log(1 + σ_c² S0)/2, with
        S1 = Σ r_i/σ_i² and S0 = Σ 1/σ_i² (Sherman–Morrison); the first sum is in the
        bins' own terms, the rest is this one.
        """
        if b.s1 is not None:
            self._s1 -= b.s1
            self._s0 -= b.s0
        b.s1, b.s0 = s1, s0
        self._s1 += s1
        self._s0 += s0
        c2 = self.config.tau_common_sigma ** 2
        common = 0.5 * c2 * self._s1 ** 2 / (1.0 + c2 * self._s0) - 0.5 * np.log1p(
            c2 * self._s0)
        self._total += common - self._common
        self._common = common

    def _add_rolling_bound(self, obs: WindowObservation, omega: float) -> None:
        if not (math.isfinite(obs.radius) and obs.radius > self.machine.r0):
            return
        g = self.gamma_grid
        # The mean radius belongs to the window's mean speed; the bound is taken at
        # ``omega`` (its highest speed plus the lag), so the radius is carried along the
        # analytic rolling radius to that speed.
        m = self.machine
        radius = obs.radius * float(rolling_radius(omega, m.beta, m.r0, m.rd)
                                    / rolling_radius(obs.omega, m.beta, m.r0, m.rd))
        bound = rolling_bound(omega, radius, self.machine, g)
        slope = rolling_bound_slope(omega, radius, self.machine, g)
        sigma = np.hypot(slope * obs.radius_sigma, self.config.bound_rel_tol * bound)
        # One term for all rolling windows: the bound with the highest lower confidence
        # limit.  The model tolerance is common to every window, so a product of soft
        # steps (one per window) would push the edge up by a few tolerances.
        lcb = bound - 2.0 * sigma
        best = self._rolling_best
        if best is not None:
            take = lcb > best.bound - 2.0 * best.sigma
            if not take.any():
                return
            bound = np.where(take, bound, best.bound)
            sigma = np.where(take, sigma, best.sigma)
        loglik = log_ndtr((self.mu_grid[None, :] - bound[:, None]) / sigma[:, None])
        if best is not None:
            self._total -= best.loglik
        self._rolling_best = _RollingBound(bound, sigma, loglik)
        self._total += loglik

    def _add_onset(self, onset: CoastDownOnset) -> None:
        mid = 0.5 * (onset.omega_lo + onset.omega_hi)
        s = self.config.onset_rel_tol * mid
        oc = self._omega_c
        with np.errstate(invalid='ignore'):
            p = ndtr((oc - onset.omega_lo) / s) - ndtr((oc - onset.omega_hi) / s)
        p = np.where(np.isinf(oc), 0.0, p)
        loglik = np.log(np.maximum(p, 1e-300))
        self.onsets.append(onset)
        self._onset_terms.append(loglik)
        self._total += loglik

    # Summaries ------------------------------------------------------------------------
    def posterior(self) -> np.ndarray:
        """Normalised posterior on the (γ, μ) grid, shape (n_gamma, n_mu)."""
        p = np.exp(self._total - self._total.max())
        return p / p.sum()

    @staticmethod
    def _quantiles(values: np.ndarray, weights: np.ndarray, qs) -> np.ndarray:
        # Each grid value holds its weight centred on it: quantiles interpolate between
        # neighbours, so a posterior narrower than the grid still has a width.
        cdf = np.cumsum(weights)
        total = cdf[-1]
        mid = (cdf - 0.5 * weights) / total
        finite = np.where(np.isfinite(values), values, 1e300)
        out = np.interp(qs, mid, finite)
        return np.where(out >= 1e200, np.inf, out)

    def estimate(self) -> FrictionEstimate:
        """Summarise the windows folded in so far (μ, γ, Ω_c, margin, text)."""
        cfg = self.config
        post = self.posterior()
        a = 0.5 * (1.0 - cfg.level)
        qs = np.array([a, 0.5, 1.0 - a])
        pm = post.sum(axis=0)
        mu_lo, mu_med, mu_hi = self._quantiles(self.mu_grid, pm, qs)
        allowed = self.mu_grid[pm >= 1e-3 * pm.max()]
        pg = post.sum(axis=1)
        g_lo, g_med, g_hi = self._quantiles(self.gamma_grid, pg, qs)
        ml_lo, ml_med, ml_hi = self._quantiles(self._mu_lim, pg, qs)
        flat = post.ravel()[self._oc_order]
        oc_sorted = self._omega_c.ravel()[self._oc_order]
        oc_lo, oc_med, oc_hi = self._quantiles(oc_sorted, flat, qs)
        om = self._omega
        p_whip = float(flat[oc_sorted <= om].sum()) if om > 0 else 0.0
        rpm = self.scale.speed_rpm
        width = cfg.mu_range[1] - cfg.mu_range[0]
        lower = bool(mu_lo > cfg.mu_range[0] + 0.02 * width) and self._windows > 0
        upper = bool(mu_hi < cfg.mu_range[1] - 0.05 * width)

        def ratio(oc: float) -> float:
            return om / oc if math.isfinite(oc) else 0.0

        est = FrictionEstimate(
            mu=float(mu_med), mu_lo=float(mu_lo), mu_hi=float(mu_hi),
            mu_min=float(allowed[0]), mu_max=float(allowed[-1]),
            mu_lower_bounded=lower and bool(self._backward or self.onsets),
            mu_upper_bounded=upper,
            gamma=float(g_med), gamma_lo=float(g_lo), gamma_hi=float(g_hi),
            mu_lim=float(ml_med), mu_lim_lo=float(ml_lo), mu_lim_hi=float(ml_hi),
            omega_c=float(oc_med), omega_c_lo=float(oc_lo), omega_c_hi=float(oc_hi),
            omega=float(om), speed_ratio=ratio(oc_med), speed_ratio_lo=ratio(oc_hi),
            speed_ratio_hi=ratio(oc_lo), omega_c_rpm=rpm(float(oc_med)),
            rpm_to_omega_c=rpm(float(oc_med) - om), rpm_to_omega_c_lo=rpm(float(oc_lo) - om),
            rpm_to_omega_c_hi=rpm(float(oc_hi) - om), p_whip_possible=p_whip,
            windows=self._windows, backward_windows=self._backward, onsets=len(self.onsets),
            pending_columns=len(self._waiting), text='')
        return replace(est, text=self._text(est))

    def whip_speed(self, mu: float) -> float:
        """Ω_c at friction μ for the median γ (inf where μ ≤ μ_lim)."""
        g = float(self.estimate().gamma) if self.gamma_grid.size > 1 else float(
            self.gamma_grid[0])
        m = self.machine
        oc = float(critical_speed(mu, m.beta, m.zeta, g, m.r0, m.rd))
        return math.inf if math.isnan(oc) else oc

    def _text(self, est: FrictionEstimate) -> str:
        rpm = self.scale.speed_rpm
        if est.mu_upper_bounded:
            oc = (f'{rpm(est.omega_c_lo):.0f}-{rpm(est.omega_c_hi):.0f} rpm'
                  if math.isfinite(est.omega_c_hi) else
                  (f'above {rpm(est.omega_c_lo):.0f} rpm or never'
                   if math.isfinite(est.omega_c_lo) else 'never (mu <= mu_lim)'))
            return (f'mu {est.mu:.3f} [{est.mu_lo:.3f}, {est.mu_hi:.3f}], '
                    f'dry whip possible from {oc}')
        ref = self.config.reference_mu
        m = max(est.mu_min if est.mu_lower_bounded else 0.0,
                ref if ref is not None else 0.0)
        if m <= est.mu_lim:
            m = max(m, min(self.config.mu_range[1], est.mu_lim + 0.05))
        oc = self.whip_speed(m)
        n = f'{rpm(oc):.0f} rpm' if math.isfinite(oc) else 'no speed'
        head = (f'mu >= {est.mu_min:.3f}' if est.mu_lower_bounded
                else 'mu not constrained yet')
        return f'{head}: dry whip possible above {n} if mu >= {m:.3f}'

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
        est = estimate if estimate is not None else self.estimate()
        pm = self.posterior().sum(axis=0)
        below = float(pm[self.mu_grid <= mu].sum())
        tail = below if mu <= est.mu else 1.0 - below
        far = mu < est.mu_lo * 0.9 or mu > est.mu_hi * 1.1
        flagged = bool(tail < 1e-3 and far)
        if flagged:
            text = (f'typed mu {mu:.3f} is far outside the estimate {est.mu:.3f} '
                    f'[{est.mu_lo:.3f}, {est.mu_hi:.3f}]')
        else:
            text = (f'typed mu {mu:.3f} consistent with the estimate {est.mu:.3f} '
                    f'[{est.mu_lo:.3f}, {est.mu_hi:.3f}]')
        return TypedMuCheck(float(mu), tail, flagged, text)
