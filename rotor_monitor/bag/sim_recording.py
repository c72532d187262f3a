"""
Record the sim's topics into a bag from the exact core, without DDS.

:class:`SimBlocks` runs what the ``sim`` node runs per block -- the Filippov
:class:`~rotor_monitor.core.simulate.Simulator` along the speed profile (linear within a
block), the probe model with its noise and runout (:class:`ProbeModel`), the stream
codec, the ground truth -- and yields the messages the node publishes for the block:
``/probes``, ``/rotor_state``, ``/sim/ground_truth`` and ``/diagnostics`` (the driver
status and the ground truth, one array per block).  Same parameters, same seed: the same
samples as the node, bit for bit.  The stamps are those of a real-time run (``epoch_ns``
plus the sample index over the rate); each block is logged at the end of its last sample,
when a real-time driver sends it.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Callable, Iterator, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np

from rotor_monitor.bag.project import (encode_rows, ground_truth, make_rotor_state, ProbeModel,
                                       SimConfig, SpeedProfile, TRUTH_KEYS)
from rotor_monitor.bag.schemas import OfferedQos
from rotor_monitor.bag.writer import BagWriter
from rotor_monitor.core.modes import Mode
from rotor_monitor.core.simulate import Simulator

#: The sim's topics as a recorder names them (fully qualified).
PROBES, ROTOR_STATE, TRUTH, DIAGNOSTICS = ('/probes', '/rotor_state', '/sim/ground_truth',
                                           '/diagnostics')
NODE_NAME = 'sim'


def sim_topics(cfg: SimConfig) -> List[Tuple[str, str, OfferedQos]]:
    """Return (topic, type, offered QoS) of each topic the sim publishes (no /clock)."""
    sensor = OfferedQos(reliable=cfg.reliable)
    return [(PROBES, 'sensor_msgs/msg/PointCloud2', sensor),
            (ROTOR_STATE, 'sensor_msgs/msg/JointState', sensor),
            (TRUTH, 'diagnostic_msgs/msg/DiagnosticStatus', OfferedQos()),
            (DIAGNOSTICS, 'diagnostic_msgs/msg/DiagnosticArray', OfferedQos())]


@dataclass(frozen=True)
class SimBlock:
    """
    The messages of one simulated block.

    Attributes
    ----------
    stamp_ns : int
        Stamp of the block's first sample [ns].
    messages : list of (str, message)
        (topic, rclpy message) in publication order.
    regime : str
        The ground-truth regime of the block.

    """

    stamp_ns: int
    messages: List[Tuple[str, Any]]
    regime: str


class SimBlocks:
    """
    The sim node's block loop, ROS-free.

    Parameters
    ----------
    cfg : SimConfig
        The sim's configuration (``rate_factor`` is ignored: the recording is stamped as a
        real-time run).
    epoch_ns : int
        Stamp of the first sample [ns].

    """

    def __init__(self, cfg: SimConfig, epoch_ns: int = 0) -> None:
        """Start the simulation as the node does."""
        self.cfg = cfg
        self.epoch_ns = int(epoch_ns)
        self.sample_index = 0
        self.sequence = 0
        self._profile = SpeedProfile(cfg, 0.0)
        self._probe = ProbeModel(cfg)
        self._t_offset = np.arange(cfg.block_size) * cfg.dt_s
        rpm = self._profile.rpm_at(0.0)
        self.sim = Simulator(cfg.rotor_params(rpm), start=cfg.initial_whirl)
        self._params_rpm: Optional[float] = None

    @property
    def sim_time_s(self) -> float:
        """Return the simulated time of the next sample [s]."""
        return self.sample_index * self.cfg.dt_s

    def stamp_ns(self, sample_index: int) -> int:
        """Stamp of a sample [ns], as the node computes it."""
        return self.epoch_ns + int(round(sample_index * 1e9 / self.cfg.sample_rate_hz))

    def step(self) -> SimBlock:
        """
        Simulate the next block and build its messages.

        Raises
        ------
        RuntimeError, ValueError
            If the integrator fails (the node then stops publishing until a change).

        """
        cfg, n = self.cfg, self.cfg.block_size
        rpm = self._profile.rpm_at(self.sim_time_s)
        rpm_end = self._profile.rpm_at(self.sim_time_s + n * cfg.dt_s)
        if rpm != self._params_rpm:
            params = cfg.rotor_params(rpm)
            cur = self.sim.params
            # As the node: the previous block ended on this speed up to round-off.
            same_speed = abs(params.omega - cur.omega) <= 1e-12 * max(1.0, cur.omega)
            if params.replace(omega=cur.omega) != cur or not same_speed:
                self.sim.set_params(params)
        omega_end = cfg.rotor_params(rpm_end).omega if rpm_end != rpm else None
        traj = self.sim.advance(n, cfg.dt_tau, omega_end=omega_end)
        self._params_rpm = rpm_end
        rows = self._probe.pack(traj.x, traj.y, traj.theta, self._t_offset)
        stamp = self.stamp_ns(self.sample_index)
        probes = encode_rows(stamp, rows, check_values=False)
        state = make_rotor_state(stamp, rows[0, 3], rpm * 2.0 * math.pi / 60.0)
        regime, values = ground_truth(cfg, traj, self.sim.tau, rpm,
                                      self.sim.tau_rel_last_period, stamp, self.sequence)
        truth = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{NODE_NAME}: ground truth',
                                 message=regime.value, hardware_id=cfg.machine_name,
                                 values=[KeyValue(key=k, value=v)
                                         for k, v in zip(TRUTH_KEYS, values)])
        self.sample_index += n
        self.sequence += 1
        diag = DiagnosticArray()
        diag.header.stamp.sec, diag.header.stamp.nanosec = divmod(
            self.stamp_ns(self.sample_index), 1_000_000_000)
        diag.status = [self._driver_status(rpm), truth]
        return SimBlock(stamp, [(PROBES, probes), (ROTOR_STATE, state), (TRUTH, truth),
                                (DIAGNOSTICS, diag)], regime.value)

    def _driver_status(self, rpm: float) -> DiagnosticStatus:
        # The node's 'sim: driver' keys; a recording keeps real time without refusals.
        cfg = self.cfg
        values = {
            'blocks': str(self.sequence), 'sim_time_s': repr(self.sim_time_s),
            'speed_rpm': repr(rpm), 'profile': cfg.profile, 'rate_factor': repr(1.0),
            'achieved_rate_factor': repr(1.0), 'lag_events': '0', 'refused_changes': '0',
            'last_refusal': '', 'sample_rate_hz': repr(cfg.sample_rate_hz),
            'block_size': str(cfg.block_size),
            'mode': Mode(int(self.sim.mode)).name.lower()}
        return DiagnosticStatus(level=DiagnosticStatus.OK, name=f'{NODE_NAME}: driver',
                                message='simulating', hardware_id=cfg.machine_name,
                                values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def blocks(self, duration_s: float) -> Iterator[SimBlock]:
        """Yield the blocks of ``duration_s`` seconds of signal (whole blocks, rounded up)."""
        while self.sim_time_s < duration_s - 0.5 * self.cfg.dt_s:
            yield self.step()


def custom_data(cfg: SimConfig) -> dict:
    """Return the sim's parameters as the bag's ``custom_data`` (``sim.<name>``: text)."""
    return {f'sim.{k}': (str(v).lower() if isinstance(v, bool) else str(v))
            for k, v in cfg.as_dict().items()}


def select_topics(cfg: SimConfig, topics: Optional[Sequence[str]]) -> set:
    """
    Return the fully qualified names of the chosen sim topics (all for None).

    Raises
    ------
    ValueError
        For a topic the sim does not publish.

    """
    available = {t for t, _, _ in sim_topics(cfg)}
    chosen = available if topics is None else {t if t.startswith('/') else '/' + t
                                               for t in topics}
    unknown = sorted(chosen - available)
    if unknown:
        raise ValueError(f'the sim does not publish {", ".join(unknown)} (it publishes '
                         f'{", ".join(sorted(available))})')
    return chosen


def record_sim(cfg: SimConfig, path: str, duration_s: float, epoch_ns: int = 0,
               compression: str = 'none',
               progress: Optional[Callable[[SimBlock], None]] = None,
               topics: Optional[Sequence[str]] = None) -> BagWriter:
    """
    Record ``duration_s`` of the sim's topics into a new bag directory.

    Parameters
    ----------
    cfg : SimConfig
        The sim's configuration.
    path : str
        Bag directory to create (must not exist).
    duration_s : float
        Seconds of signal.
    epoch_ns : int
        Stamp of the first sample [ns].
    compression : str
        Chunk compression of the MCAP file.
    progress : callable, optional
        Called with each block after it is written.
    topics : sequence of str, optional
        Record only these topics (names with or without the leading slash).

    Returns
    -------
    BagWriter
        The closed writer (``message_count``, ``metadata()``).

    Raises
    ------
    BagExistsError
        If ``path`` exists.
    ValueError
        For a topic the sim does not publish.

    """
    chosen = select_topics(cfg, topics)
    source = SimBlocks(cfg, epoch_ns)
    with BagWriter(path, compression=compression, custom_data=custom_data(cfg)) as bag:
        for topic, type_name, qos in sim_topics(cfg):
            if topic in chosen:
                bag.add_topic(topic, type_name, [qos])
        for block in source.blocks(duration_s):
            # A real-time driver sends a block once its last sample has passed; a loss-free
            # recorder logs it then (the stamp of the next block).
            sent = source.stamp_ns(source.sample_index)
            for topic, msg in block.messages:
                if topic in chosen:
                    bag.write(topic, msg, sent)
            if progress is not None:
                progress(block)
    return bag
