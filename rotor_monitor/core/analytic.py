"""
Closed-form results of the rotor/stator rubbing model (docs/model.md, paper Eqs. 6, 9, 18, 19).

Every function broadcasts over numpy arrays.  The polar contact state is
x = (x1, x2, x3, x4, θ) = (R, R', φ, φ', Ωτ mod 2π) along the last axis.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np
from numpy.typing import ArrayLike

from rotor_monitor.core.params import RotorParams


def rolling_radius(omega: ArrayLike, beta: ArrayLike = 0.04, r0: ArrayLike = 1.05,
                   rd: ArrayLike = 21.0) -> np.ndarray:
    """
    Steady pure-rolling (dry whip) radius without unbalance.

    The positive root of (β + 1) R² − R0 R − Ω² Rd² = 0, from the radial equation with
    R' = 0 and φ' = −Ω Rd / R.

    Parameters
    ----------
    omega, beta, r0, rd : array_like
        Speed Ω, stiffness ratio β, clearance R0 and disk radius Rd.

    Returns
    -------
    numpy.ndarray
        Rolling radius R (≥ R0 / (β + 1)); it is a contact solution only where R > R0.

    """
    omega, beta, r0, rd = (np.asarray(v, dtype=float) for v in (omega, beta, r0, rd))
    k = beta + 1.0
    return (r0 + np.sqrt(r0 * r0 + 4.0 * k * omega * omega * rd * rd)) / (2.0 * k)


def rolling_whirl_speed(omega: ArrayLike, beta: ArrayLike = 0.04, r0: ArrayLike = 1.05,
                        rd: ArrayLike = 21.0) -> np.ndarray:
    """Whirl speed φ' = −Ω Rd / R of steady pure rolling (negative: backward whirl)."""
    omega = np.asarray(omega, dtype=float)
    return -omega * np.asarray(rd, dtype=float) / rolling_radius(omega, beta, r0, rd)


def mu_lim(beta: ArrayLike = 0.04, zeta: ArrayLike = 0.05, gamma: ArrayLike = 0.05
           ) -> np.ndarray:
    """Lower limit μ_lim = 2ζ sqrt(β + 1) + γ of the friction that can sustain rolling."""
    beta, zeta, gamma = (np.asarray(v, dtype=float) for v in (beta, zeta, gamma))
    return 2.0 * zeta * np.sqrt(beta + 1.0) + gamma


