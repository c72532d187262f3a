"""
Record the sim's topics into a bag from the exact core, without DDS.

:class:`SimBlocks` runs the sim node's ROS-free core (:class:`SimCore`: the Filippov
integrator along the speed profile, the probe model with its noise and runout, the
ground truth) and builds with :mod:`rotor_monitor.interface.messages` the messages the
node publishes for each block:
``/probes``, ``/rotor_state``, ``/sim/ground_truth`` and ``/diagnostics`` (the driver
status and the ground truth, one array per block).  Same parameters, same seed: the same
samples as the node, bit for bit.  The stamps are those of a real-time run (``epoch_ns``
plus the sample index over the rate); each block is logged at the end of its last sample,
when a real-time driver sends it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Iterator, List, Optional, Sequence, Tuple

from rotor_monitor.bag.project import (DiagnosticsReport, encode_rows, make_rotor_state,
                                       SimConfig, SimCore, status_message, to_message,
                                       truth_status)
from rotor_monitor.bag.schemas import OfferedQos
from rotor_monitor.bag.writer import BagWriter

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
    The sim node's blocks and messages, ROS-free: :class:`SimCore` without the node.

    Parameters
    ----------
    cfg : SimConfig
        The sim's configuration (``rate_factor`` and ``duration_s`` are ignored: the
        recording is stamped as a real-time run and its length is the caller's).
    epoch_ns : int
        Stamp of the first sample [ns].

    """

    def __init__(self, cfg: SimConfig, epoch_ns: int = 0) -> None:
        """Start the simulation as the node does."""
        self.cfg = cfg
        self._core: Optional[SimCore] = None
        self._core = SimCore(cfg.replace(duration_s=0.0), epoch_ns, clock=self._clock)

    def _clock(self) -> float:
        # The driver status's wall clock is the simulated time: a recording keeps real
        # time (achieved_rate_factor 1).
        return 0.0 if self._core is None else self._core.sim_time_s

    @property
    def core(self) -> SimCore:
        """Return the sim's ROS-free core."""
        return self._core

    @property
    def sim(self) -> Any:
        """Return the Filippov simulator (its state and exact statistics)."""
        return self.core.sim

    @property
    def sample_index(self) -> int:
        """Return the index of the next sample."""
        return self.core.sample_index

    @property
    def sim_time_s(self) -> float:
        """Return the simulated time of the next sample [s]."""
        return self.core.sim_time_s

    def stamp_ns(self, sample_index: int) -> int:
        """Return the stamp of a sample [ns], as the node computes it."""
        return self.core.stamp_ns(sample_index)

    def step(self) -> SimBlock:
        """
        Simulate the next block and build the messages the node publishes for it.

        Raises
        ------
        RuntimeError
            If the integrator fails (the node then stops publishing until a change).

        """
        blk = self.core.next_block()
        if blk is None:
            raise RuntimeError(self.core.fault or 'the simulation stopped')
        cfg = self.cfg
        probes = encode_rows(blk.stamp_ns, blk.rows, check_values=False)
        state = make_rotor_state(blk.stamp_ns, blk.rows[0, 3], blk.speed_rad_s)
        truth = truth_status(f'{NODE_NAME}: ground truth', cfg.machine_name, blk.regime,
                             blk.truth)
        diag = to_message(DiagnosticsReport(
            blk.end_ns, [self.core.driver_status(f'{NODE_NAME}: driver'), truth]))
        truth = status_message(truth)
        return SimBlock(blk.stamp_ns, [(PROBES, probes), (ROTOR_STATE, state), (TRUTH, truth),
                                       (DIAGNOSTICS, diag)], blk.regime.value)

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
