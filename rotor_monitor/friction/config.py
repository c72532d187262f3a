"""
Settings of the friction estimator: prior, grid and error model (:class:`FrictionConfig`).

:class:`rotor_monitor.friction.estimator.FrictionEstimator` takes one.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Tuple


@dataclass(frozen=True)
class FrictionConfig:
    """
    Prior, grid and error model of :class:`FrictionEstimator`.

    Parameters
    ----------
    mu_range : (float, float)
        Uniform prior of μ.
    n_mu : int
        μ grid points.
    gamma : float or None
        γ of the machine when known; None estimates it jointly over ``gamma_range``.
    gamma_range : (float, float)
        Uniform prior of γ when it is estimated.
    n_gamma : int
        γ grid points when it is estimated.
    tau_sys_sigma : float
        Systematic error of the detector's τ_rel, shared by all windows of a speed bin.
    outlier : float
        Weight of a uniform outlier density on τ_rel (misread windows).
    bound_rel_tol : float
        Relative model tolerance of the closed-form rolling bound (the unbalance it
        neglects).
    onset_rel_tol : float
        Relative tolerance of the coast-down onset speed against Eq. (19) (on slow
        coast-downs the core loses the last sticking 0.1–0.3 % above Ω_c).
    lag_tau : float
        Longest time (τ) backward whirl outlives Ω_c on a falling speed: on a ramp the
        rotor still sticks for up to ~47 τ below Ω_c in the core's coast-downs
        (docs/friction.md).  Onset brackets and rolling bounds are widened upward by the
        window's ramp rate times this.
    max_gap : float
        Largest start-to-start distance of two windows, in window lengths, that still
        counts as consecutive for an onset.
    min_backward_run : int
        Consecutive backward-whirl windows needed before a loss counts as an onset (a
        single misread window is no dry whip to lose).
    rolling_reads_from : float
        Lowest true τ_rel the detector may report as pure rolling (0: any backward
        whirl).  The detector reads a window as rolling whenever its slips stay below
        its slip-speed resolution (about 0.04–0.07 with 1 µm probe noise): through the
        real WindowAnalyzer stick–slip of τ_rel 0.78–0.89 read as rolling, and just
        above Ω_c, where slip speeds scale with Ω Rd, stick–slip of τ_rel 0.36–0.49 did
        in the core-truth benchmark (docs/friction.md).  A rolling reading therefore
        only says that backward whirl exists at that speed.
    tau_common_sigma : float
        Part of the detector's τ_rel error common to all speed bins (a method bias);
        marginalised exactly (Gaussian), so many bins do not average it away.
    level : float
        Credibility of the reported intervals.
    edge_points : int
        Half-width (grid points) of the dilation over μ of a rolling reading's
        likelihood: the class edges of the columns at the two ends of a speed bin are
        interpolated by the nearer one.
    reference_mu : float or None
        μ of the "dry whip possible above N rpm if μ ≥ M" text while μ has no upper
        bound from the data (usually the μ typed into the detector).

    """

    mu_range: Tuple[float, float] = (0.0, 1.0)
    n_mu: int = 2001
    gamma: Optional[float] = 0.05
    gamma_range: Tuple[float, float] = (0.0, 0.15)
    n_gamma: int = 16
    tau_sys_sigma: float = 0.01
    outlier: float = 0.01
    bound_rel_tol: float = 0.01
    onset_rel_tol: float = 0.005
    lag_tau: float = 60.0
    max_gap: float = 1.6
    min_backward_run: int = 3
    rolling_reads_from: float = 0.0
    tau_common_sigma: float = 0.01
    level: float = 0.95
    edge_points: int = 3
    reference_mu: Optional[float] = None

    def __post_init__(self) -> None:
        lo, hi = self.mu_range
        if not (0.0 <= lo < hi and math.isfinite(hi)) or self.n_mu < 11:
            raise ValueError(f'friction config: mu_range must satisfy 0 <= lo < hi < inf and '
                             f'n_mu >= 11, got {self.mu_range!r}, {self.n_mu!r}')
        if self.gamma is not None and not (math.isfinite(self.gamma) and self.gamma >= 0):
            raise ValueError(f'friction config: gamma must be >= 0 or None, got '
                             f'{self.gamma!r}')
        if not 0.0 < self.level < 1.0:
            raise ValueError(f'friction config: level must be in (0, 1), got {self.level!r}')
        if self.tau_sys_sigma < 0 or not 0.0 <= self.outlier < 1.0:
            raise ValueError('friction config: tau_sys_sigma >= 0 and 0 <= outlier < 1')