def eq18_coefficients(mu: ArrayLike, beta: ArrayLike = 0.04, zeta: ArrayLike = 0.05,
                      gamma: ArrayLike = 0.05, r0: ArrayLike = 1.05, rd: ArrayLike = 21.0
                      ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Coefficients (a, b, c) of the paper's Eq. (18), a Ω² + b Ω + c = 0.

    a = [4ζ²(β+1) − (γ−μ)²] Rd²,  b = [(γ−μ) + 2μ(β+1)] 2ζ R0 Rd,  c = (γ + μβ) μ R0².
    """
    mu, beta, zeta, gamma, r0, rd = (
        np.asarray(v, dtype=float) for v in (mu, beta, zeta, gamma, r0, rd))
    a = (4.0 * zeta ** 2 * (beta + 1.0) - (gamma - mu) ** 2) * rd ** 2
    b = ((gamma - mu) + 2.0 * mu * (beta + 1.0)) * 2.0 * zeta * r0 * rd
    c = (gamma + mu * beta) * mu * r0 ** 2
    return a, b, c


def critical_speed(mu: ArrayLike, beta: ArrayLike = 0.04, zeta: ArrayLike = 0.05,
                   gamma: ArrayLike = 0.05, r0: ArrayLike = 1.05, rd: ArrayLike = 21.0
                   ) -> np.ndarray:
    """
    Critical speed Ω_c for continuous pure rolling, the paper's Eq. (19).

    Ω_c = R0 [ζ(γ + μ + 2μβ) + (μ − γ) sqrt(ζ² + γμ + μ²β)] / (Rd [(μ − γ)² − 4ζ²(β + 1)])

    Without unbalance, friction holds pure rolling for Ω ≥ Ω_c.

    Returns
    -------
    numpy.ndarray
        Ω_c, NaN where μ ≤ μ_lim (no rolling at any speed); Ω_c → ∞ as μ → μ_lim⁺.

    """
    mu, beta, zeta, gamma, r0, rd = (
        np.asarray(v, dtype=float) for v in (mu, beta, zeta, gamma, r0, rd))
    den = rd * ((mu - gamma) ** 2 - 4.0 * zeta ** 2 * (beta + 1.0))
    num = r0 * (zeta * (gamma + mu + 2.0 * mu * beta)
                + (mu - gamma) * np.sqrt(zeta ** 2 + gamma * mu + mu ** 2 * beta))
    valid = mu > mu_lim(beta, zeta, gamma)
    with np.errstate(divide='ignore', invalid='ignore'):
        out = np.where(valid, num / np.where(valid, den, 1.0), np.nan)
    return out


def rolling_holds(omega: ArrayLike, p: RotorParams) -> np.ndarray:
    """
    Whether friction can hold steady pure rolling at Ω (unbalance neglected).

    True where the rolling radius is a contact solution (R > R0) and
    μ (R − R0) ≥ 2ζ Ω Rd + γ R, i.e. L_F1 H ≤ 0 on the rolling orbit.
    """
    omega = np.asarray(omega, dtype=float)
    r = rolling_radius(omega, p.beta, p.r0, p.rd)
    return (r > p.r0) & (p.mu * (r - p.r0) >= 2.0 * p.zeta * omega * p.rd + p.gamma * r)


def _split(x: ArrayLike):
    x = np.asarray(x, dtype=float)
    return x[..., 0], x[..., 1], x[..., 2], x[..., 3], x[..., 4]


def lf1h(x: ArrayLike, p: RotorParams) -> np.ndarray:
    """L_F1 H = Ω² sin(θ − x3) − 2ζ x1 x4 − x2 x4 + γ x1 − μ (x1 − R0), in contact."""
    x1, x2, x3, x4, th = _split(x)
    return (p.forcing * np.sin(th - x3) - 2.0 * p.zeta * x1 * x4 - x2 * x4 + p.gamma * x1
            - p.mu * (x1 - p.r0))


def lf2h(x: ArrayLike, p: RotorParams) -> np.ndarray:
    """L_F2 H = L_F1 H + 2μ (x1 − R0), in contact."""
    x1 = np.asarray(x, dtype=float)[..., 0]
    return lf1h(x, p) + 2.0 * p.mu * (x1 - p.r0)


def f1(x: ArrayLike, p: RotorParams) -> np.ndarray:
    """Vector field F1 (slip with V_rel > 0, in contact) at polar states x."""
    x1, x2, x3, x4, th = _split(x)
    fc, fs = p.forcing * np.cos(th - x3), p.forcing * np.sin(th - x3)
    return np.stack([
        x2,
        fc - 2.0 * p.zeta * x2 - (p.beta + 1.0) * x1 + x1 * x4 ** 2 + p.r0,
        x4,
        fs / x1 - 2.0 * p.zeta * x4 - 2.0 * x2 * x4 / x1 + p.gamma - p.mu * (1.0 - p.r0 / x1),
        np.full_like(x1, p.omega),
    ], axis=-1)


def l2f1h(x: ArrayLike, p: RotorParams) -> np.ndarray:
    """
    Second Lie derivative L²_F1 H = ∇(L_F1 H) · F1 (paper Eq. 9), in contact.

    Its sign at a point where H = 0 and L_F1 H = 0 decides a grazing/crossing–sliding
    bifurcation (> 0: the orbit leaves Σs into S1 tangentially).
    """
    x1, x2, x3, x4, th = _split(x)
    dx = f1(x, p)
    fcos = p.forcing * np.cos(th - x3)
    grad = (-2.0 * p.zeta * x4 + p.gamma - p.mu, -x4, -fcos, -2.0 * p.zeta * x1 - x2, fcos)
    return sum(g * dx[..., i] for i, g in enumerate(grad))
