"""
Parameters of the simulated probe driver (``sim`` node), validated without ROS.

Convention: the machine is described the way a field engineer thinks of it, in SI and
rpm, plus the dimensionless model coefficients of MODEL.md:

* ``natural_frequency_hz`` f_n = ω2 / 2π and ``eccentricity_m`` e set the scale;
* ``clearance_m`` r0 and ``disk_radius_m`` r_d give R0 = r0 / e and Rd = r_d / e;
* ``speed_rpm`` (or the ramp speeds) give Ω = ω / ω2 with ω = 2π rpm / 60;
* ``beta``, ``zeta``, ``gamma``, ``mu`` are β, ζ, γ, μ of the model.

The defaults are the paper's base set (β 0.04, ζ 0.05, γ 0.05, μ 0.2, R0 1.05, Rd 21) on
f_n = 100 Hz and e = 0.2 mm, i.e. r0 = 0.21 mm and r_d = 4.2 mm, at Ω = 0.4 (2400 rpm),
sampled at 10 kHz in blocks of 2048 samples (0.2 s: per-block publishing costs stay
well below the integrator's, see benchmarks/bench_sim_node.py).

:data:`PARAMS` is the single table of every parameter (default, unit, range, whether it
may change at run time); the node declares its ROS parameters from it, and
:class:`SimConfig` checks single values and combinations, raising :class:`ConfigError`
whose message names the parameter.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Dict, Tuple

from rotor_monitor.core.params import MachineScale, RotorParams
from rotor_monitor.node_params import ConfigError, ParamConfig, ParamSpec
from rotor_monitor.stream import MAX_BLOCK_SIZE

PROFILES = ('constant', 'ramp')
INITIAL_WHIRL = ('backward', 'forward')
#: Minimum samples per period of the fastest expected motion (f_n or the 1X speed).
MIN_SAMPLES_PER_PERIOD = 4.0
#: Tolerance on the right angle between the two probes [deg].
ORTHOGONAL_TOL_DEG = 1e-6


_P = ParamSpec
PARAMS: Tuple[ParamSpec, ...] = (
    _P('machine_name', 'rotor_sim', '', 'hardware_id of the diagnostics (machine name)'),
    _P('natural_frequency_hz', 100.0, 'Hz', 'f_n = ω2/2π, natural frequency of the rotor on '
       'the stator at zero clearance', 0.1, 1.0e5),
    _P('eccentricity_m', 0.2e-3, 'm', 'mass eccentricity e; lengths are R = r/e',
       1.0e-9, 1.0),
    _P('clearance_m', 0.21e-3, 'm', 'radial clearance r0 (R0 = r0/e)', 1.0e-9, 1.0),
    _P('disk_radius_m', 4.2e-3, 'm', 'disk radius at the contact r_d (Rd = r_d/e), '
       '> clearance_m', 1.0e-9, 10.0),
    _P('beta', 0.04, '', 'shaft/contact stiffness ratio β = k_s/k_b', 0.0, 100.0),
    _P('zeta', 0.05, '', 'damping ratio ζ, 2ζ = c_s/sqrt(m k_b)', 0.0, 10.0),
    _P('gamma', 0.05, '', 'cross-coupling stiffness ratio γ = Q_s/k_b', 0.0, 10.0,
       runtime=True),
    _P('mu', 0.2, '', 'Coulomb friction coefficient μ at the rub', 0.0, 10.0, runtime=True),
    _P('unbalance', True, '', 'whether the unbalance forcing Ω² acts (false reproduces the '
       "paper's analytic rolling results)"),
    _P('initial_whirl', 'backward', '', "start state: 'backward' (rolling on Σs) or "
       "'forward' (small forward orbit)", choices=INITIAL_WHIRL),
    _P('profile', 'constant', '', "speed profile: 'constant' (speed_rpm) or 'ramp' "
       '(ramp_start_rpm to ramp_end_rpm at ramp_rate_rpm_per_s, then hold)',
       choices=PROFILES, runtime=True),
    _P('speed_rpm', 2400.0, 'rpm', 'rotor speed of the constant profile (Ω = ω/ω2)',
       0.0, 1.0e6, runtime=True),
    _P('ramp_start_rpm', 300.0, 'rpm', 'ramp: speed when the ramp starts', 0.0, 1.0e6,
       runtime=True),
    _P('ramp_end_rpm', 3000.0, 'rpm', 'ramp: final speed, held afterwards', 0.0, 1.0e6,
       runtime=True),
    _P('ramp_rate_rpm_per_s', 300.0, 'rpm/s', 'ramp: rate of speed change (> 0)',
       0.0, 1.0e6, runtime=True),
    _P('sample_rate_hz', 10000.0, 'Hz', 'probe sample rate', 1.0, 1.0e7),
    _P('block_size', 2048, 'samples', 'samples per published block',
       1, MAX_BLOCK_SIZE),
    _P('probe_x_angle_deg', 45.0, 'deg', 'X probe axis, counterclockwise from +x of '
       'rotor_probe_plane', -360.0, 360.0),
    _P('probe_y_angle_deg', 135.0, 'deg', 'Y probe axis, counterclockwise from +x; '
       'orthogonal to the X probe (±90°)', -360.0, 360.0),
    _P('noise_m_rms', 1.0e-6, 'm', 'white Gaussian probe noise, rms per probe', 0.0, 1.0),
    _P('noise_seed', 0, '', 'seed of the noise generator (numpy default_rng)',
       0, 2 ** 31 - 1),
    _P('runout_m', 0.0, 'm', 'amplitude of a once-per-revolution runout of the probe '
       'track (rotor-fixed)', 0.0, 1.0),
    _P('runout_angle_deg', 0.0, 'deg', 'rotor angle of the runout high spot from the '
       'keyphasor mark', -360.0, 360.0),
    _P('rate_factor', 1.0, '', 'pacing: 1 real time, > 1 faster, 0 as fast as possible; '
       '/clock is published unless it is 1', 0.0, 1.0e4),
    _P('reliable', False, '', 'reliable QoS for probes and rotor_state instead of '
       'sensor-data (best effort)'),
    _P('qos_depth', 5, 'messages', 'history depth of the probes and rotor_state '
       'publishers', 1, 10000),
    _P('duration_s', 0.0, 's', 'simulated time after which the node exits with status 0 '
       '(0: run until stopped)', 0.0, 1.0e9),
)
PARAM_BY_NAME: Dict[str, ParamSpec] = {p.name: p for p in PARAMS}
RUNTIME_PARAMS = tuple(p.name for p in PARAMS if p.runtime)


def _angle_diff_deg(a: float, b: float) -> float:
    """Return (b − a) wrapped to [0, 360)."""
    return (b - a) % 360.0


@dataclass(frozen=True)
class SimConfig(ParamConfig):
    """
    Validated configuration of the sim node (see :data:`PARAMS` for every field).

    Raises
    ------
    ConfigError
        On construction, if a value has the wrong type or range, or a combination is
        invalid (clearance not below the disk radius, non-orthogonal probes, a sample rate
        too low for the fastest motion, a zero ramp rate, ...).

    """

    _params = PARAM_BY_NAME

    machine_name: str = 'rotor_sim'
    natural_frequency_hz: float = 100.0
    eccentricity_m: float = 0.2e-3
    clearance_m: float = 0.21e-3
    disk_radius_m: float = 4.2e-3
    beta: float = 0.04
    zeta: float = 0.05
    gamma: float = 0.05
    mu: float = 0.2
    unbalance: bool = True
    initial_whirl: str = 'backward'
    profile: str = 'constant'
    speed_rpm: float = 2400.0
    ramp_start_rpm: float = 300.0
    ramp_end_rpm: float = 3000.0
    ramp_rate_rpm_per_s: float = 300.0
    sample_rate_hz: float = 10000.0
    block_size: int = 2048
    probe_x_angle_deg: float = 45.0
    probe_y_angle_deg: float = 135.0
    noise_m_rms: float = 1.0e-6
    noise_seed: int = 0
    runout_m: float = 0.0
    runout_angle_deg: float = 0.0
    rate_factor: float = 1.0
    reliable: bool = False
    qos_depth: int = 5
    duration_s: float = 0.0

    def __post_init__(self) -> None:
        """Check types, ranges and combinations."""
        self._check_fields()
        if not self.machine_name.strip():
            raise ConfigError('machine_name', 'must not be empty')
        if self.clearance_m >= self.disk_radius_m:
            raise ConfigError('clearance_m', f'clearance {self.clearance_m:g} m must be '
                                             f'smaller than disk_radius_m '
                                             f'{self.disk_radius_m:g} m')
        diff = _angle_diff_deg(self.probe_x_angle_deg, self.probe_y_angle_deg)
        if min(abs(diff - 90.0), abs(diff - 270.0)) > ORTHOGONAL_TOL_DEG:
            raise ConfigError('probe_y_angle_deg', f'the probes must be orthogonal: Y at '
                                                   f'{self.probe_y_angle_deg:g}° is '
                                                   f'{diff:g}° from X at '
                                                   f'{self.probe_x_angle_deg:g}°, not ±90°')
        if self.ramp_rate_rpm_per_s <= 0.0:
            raise ConfigError('ramp_rate_rpm_per_s', 'must be > 0 rpm/s')
        top_hz = max(self.natural_frequency_hz, self.max_speed_rpm / 60.0)
        if self.sample_rate_hz < MIN_SAMPLES_PER_PERIOD * top_hz:
            raise ConfigError('sample_rate_hz', f'{self.sample_rate_hz:g} Hz is below '
                                                f'{MIN_SAMPLES_PER_PERIOD:g} samples per '
                                                f'period of the fastest motion '
                                                f'({top_hz:g} Hz: f_n or the highest 1X '
                                                f'speed)')
        # The nondimensional model must accept the geometry at every configured speed.
        for rpm in {self.speed_rpm, self.ramp_start_rpm, self.ramp_end_rpm}:
            self.rotor_params(rpm)

    @property
    def max_speed_rpm(self) -> float:
        """Highest speed the configuration can reach [rpm]."""
        if self.profile == 'ramp':
            return max(self.ramp_start_rpm, self.ramp_end_rpm)
        return self.speed_rpm

    @property
    def scale(self) -> MachineScale:
        """Return the machine's physical scale: natural frequency and eccentricity."""
        return MachineScale(self.natural_frequency_hz, self.eccentricity_m)

    @property
    def r0(self) -> float:
        """Nondimensional clearance R0 = r0 / e."""
        return self.clearance_m / self.eccentricity_m

    @property
    def rd(self) -> float:
        """Nondimensional disk radius Rd = r_d / e."""
        return self.disk_radius_m / self.eccentricity_m

    @property
    def dt_s(self) -> float:
        """Sample period [s]."""
        return 1.0 / self.sample_rate_hz

    @property
    def dt_tau(self) -> float:
        """Sample period in nondimensional time, ω2 / f_s."""
        return self.scale.omega2 / self.sample_rate_hz

    @property
    def block_period_s(self) -> float:
        """Duration of one block [s]."""
        return self.block_size / self.sample_rate_hz

    def omega(self, rpm: float) -> float:
        """Nondimensional speed Ω of a speed in rpm."""
        return self.scale.omega_from_rpm(rpm)

    def rotor_params(self, rpm: float) -> RotorParams:
        """
        Return the nondimensional model parameters at a speed.

        Raises
        ------
        ConfigError
            With RotorParams' reason if the model refuses the values.

        """
        try:
            return RotorParams(beta=self.beta, zeta=self.zeta, gamma=self.gamma, mu=self.mu,
                               r0=self.r0, rd=self.rd, omega=self.omega(rpm),
                               unbalance=self.unbalance)
        except ValueError as exc:
            raise ConfigError('model', str(exc)) from exc


