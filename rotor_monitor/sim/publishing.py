"""
What the sim node publishes: one block's messages, and the throttled /clock and /diagnostics.

:class:`SimPublishers` owns the node's publishers and the messages it reuses per block
(building a PointCloud2, a JointState and 25 KeyValues anew costs more than integrating a
few hundred samples); the probe blocks go out already serialized
(:class:`~rotor_monitor.interface.messages.RowsSerializer`: a typed publish of 64 KiB
converts the whole message to its C form first).  The topics are volatile: a message
published while no reader is matched reaches nobody, so messages nobody receives are
neither built nor published (a driver without a scorer never pays for the ground truth).
The topics, types and rates are those of :mod:`rotor_monitor.sim.node` (docs/sim.md).
"""

from __future__ import annotations

import math
from typing import Callable, Optional

from rclpy.node import Node

from rotor_monitor.interface.messages import (Clock, DiagnosticArray, DiagnosticStatus,
                                              JointState, make_clock, make_rotor_state,
                                              PointCloud2, RowsSerializer, status_message)
from rotor_monitor.ros.qos import clock_qos, OUTPUT_DEPTH, stream_qos, TRUTH_DEPTH
from rotor_monitor.sim.core import Block
from rotor_monitor.sim.params import SimConfig
from rotor_monitor.sim.truth import truth_status

#: Wall-time interval between /diagnostics messages [s].
DIAGNOSTICS_PERIOD_S = 0.1
#: Shortest wall-time interval between /clock messages [s].
CLOCK_PERIOD_S = 0.01


class SimPublishers:
    """
    The sim node's publishers and reused messages.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that publishes.
    cfg : SimConfig
        Configuration (QoS, machine name, whether /clock is published).
    wall_clock : callable
        Monotonic wall clock [s] of the throttles (read at each use: the node's may be
        replaced).

    """

    def __init__(self, node: Node, cfg: SimConfig, wall_clock: Callable[[], float]) -> None:
        """Create the publishers and the messages reused per block."""
        self.wall_clock = wall_clock
        qos = stream_qos(cfg.reliable, cfg.qos_depth)
        self.probes = node.create_publisher(PointCloud2, 'probes', qos)
        self.rotor_state = node.create_publisher(JointState, 'rotor_state', qos)
        self.truth = node.create_publisher(DiagnosticStatus, 'sim/ground_truth', TRUTH_DEPTH)
        self.diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics',
                                                 OUTPUT_DEPTH)
        self.clock = None if cfg.rate_factor == 1.0 else node.create_publisher(
            Clock, '/clock', clock_qos())
        self._serialize_rows = RowsSerializer()
        self._joint = make_rotor_state(0, 0.0, 0.0)
        self._truth_name = f'{node.get_name()}: ground truth'
        self._truth: Optional[DiagnosticStatus] = None   # refilled in place per block
        self._clock_msg = Clock()
        #: The last block published, and the one the ground-truth message holds.
        self.last_block: Optional[Block] = None
        self._truth_of: Optional[Block] = None
        self._last_diag_wall = -math.inf
        self._last_clock_wall = -math.inf
        self.clock_pending: Optional[int] = None   #: /clock held back by the throttle

    def publish_block(self, blk: Block, machine_name: str) -> None:
        """Publish one block: probes, rotor_state, ground truth, then the throttled /clock."""
        # The core's rows are finite with wrapped phases and a fixed t_offset.
        if self.probes.get_subscription_count():
            self.probes.publish(self._serialize_rows(blk.stamp_ns, blk.rows,
                                                     check_values=False))
        if self.rotor_state.get_subscription_count():
            self.rotor_state.publish(make_rotor_state(blk.stamp_ns, blk.rows[0, 3],
                                                      blk.speed_rad_s, out=self._joint))
        self.last_block = blk
        if self.truth.get_subscription_count():
            self.truth.publish(self.truth_message(machine_name))
        self.publish_clock(blk.end_ns, force=False)

    def publish_clock(self, stamp_ns: int, force: bool = True) -> None:
        """Publish /clock (if simulated time), at most every CLOCK_PERIOD_S unless forced."""
        # After each block, but at most every CLOCK_PERIOD_S of wall time: as fast as
        # possible that is ~100 Hz instead of ~1 kHz, and the value is always the end of
        # the last published block, so use_sim_time subscribers never run ahead of data.
        if self.clock is None:
            return
        now = self.wall_clock()
        if not force and now - self._last_clock_wall < CLOCK_PERIOD_S:
            self.clock_pending = stamp_ns
            return
        self._last_clock_wall = now
        self.clock_pending = None
        if self.clock.get_subscription_count():  # volatile: unread samples are lost
            self.clock.publish(make_clock(stamp_ns, out=self._clock_msg))

    def flush_clock(self) -> None:
        """Publish the last block's end if the throttle held it back."""
        if self.clock_pending is not None:
            self.publish_clock(self.clock_pending)

    def truth_message(self, machine_name: str) -> DiagnosticStatus:
        """Return the ground-truth status of the last block (one message, refilled)."""
        blk = self.last_block
        if self._truth_of is not blk:
            self._truth = status_message(truth_status(self._truth_name, machine_name,
                                                      blk.regime, blk.truth), out=self._truth)
            self._truth_of = blk
        return self._truth

    def publish_diagnostics(self, force: bool, stamp_ns: Callable[[], int],
                            driver: Callable[[], DiagnosticStatus], machine_name: str) -> None:
        """
        Publish /diagnostics (driver status and ground truth), at most every 0.1 s.

        Parameters
        ----------
        force : bool
            Publish regardless of the throttle.
        stamp_ns : callable
            The header stamp [ns] (called only when published).
        driver : callable
            The driver's own status (called only when published).
        machine_name : str
            The ground truth's hardware id.

        """
        now = self.wall_clock()
        if not force and now - self._last_diag_wall < DIAGNOSTICS_PERIOD_S:
            return
        self._last_diag_wall = now
        if not self.diagnostics.get_subscription_count():
            return  # volatile: a status nobody reads now is read by nobody
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns(), 1_000_000_000)
        arr.status = [driver()]
        if self.last_block is not None:
            arr.status.append(self.truth_message(machine_name))
        self.diagnostics.publish(arr)
