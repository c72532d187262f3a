"""
The likelihood terms the friction posterior keeps, so that each can be replaced.

:class:`_TauBin` holds the τ_rel windows of one speed bin and :class:`_RollingBound` the
strongest closed-form rolling bound; :class:`rotor_monitor.friction.posterior.
FrictionPosterior` subtracts a term's old log-likelihood before it adds the new one.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np


@dataclass
class _TauBin:
    """The backward-whirl windows of one speed bin (stick–slip, or rolling)."""

    rolling: bool
    n: int = 0
    omega_sum: float = 0.0
    tau_sum: float = 0.0
    var_sum: float = 0.0
    loglik: Optional[np.ndarray] = None
    s1: Optional[np.ndarray] = None
    s0: Optional[np.ndarray] = None

    @property
    def omega(self) -> float:
        """Mean speed of the bin's windows."""
        return self.omega_sum / self.n


@dataclass
class _RollingBound:
    """The strongest closed-form rolling bound so far (per γ node) and its term."""

    bound: np.ndarray
    sigma: np.ndarray
    loglik: np.ndarray = field(repr=False)
