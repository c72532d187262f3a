"""
Validated parameters of the nondimensional rotor/stator model and its physical scale.

The model is the one of Lu et al. (Appl. Sci. 2024, 14, 7338), restated in docs/model.md:

    R'' + 2ζR' + βR − Rφ'² + Θ(R − R0)               = Ω² cos(Ωτ − φ)
    Rφ'' + 2ζRφ' + 2R'φ' − γR + Θμ(R − R0) sgn(V_rel) = Ω² sin(Ωτ − φ)
    V_rel = Ω Rd + φ' R
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
import math
from typing import Any, Dict

# (name, lower bound, lower bound included, upper bound, upper included, meaning)
_RANGES = {
    'beta': (0.0, True, math.inf, False, 'shaft/contact stiffness ratio k_s/k_b'),
    'zeta': (0.0, True, math.inf, False, 'damping ratio c_s / (2 sqrt(m k_b))'),
    'gamma': (0.0, True, math.inf, False, 'cross-coupling stiffness ratio Q_s/k_b'),
    'mu': (0.0, True, math.inf, False, 'Coulomb friction coefficient'),
    'r0': (0.0, False, math.inf, False, 'clearance r0/e'),
    'rd': (0.0, False, math.inf, False, 'disk radius at the contact r_d/e'),
    'omega': (0.0, True, math.inf, False, 'rotor speed ω/ω2'),
}


def _check_range(name: str, value: Any) -> float:
    lo, lo_incl, hi, hi_incl, meaning = _RANGES[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f'{name} ({meaning}) must be a real number, got {value!r}')
    value = float(value)
    lo_txt = ('[' if lo_incl else '(') + f'{lo:g}'
    hi_txt = f'{hi:g}' + (']' if hi_incl else ')')
    ok = math.isfinite(value) and (value >= lo if lo_incl else value > lo) and (
        value <= hi if hi_incl else value < hi)
    if not ok:
        raise ValueError(
            f'{name} ({meaning}) must be finite and in {lo_txt}, {hi_txt}; got {value!r}')
    return value


@dataclass(frozen=True)
class RotorParams:
    """
    Nondimensional parameters of the Jeffcott rotor rubbing on a flexible stator.

    Defaults are the paper's base set (β = 0.04, ζ = 0.05, R0 = 1.05, Rd = 20 R0) at the
    stick–slip case of its Fig. 6 (γ = 0.05, μ = 0.2, Ω = 0.4).

    Parameters
    ----------
    beta : float
        Shaft to contact stiffness ratio β = k_s / k_b, ≥ 0.
    zeta : float
        Damping ratio ζ, 2ζ = c_s / sqrt(m k_b), ≥ 0.
    gamma : float
        Cross-coupling stiffness γ = Q_s / k_b, ≥ 0.
    mu : float
        Coulomb friction coefficient μ, ≥ 0.
    r0 : float
        Nondimensional radial clearance R0 = r0 / e, > 0.
    rd : float
        Nondimensional disk radius at the contact Rd = r_d / e, > 0.
    omega : float
        Nondimensional rotor speed Ω = ω / ω2, ≥ 0.
    unbalance : bool
        Whether the unbalance forcing Ω² (cos, sin)(Ωτ − φ) acts.  The analytic rolling
        results of the paper neglect it; switching it off reproduces them exactly.

    Raises
    ------
    ValueError
        If a value is not a finite real number in its allowed range; the message names the
        parameter and the range.

    """

    beta: float = 0.04
    zeta: float = 0.05
    gamma: float = 0.05
    mu: float = 0.2
    r0: float = 1.05
    rd: float = 21.0
    omega: float = 0.4
    unbalance: bool = True

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == 'unbalance':
                if not isinstance(self.unbalance, (bool, int)) or isinstance(
                        self.unbalance, float):
                    raise ValueError(f'unbalance must be a bool, got {self.unbalance!r}')
                object.__setattr__(self, 'unbalance', bool(self.unbalance))
                continue
            object.__setattr__(self, f.name, _check_range(f.name, getattr(self, f.name)))
        if self.r0 >= self.rd:
            raise ValueError(
                f'r0 (clearance, {self.r0:g}) must be smaller than rd (disk radius at the '
                f'contact, {self.rd:g})')

    def replace(self, **changes: Any) -> 'RotorParams':
        """Return a validated copy with some fields changed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f'unknown parameter(s): {", ".join(sorted(unknown))}')
        return replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        """Return the parameters as a plain dict (JSON-serialisable)."""
        return asdict(self)

    @property
    def forcing(self) -> float:
        """Amplitude of the unbalance forcing, Ω² or 0 without unbalance."""
        return self.omega ** 2 if self.unbalance else 0.0


@dataclass(frozen=True)
class MachineScale:
    """
    Physical scale that maps the nondimensional model onto a machine.

    Parameters
    ----------
    natural_frequency_hz : float
        f_n = ω2 / 2π, natural frequency of the rotor on the stator at zero clearance [Hz].
    eccentricity_m : float
        Mass eccentricity e [m]; displacements are r = e R.

    Notes
    -----
    The defaults (f_n = 100 Hz, e = 0.2 mm) put the paper's base set R0 = 1.05, Rd = 21 on
    a small test rig: clearance r0 = 0.21 mm, contact radius r_d = 4.2 mm, Ω = 1 at
    6000 rpm, backward whirl lines up to about 250 Hz.

    Nondimensional time is τ = ω2 t, speed Ω = ω / ω2, lengths R = r / e and slip speed
    V_rel = v_rel / (e ω2).

    """

    natural_frequency_hz: float = 100.0
    eccentricity_m: float = 0.2e-3

    def __post_init__(self) -> None:
        for name, value in (('natural_frequency_hz', self.natural_frequency_hz),
                            ('eccentricity_m', self.eccentricity_m)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite number > 0, got {value!r}')
            object.__setattr__(self, name, float(value))

    @property
    def omega2(self) -> float:
        """ω2 = 2π f_n [rad/s]."""
        return 2.0 * math.pi * self.natural_frequency_hz

    def to_tau(self, t_s: float) -> float:
        """Convert seconds to nondimensional time τ = ω2 t."""
        return t_s * self.omega2

    def to_seconds(self, tau: float) -> float:
        """Convert nondimensional time τ to seconds."""
        return tau / self.omega2

    def speed_rad_s(self, omega: float) -> float:
        """Rotor speed ω = Ω ω2 [rad/s] of a nondimensional speed Ω."""
        return omega * self.omega2

    def speed_rpm(self, omega: float) -> float:
        """Rotor speed [rpm] of a nondimensional speed Ω."""
        return omega * self.omega2 * 60.0 / (2.0 * math.pi)

    def omega_from_rpm(self, rpm: float) -> float:
        """Nondimensional speed Ω of a rotor speed in rpm."""
        return rpm * 2.0 * math.pi / 60.0 / self.omega2
