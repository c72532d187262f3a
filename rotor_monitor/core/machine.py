"""
The machine in SI units, its rules, and every conversion between SI and the model.

A field engineer describes a machine by its natural frequency, eccentricity, clearance
and contact radius in SI, the model's dimensionless coefficients β, ζ, γ, μ, and the
mounting angles of its two proximity probes. The model (docs/model.md) works in
nondimensional units: lengths R = r / e, time τ = ω2 t with ω2 = 2π f_n, speed
Ω = ω / ω2 and slip speed V_rel = v_rel / (e ω2). :class:`Machine` holds the SI
description once, checks the rules that make it a machine, and converts both ways; the
sim and the detector take their machine parameters from it (config/machine.yaml).

The fields carry their unit, range and meaning as dataclass metadata, so that the
nodes' parameter tables can be generated from them (:mod:`rotor_monitor.params`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
import math
from typing import Any, Optional, Tuple

from rotor_monitor.core.analytic import critical_speed
from rotor_monitor.core.params import MachineScale, RotorParams

#: Smallest |sin(a_y − a_x)| of the probe axes: below it the two axes are nearly parallel
#: and solving the readings for X and Y would amplify probe noise by more than 100 times.
#: Orthogonal probes are the usual mounting, but any non-parallel pair fixes X and Y.
MIN_PROBE_SIN = 0.01

#: Default linear range of the probes [m]: that of a 25 mm eddy-current probe (12.7 mm,
#: 0.5 in), gapped at its middle (readings clip at ±6.35 mm). The usual 8 mm probe is
#: linear over 2 mm (80 mil, about 0.25-2.3 mm of gap), ±1 mm about a mid-range gap:
#: enough for the rubs of the default machine (0.21 mm clearance, orbits to 2.1 times
#: it), but its soft stator (β 0.04) lets the dry whip reach 1.8 mm at 2400 rpm and
#: 3.8 mm at 5200 rpm (17 times the clearance), which an 8 mm probe would clip in every
#: window. The default is sized to the default machine's motion; a stiffer machine with
#: 8 mm probes sets 2e-3 (docs/sim.md).
PROBE_LINEAR_RANGE_M = 12.7e-3


class MachineError(ValueError):
    """
    A machine description that breaks a rule; the message starts with the field's name.

    Parameters
    ----------
    name : str
        The field (or the first one of a combination).
    reason : str
        Why the description is refused.

    """

    def __init__(self, name: str, reason: str) -> None:
        """Build the message ``'<name>: <reason>'``."""
        super().__init__(f'{name}: {reason}')
        self.name = name
        self.reason = reason


def _quantity(default: Any, unit: str, description: str, lo: Optional[float] = None,
              hi: Optional[float] = None) -> Any:
    """Declare a machine field with its unit, closed range and one-line meaning."""
    return field(default=default, metadata={'unit': unit, 'description': description,
                                            'lo': lo, 'hi': hi})


@dataclass(frozen=True)
class Machine:
    """
    One machine: SI geometry, model coefficients and probe mounting.

    The defaults are the paper's base set (β 0.04, ζ 0.05, γ 0.05, μ 0.2, R0 1.05,
    Rd 21) on f_n = 100 Hz and e = 0.2 mm, probes at 45° and 135°.

    Raises
    ------
    MachineError
        On construction, if a rule is broken (:meth:`check_machine`). Types and ranges
        are the parameter tables' job; a subclass that checks them first calls
        :meth:`check_machine` itself.

    """

    machine_name: str = _quantity('rotor_sim', '', 'hardware_id of the diagnostics '
                                  '(machine name)')
    natural_frequency_hz: float = _quantity(
        100.0, 'Hz', 'f_n = ω2/2π, natural frequency of the rotor on the stator at zero '
        'clearance', 0.1, 1.0e5)
    eccentricity_m: float = _quantity(0.2e-3, 'm', 'mass eccentricity e; lengths are '
                                      'R = r/e', 1.0e-9, 1.0)
    clearance_m: float = _quantity(0.21e-3, 'm', 'radial clearance r0 (R0 = r0/e)',
                                   1.0e-9, 1.0)
    disk_radius_m: float = _quantity(4.2e-3, 'm', 'disk radius at the contact r_d '
                                     '(Rd = r_d/e), > clearance_m', 1.0e-9, 10.0)
    beta: float = _quantity(0.04, '', 'shaft/contact stiffness ratio β = k_s/k_b',
                            0.0, 100.0)
    zeta: float = _quantity(0.05, '', 'damping ratio ζ, 2ζ = c_s/sqrt(m k_b)', 0.0, 10.0)
    gamma: float = _quantity(0.05, '', 'cross-coupling stiffness ratio γ = Q_s/k_b',
                             0.0, 10.0)
    mu: float = _quantity(0.2, '', 'Coulomb friction coefficient μ at the rub', 0.0, 10.0)
    probe_x_angle_deg: float = _quantity(45.0, 'deg', 'X probe axis, counterclockwise '
                                         'from +x of rotor_probe_plane', -360.0, 360.0)
    probe_y_angle_deg: float = _quantity(135.0, 'deg', 'Y probe axis, counterclockwise '
                                         'from +x; not parallel to the X probe',
                                         -360.0, 360.0)
    probe_linear_range_m: float = _quantity(
        PROBE_LINEAR_RANGE_M, 'm', 'linear range of each proximity probe, gapped at its '
        'middle: readings are linear within half of it either side of the set gap and '
        'clip beyond (a 25 mm probe by default; an 8 mm probe: 2e-3)', 1.0e-6, 10.0)

    def __post_init__(self) -> None:
        """Check the rules of a machine."""
        self.check_machine()

    @classmethod
    def field_names(cls) -> Tuple[str, ...]:
        """Return the names of the machine's own fields (the machine parameters)."""
        return tuple(f.name for f in fields(Machine))

    @property
    def machine(self) -> 'Machine':
        """Return the machine part alone (of a node configuration that extends it)."""
        return Machine(**{n: getattr(self, n) for n in Machine.field_names()})

    def check_machine(self) -> None:
        """
        Check the rules that make the description a machine the model accepts.

        Raises
        ------
        MachineError
            For an empty name, a clearance not below the disk radius, (nearly) parallel
            probes, or values the nondimensional model refuses.

        """
        if not self.machine_name.strip():
            raise MachineError('machine_name', 'must not be empty')
        if self.clearance_m >= self.disk_radius_m:
            raise MachineError('clearance_m', f'clearance {self.clearance_m:g} m must be '
                                              f'smaller than disk_radius_m '
                                              f'{self.disk_radius_m:g} m')
        s = math.sin(math.radians(self.probe_y_angle_deg - self.probe_x_angle_deg))
        if abs(s) < MIN_PROBE_SIN:
            raise MachineError('probe_y_angle_deg', f'the probes must not be parallel: Y at '
                                                    f'{self.probe_y_angle_deg:g}° and X at '
                                                    f'{self.probe_x_angle_deg:g}° give '
                                                    f'|sin(difference)| = {abs(s):.3g} < '
                                                    f'{MIN_PROBE_SIN}; they cannot fix X '
                                                    'and Y')
        try:
            self.rotor_params(0.0)
        except ValueError as exc:
            raise MachineError('eccentricity_m', f'the machine model refuses the '
                                                 f'geometry: {exc}') from exc

    # -- the scale ------------------------------------------------------------------------
    @property
    def scale(self) -> MachineScale:
        """Natural frequency and eccentricity: the map between SI and the model."""
        return MachineScale(self.natural_frequency_hz, self.eccentricity_m)

    @property
    def omega2(self) -> float:
        """ω2 = 2π f_n [rad/s]."""
        return self.scale.omega2

    @property
    def r0(self) -> float:
        """Nondimensional clearance R0 = r0 / e."""
        return self.clearance_m / self.eccentricity_m

    @property
    def rd(self) -> float:
        """Nondimensional disk radius Rd = r_d / e."""
        return self.disk_radius_m / self.eccentricity_m

    @property
    def probe_angles_rad(self) -> Tuple[float, float]:
        """Mounting angles of the X and Y probes [rad]."""
        return math.radians(self.probe_x_angle_deg), math.radians(self.probe_y_angle_deg)

    # -- model parameters -----------------------------------------------------------------
    def rotor_params(self, speed_rpm: float, unbalance: bool = True) -> RotorParams:
        """
        Return the nondimensional model parameters at a speed.

        Raises
        ------
        ValueError
            With RotorParams' reason if the model refuses the values.

        """
        return RotorParams(beta=self.beta, zeta=self.zeta, gamma=self.gamma, mu=self.mu,
                           r0=self.r0, rd=self.rd, omega=self.omega(speed_rpm),
                           unbalance=unbalance)

    def critical_speed(self) -> float:
        """Ω_c of Eq. (19) (NaN where μ ≤ μ_lim: no pure rolling at any speed)."""
        return float(critical_speed(self.mu, self.beta, self.zeta, self.gamma, self.r0,
                                    self.rd))

    # -- conversions ----------------------------------------------------------------------
    def omega(self, speed_rpm: float) -> float:
        """Nondimensional speed Ω of a rotor speed in rpm."""
        return self.scale.omega_from_rpm(speed_rpm)

    def rpm(self, omega: float) -> float:
        """Rotor speed [rpm] of a nondimensional speed Ω (rpm = 60 f_n Ω)."""
        return omega * (60.0 * self.natural_frequency_hz)

    def tau(self, t_s: float) -> float:
        """Nondimensional time τ = ω2 t of a time in seconds."""
        return self.scale.to_tau(t_s)

    def length_m(self, radius: Any) -> Any:
        """Length r = e R [m] of a nondimensional length (scalar or array)."""
        return radius * self.eccentricity_m

    def slip_speed_m_s(self, vrel: Any) -> Any:
        """Slip speed v_rel = V_rel e ω2 [m/s] of a nondimensional one."""
        return vrel * (self.eccentricity_m * self.omega2)

    def whirl_hz(self, whirl_speed: float) -> float:
        """Whirl frequency φ' f_n [Hz] of a nondimensional whirl speed φ'."""
        return whirl_speed * self.natural_frequency_hz