class SpeedProfile:
    """
    Rotor speed as a function of simulated time.

    Parameters
    ----------
    cfg : SimConfig
        Profile kind and speeds.
    t0_s : float
        Simulated time at which the profile starts (a ramp starts at ramp_start_rpm then).

    Notes
    -----
    A ramp moves linearly from ``ramp_start_rpm`` towards ``ramp_end_rpm`` at
    ``ramp_rate_rpm_per_s`` (run-up or coast-down, by the sign of end − start) and then
    holds ``ramp_end_rpm``.

    """

    def __init__(self, cfg: SimConfig, t0_s: float = 0.0) -> None:
        """Freeze the profile's values at its start time."""
        self.kind = cfg.profile
        self.t0_s = float(t0_s)
        self.speed_rpm = cfg.speed_rpm
        self.start_rpm = cfg.ramp_start_rpm
        self.end_rpm = cfg.ramp_end_rpm
        self.rate = cfg.ramp_rate_rpm_per_s

    def rpm_at(self, t_s: float) -> float:
        """Return the speed [rpm] at simulated time ``t_s``."""
        if self.kind == 'constant':
            return self.speed_rpm
        elapsed = max(t_s - self.t0_s, 0.0)
        span = self.end_rpm - self.start_rpm
        if abs(span) <= self.rate * elapsed:
            return self.end_rpm
        return self.start_rpm + math.copysign(self.rate * elapsed, span)

    def ramp_end_s(self) -> float:
        """Return the simulated time at which a ramp reaches its end speed (t0 if constant)."""
        if self.kind == 'constant':
            return self.t0_s
        return self.t0_s + abs(self.end_rpm - self.start_rpm) / self.rate
