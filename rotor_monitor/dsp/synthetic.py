"""
Synthetic probe-plane signals with known answers, for tests, benchmarks and demos.

* :func:`whirl_orbit`: a sum of whirl circles z = c + Σ A_k exp(i 2π f_k t) (positive f
  forward, negative backward) — known full-spectrum lines and 1X ellipse.
* :func:`rubbing_orbit`: a shaft in contact on a circle of constant radius R whose slip
  speed is a prescribed function of the relative angle, V_rel = g(ψ), ψ = θ − φ — known
  V_rel, φ', sticking intervals (g = 0) and τ_rel.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Callable, Sequence, Tuple

import numpy as np

from rotor_monitor.core.params import MachineScale


def whirl_orbit(n: int, sample_rate_hz: float, lines: Sequence[Tuple[complex, float]],
                offset: complex = 0j) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Return (t, x, y) of z = offset + Σ A exp(i 2π f t) sampled at t = k / fs.

    Parameters
    ----------
    n : int
        Number of samples.
    sample_rate_hz : float
        Sample rate [Hz].
    lines : sequence of (complex, float)
        (A, f): complex 0-pk phasor (circle radius |A|, angle at t = 0) and whirl
        frequency [Hz], positive forward (counterclockwise), negative backward.
    offset : complex
        Static position c.

    Returns
    -------
    tuple of numpy.ndarray
        Times [s], x and y in the unit of the phasors.

    """
    t = np.arange(n) / float(sample_rate_hz)
    z = np.full(n, complex(offset))
    for a, f in lines:
        z = z + complex(a) * np.exp(2j * math.pi * f * t)
    return t, z.real.copy(), z.imag.copy()


@dataclass(frozen=True)
class RubbingOrbit:
    """
    A synthetic rubbing orbit and its exact kinematics.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s].
    x_m, y_m : numpy.ndarray
        Shaft position [m] (no noise).
    phase : numpy.ndarray
        Rotor angle θ = Ω τ wrapped to [0, 2π).
    vrel, dphi, psi : numpy.ndarray
        Exact V_rel, φ' and ψ = θ − φ (unwrapped) at the samples.
    tau_rel : float
        Exact fraction of the samples with V_rel = 0.

    """

    t: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    phase: np.ndarray
    vrel: np.ndarray
    dphi: np.ndarray
    psi: np.ndarray
    tau_rel: float


def rubbing_orbit(n: int, sample_rate_hz: float, omega: float, radius: float,
                  vrel_of_psi: Callable[[np.ndarray], np.ndarray], rd: float = 21.0,
                  scale: MachineScale = MachineScale(), psi0: float = 0.0,
                  grid: int = 20000) -> RubbingOrbit:
    """
    Build a constant-radius contact orbit whose slip speed is V_rel = g(ψ).

    φ' = (g(ψ) − Ω Rd) / R and ψ' = Ω − φ' (τ time, must stay > 0).  The time is
    obtained as τ(ψ) = ∫ dψ / ψ' on a fine ψ grid (``grid`` points per turn, trapezoid
    rule) and inverted by interpolation at the sample times.  Where g = 0 the shaft
    rolls (sticks).

    Parameters
    ----------
    n : int
        Number of samples.
    sample_rate_hz : float
        Sample rate [Hz].
    omega : float
        Nondimensional rotor speed Ω.
    radius : float
        Nondimensional orbit radius R (> R0 for contact).
    vrel_of_psi : callable
        g(ψ), vectorised, 2π-periodic.
    rd : float
        Nondimensional contact radius Rd.
    scale : MachineScale
        e and f_n.
    psi0 : float
        ψ at t = 0.
    grid : int
        ψ grid points per turn.

    Returns
    -------
    RubbingOrbit

    Raises
    ------
    ValueError
        If ψ' = Ω − φ' is not positive everywhere.

    """
    tau = np.arange(n) * scale.omega2 / sample_rate_hz
    turns = 1
    while True:
        g = np.linspace(psi0, psi0 + 2.0 * math.pi * turns, grid * turns + 1)
        rate = omega - (np.asarray(vrel_of_psi(g), dtype=float) - omega * rd) / radius
        if not (rate > 0).all():
            raise ValueError("rubbing_orbit: ψ' = Ω − φ' must stay > 0")
        inv = 1.0 / rate
        tau_g = np.concatenate(([0.0], np.cumsum(0.5 * (inv[1:] + inv[:-1]) * np.diff(g))))
        if tau_g[-1] >= tau[-1]:
            break
        turns = int(math.ceil(turns * 1.5 * tau[-1] / tau_g[-1])) + 1
    psi = np.interp(tau, tau_g, g)
    theta = omega * tau
    phi = theta - psi
    vrel = np.asarray(vrel_of_psi(psi), dtype=float)
    dphi = (vrel - omega * rd) / radius
    e = scale.eccentricity_m
    return RubbingOrbit(t=np.arange(n) / sample_rate_hz, x_m=e * radius * np.cos(phi),
                        y_m=e * radius * np.sin(phi), phase=np.mod(theta, 2.0 * math.pi),
                        vrel=vrel, dphi=dphi, psi=psi, tau_rel=float(np.mean(vrel == 0.0)))
