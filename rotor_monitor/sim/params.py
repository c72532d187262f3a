"""
Parameters of the simulated probe driver (``sim`` node), validated without ROS.

The machine (:class:`rotor_monitor.core.machine.Machine`: SI geometry, model
coefficients, probe angles) is shared with the detector and given to both nodes by
config/machine.yaml; :class:`SimConfig` adds the driver's own parameters (speed profile,
sampling, noise and runout, pacing, QoS), each declared once with its spec.  The defaults
are the paper's base set on f_n = 100 Hz and e = 0.2 mm at Ω = 0.4 (2400 rpm), sampled
at 10 kHz in blocks of 2048 samples (0.2 s: per-block publishing costs stay well below
the integrator's, see benchmarks/bench_sim_node.py).  See docs/model.md for the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Dict, FrozenSet, Optional, Tuple

from rotor_monitor.core.machine import Machine
from rotor_monitor.core.params import RotorParams
from rotor_monitor.interface.probe_stream import MAX_BLOCK_SIZE, POINT_STEP
from rotor_monitor.params.spec import ConfigError, param, ParamConfig, ParamSpec

PROFILES = ('constant', 'ramp')
INITIAL_WHIRL = ('backward', 'forward')
#: Minimum samples per period of the fastest expected motion (f_n or the 1X speed).
MIN_SAMPLES_PER_PERIOD = 4.0
#: Largest probe message [bytes] the sim publishes with best-effort QoS. Between two
#: processes on the development machine (Fast DDS, Jazzy defaults) best effort delivered
#: 20 of 20 blocks up to 384 KiB, but 14 of 20 at 512 KiB, 11 at 1 MiB and 5 at 2 MiB
#: (benchmarks/bench_best_effort_sizes.py): a message that no longer fits the transport's
#: shared-memory segment is fragmented, and one lost fragment loses the whole block. The
#: limit keeps a margin below the first loss; larger blocks need reliable QoS.
BEST_EFFORT_MAX_BLOCK_BYTES = 256 * 1024
#: Speed parameters: a change of one restarts the profile.
PROFILE_PARAMS = frozenset({'profile', 'speed_rpm', 'ramp_start_rpm', 'ramp_end_rpm',
                            'ramp_rate_rpm_per_s'})


@dataclass(frozen=True)
class SimConfig(Machine, ParamConfig):
    """
    Validated configuration of the sim node: the machine plus the driver's parameters.

    Raises
    ------
    ConfigError
        On construction, if a value has the wrong type or range, or a combination is
        invalid (the machine's rules, a sample rate too low for the fastest motion, a
        zero ramp rate, ...).

    """

    #: Of the machine, friction and cross-coupling may change while simulating; the
    #: geometry, scale and probes make the time base and the probe model, built once.
    _runtime_machine: ClassVar[FrozenSet[str]] = frozenset({'gamma', 'mu'})

    unbalance: bool = param(True, '', 'whether the unbalance forcing Ω² acts (false '
                            "reproduces the paper's analytic rolling results)")
    initial_whirl: str = param('backward', '', "start state: 'backward' (rolling on Σs) or "
                               "'forward' (small forward orbit)", choices=INITIAL_WHIRL)
    profile: str = param('constant', '', "speed profile: 'constant' (speed_rpm) or 'ramp' "
                         '(ramp_start_rpm to ramp_end_rpm at ramp_rate_rpm_per_s, then hold)',
                         choices=PROFILES, runtime=True)
    speed_rpm: float = param(2400.0, 'rpm', 'rotor speed of the constant profile '
                             '(Ω = ω/ω2)', 0.0, 1.0e6, runtime=True)
    ramp_start_rpm: float = param(300.0, 'rpm', 'ramp: speed when the ramp starts',
                                  0.0, 1.0e6, runtime=True)
    ramp_end_rpm: float = param(3000.0, 'rpm', 'ramp: final speed, held afterwards',
                                0.0, 1.0e6, runtime=True)
    ramp_rate_rpm_per_s: float = param(300.0, 'rpm/s', 'ramp: rate of speed change (> 0)',
                                       0.0, 1.0e6, runtime=True)
    sample_rate_hz: float = param(10000.0, 'Hz', 'probe sample rate', 1.0, 1.0e7)
    block_size: int = param(2048, 'samples', 'samples per published block; with best-effort '
                            f'QoS at most {BEST_EFFORT_MAX_BLOCK_BYTES // POINT_STEP} '
                            f'({BEST_EFFORT_MAX_BLOCK_BYTES // 1024} KiB messages), larger '
                            'blocks need reliable', 1, MAX_BLOCK_SIZE)
    noise_m_rms: float = param(1.0e-6, 'm', 'white Gaussian probe noise, rms per probe',
                               0.0, 1.0)
    noise_seed: int = param(0, '', 'seed of the noise generator (numpy default_rng)',
                            0, 2 ** 31 - 1)
    runout_m: float = param(0.0, 'm', 'amplitude of a once-per-revolution runout of the '
                            'probe track (rotor-fixed)', 0.0, 1.0)
    runout_angle_deg: float = param(0.0, 'deg', 'rotor angle of the runout high spot from '
                                    'the keyphasor mark', -360.0, 360.0)
    probe_x_scale_error: float = param(0.0, '', 'scale-factor error of the X probe: it reads '
                                       '(1 + error) times the gap change, as a probe '
                                       'calibrated to a tolerance does (the detector is not '
                                       'told)', -0.2, 0.2)
    probe_y_scale_error: float = param(0.0, '', 'scale-factor error of the Y probe',
                                       -0.2, 0.2)
    rate_factor: float = param(1.0, '', 'pacing: 1 real time, > 1 faster, 0 as fast as '
                               'possible; /clock is published unless it is 1', 0.0, 1.0e4)
    reliable: bool = param(False, '', 'reliable QoS for probes and rotor_state instead of '
                           'sensor-data (best effort)')
    qos_depth: int = param(5, 'messages', 'history depth of the probes and rotor_state '
                           'publishers', 1, 10000)
    duration_s: float = param(0.0, 's', 'simulated time after which the node exits with '
                              'status 0 (0: run until stopped)', 0.0, 1.0e9)

    def __post_init__(self) -> None:
        """Check types and ranges, the machine's rules, then the driver's combinations."""
        self._check_fields()
        self._check_machine_rules()
        if self.ramp_rate_rpm_per_s <= 0.0:
            raise ConfigError('ramp_rate_rpm_per_s', 'must be > 0 rpm/s')
        if not self.reliable and self.block_size * POINT_STEP > BEST_EFFORT_MAX_BLOCK_BYTES:
            raise ConfigError('block_size', f'{self.block_size} samples make '
                                            f'{self.block_size * POINT_STEP // 1024} KiB '
                                            'messages, more than the '
                                            f'{BEST_EFFORT_MAX_BLOCK_BYTES // 1024} KiB that '
                                            'best-effort QoS delivers without losses between '
                                            'processes; use reliable:=true or at most '
                                            f'{BEST_EFFORT_MAX_BLOCK_BYTES // POINT_STEP} '
                                            'samples')
        top_hz = max(self.natural_frequency_hz, self.max_speed_rpm / 60.0)
        if self.sample_rate_hz < MIN_SAMPLES_PER_PERIOD * top_hz:
            raise ConfigError('sample_rate_hz', f'{self.sample_rate_hz:g} Hz is below '
                                                f'{MIN_SAMPLES_PER_PERIOD:g} samples per '
                                                f'period of the fastest motion '
                                                f'({top_hz:g} Hz: f_n or the highest 1X '
                                                f'speed); at least '
                                                f'{MIN_SAMPLES_PER_PERIOD * top_hz:g} Hz')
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

    def rotor_params(self, speed_rpm: float,
                     unbalance: Optional[bool] = None) -> RotorParams:
        """
        Return the nondimensional model parameters at a speed (with this unbalance flag).

        Raises
        ------
        ConfigError
            With RotorParams' reason if the model refuses the values.

        """
        try:
            return super().rotor_params(
                speed_rpm, self.unbalance if unbalance is None else unbalance)
        except ValueError as exc:
            raise ConfigError('model', str(exc)) from exc


#: Every parameter of the sim node, by name, and the ones it can change at run time.
PARAMS: Tuple[ParamSpec, ...] = SimConfig.specs()
PARAM_BY_NAME: Dict[str, ParamSpec] = SimConfig.spec_by_name()
RUNTIME_PARAMS: Tuple[str, ...] = SimConfig.runtime_names()
