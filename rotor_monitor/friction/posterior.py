"""
The friction posterior on a fixed (γ, μ) grid: its likelihood terms and its summary.

:class:`FrictionPosterior` holds the log-posterior as a sum of terms that can each be
replaced (:mod:`rotor_monitor.friction.terms`): the τ_rel term of each speed bin with the
common-bias marginalisation, the strongest closed-form rolling bound and the coast-down
onsets (docs/friction.md), and summarises it (quantiles of μ, γ, μ_lim and Ω_c, the
margin to dry whip, the text).  Which windows make which terms is
:class:`~rotor_monitor.friction.estimator.FrictionEstimator`'s.
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import List, Optional

import numpy as np
from rotor_monitor.core.analytic import critical_speed, mu_lim, rolling_radius
from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.friction.config import FrictionConfig
from rotor_monitor.friction.estimate import FrictionEstimate, TypedMuCheck
from rotor_monitor.friction.observations import (CoastDownOnset, rolling_bound,
                                                 rolling_bound_slope, WindowObservation)
from rotor_monitor.friction.terms import _RollingBound, _TauBin
from scipy.ndimage import maximum_filter1d
from scipy.special import log_ndtr, ndtr


class FrictionPosterior:
    """
    Log-posterior of (γ, μ) on a grid with a uniform prior, as replaceable terms.

    Parameters
    ----------
    machine : RotorParams
        β, ζ, R0, Rd of the machine.
    scale : MachineScale
        f_n, for the rpm figures.
    config : FrictionConfig
        Prior (ranges), grid, error model.

    """

    def __init__(self, machine: RotorParams, scale: MachineScale,
                 config: FrictionConfig) -> None:
        """Build the grid, its Ω_c and μ_lim, and a flat posterior."""
        self.machine = machine
        self.scale = scale
        self.config = config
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
        self._rolling_best: Optional[_RollingBound] = None
        self._onset_terms: List[np.ndarray] = []
        self._total = np.zeros((self.gamma_grid.size, self.mu_grid.size))
        self._s1 = np.zeros_like(self._total)
        self._s0 = np.zeros_like(self._total)
        self._common = np.zeros_like(self._total)

    # Terms ----------------------------------------------------------------------------
    def set_tau_term(self, b: _TauBin, rows: np.ndarray) -> None:
        """Replace the τ_rel term of speed bin ``b`` (core τ_rel ``rows`` on the grid)."""
        self._set_term(b, self._tau_loglik(b, rows))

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

    def add_rolling_bound(self, obs: WindowObservation, omega: float) -> None:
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

    def add_onset(self, onset: CoastDownOnset) -> None:
        mid = 0.5 * (onset.omega_lo + onset.omega_hi)
        s = self.config.onset_rel_tol * mid
        oc = self._omega_c
        with np.errstate(invalid='ignore'):
            p = ndtr((oc - onset.omega_lo) / s) - ndtr((oc - onset.omega_hi) / s)
        p = np.where(np.isinf(oc), 0.0, p)
        loglik = np.log(np.maximum(p, 1e-300))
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

    def summary(self, omega: float, windows: int, backward: int, onsets: int,
                pending: int) -> FrictionEstimate:
        """
        Summarise the posterior (μ, γ, Ω_c, margin, text).

        Parameters
        ----------
        omega : float
            Speed of the last window (the margin's reference).
        windows, backward, onsets, pending : int
            Windows taken, of them with backward whirl, coast-down onsets, and τ_rel bins
            still waiting for their core columns.

        """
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
        om = omega
        p_whip = float(flat[oc_sorted <= om].sum()) if om > 0 else 0.0
        rpm = self.scale.speed_rpm
        width = cfg.mu_range[1] - cfg.mu_range[0]
        lower = bool(mu_lo > cfg.mu_range[0] + 0.02 * width) and windows > 0
        upper = bool(mu_hi < cfg.mu_range[1] - 0.05 * width)

        def ratio(oc: float) -> float:
            return om / oc if math.isfinite(oc) else 0.0

        est = FrictionEstimate(
            mu=float(mu_med), mu_lo=float(mu_lo), mu_hi=float(mu_hi),
            mu_min=float(allowed[0]), mu_max=float(allowed[-1]),
            mu_lower_bounded=lower and bool(backward or onsets),
            mu_upper_bounded=upper,
            gamma=float(g_med), gamma_lo=float(g_lo), gamma_hi=float(g_hi),
            mu_lim=float(ml_med), mu_lim_lo=float(ml_lo), mu_lim_hi=float(ml_hi),
            omega_c=float(oc_med), omega_c_lo=float(oc_lo), omega_c_hi=float(oc_hi),
            omega=float(om), speed_ratio=ratio(oc_med), speed_ratio_lo=ratio(oc_hi),
            speed_ratio_hi=ratio(oc_lo), omega_c_rpm=rpm(float(oc_med)),
            rpm_to_omega_c=rpm(float(oc_med) - om), rpm_to_omega_c_lo=rpm(float(oc_lo) - om),
            rpm_to_omega_c_hi=rpm(float(oc_hi) - om), p_whip_possible=p_whip,
            windows=windows, backward_windows=backward, onsets=onsets,
            pending_columns=pending, text='')
        return replace(est, text=self._text(est))

    def whip_speed(self, mu: float, gamma: float) -> float:
        """Ω_c at friction μ and γ (inf where μ ≤ μ_lim)."""
        m = self.machine
        oc = float(critical_speed(mu, m.beta, m.zeta, gamma, m.r0, m.rd))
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
        oc = self.whip_speed(m, est.gamma)
        n = f'{rpm(oc):.0f} rpm' if math.isfinite(oc) else 'no speed'
        # A lower bound that rounds to 0 says nothing a reader can use.
        head = (f'mu >= {est.mu_min:.3f}' if est.mu_lower_bounded and est.mu_min >= 5e-4
                else 'mu not constrained yet')
        return f'{head}: dry whip possible above {n} if mu >= {m:.3f}'

    def check_typed(self, mu: float, est: FrictionEstimate) -> TypedMuCheck:
        """Whether a typed μ is far outside the estimate ``est`` of this posterior."""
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
