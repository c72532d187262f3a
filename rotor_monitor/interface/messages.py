"""
The ROS messages of the interface: the one module of it that imports message packages.

Builders of the probe stream (:func:`encode_block`, :func:`encode_rows`), of
``rotor_state`` (:func:`make_rotor_state`) and of /clock, and :func:`to_message`, which
turns the cores' plain outputs (:class:`~rotor_monitor.interface.diagnostics.Status`,
:class:`~rotor_monitor.interface.diagnostics.DiagnosticsReport`,
:class:`~rotor_monitor.interface.spectrum.Spectrum`) into messages.  The layouts and the
decoders are ROS-free (:mod:`rotor_monitor.interface.probe_stream`,
:mod:`rotor_monitor.interface.spectrum`); the message types are re-exported here so that
a user of the interface imports them from one place.
"""

from __future__ import annotations

import struct
from typing import Any, Optional

# One import group in name order: ament_flake8's default sorts rotor_monitor among the
# message packages (the other modules re-export the message types from here).
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from numpy.typing import ArrayLike
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from rotor_monitor.interface.diagnostics import (DiagnosticsReport, ERROR, OK, STALE, Status,
                                                 WARN)
from rotor_monitor.interface.probe_stream import (check_rows, FIELD_NAMES, FIELD_OFFSETS,
                                                  FRAME_ID, MAX_BLOCK_SIZE, POINT_STEP,
                                                  ROTOR_JOINT, rows_to_bytes, StreamError)
from rotor_monitor.interface.spectrum import FIELDS as SPECTRUM_FIELDS
from rotor_monitor.interface.spectrum import POINT_STEP as SPECTRUM_STEP
from rotor_monitor.interface.spectrum import Spectrum
from sensor_msgs.msg import JointState, PointCloud2, PointField

__all__ = ['Clock', 'DiagnosticArray', 'DiagnosticStatus', 'JointState', 'KeyValue',
           'PointCloud2', 'PointField', 'RowsSerializer', 'encode_block', 'encode_rows',
           'make_clock', 'make_fields', 'make_rotor_state', 'to_message']

_LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN,
           ERROR: DiagnosticStatus.ERROR, STALE: DiagnosticStatus.STALE}


def make_fields() -> list:
    """Return the PointField list of the probe stream (a fresh list of new objects)."""
    return [PointField(name=n, offset=o, datatype=PointField.FLOAT64, count=1)
            for n, o in zip(FIELD_NAMES, FIELD_OFFSETS)]


def encode_block(stamp_ns: int, t_offset: ArrayLike, x: ArrayLike, y: ArrayLike,
                 phase: ArrayLike, frame_id: str = FRAME_ID,
                 max_block_size: int = MAX_BLOCK_SIZE,
                 out: Optional[PointCloud2] = None) -> PointCloud2:
    """
    Pack one block of probe samples into a PointCloud2 of the stream interface.

    Parameters
    ----------
    stamp_ns : int
        Time of the first sample [ns] (``header.stamp``), ≥ 0.
    t_offset : array_like
        Sample times after ``stamp_ns`` [s], strictly increasing.
    x, y : array_like
        Probe readings [m].
    phase : array_like
        Rotor angle from the keyphasor mark [rad], in [0, 2π].
    frame_id : str
        ``header.frame_id``.
    max_block_size : int
        Largest allowed number of samples.
    out : sensor_msgs.msg.PointCloud2, optional
        A message to fill in place (saves rebuilding the field list per block).

    Returns
    -------
    sensor_msgs.msg.PointCloud2
        The message; decoding it with :func:`decode_block` returns the same values.

    Raises
    ------
    StreamError
        If the arrays differ in length ('size_mismatch'), are empty or too large, or hold
        values that :func:`decode_block` would refuse.

    """
    cols = [np.asarray(v, dtype=np.float64).reshape(-1) for v in (t_offset, x, y, phase)]
    n = cols[0].shape[0]
    if any(c.shape[0] != n for c in cols):
        raise StreamError('size_mismatch', 't_offset, x, y and phase must have the same '
                                           f'length, got {[c.shape[0] for c in cols]}')
    rows = np.empty((n, 4), dtype=np.float64)
    for i, c in enumerate(cols):
        rows[:, i] = c
    return encode_rows(stamp_ns, rows, frame_id, max_block_size, out)


def encode_rows(stamp_ns: int, rows: np.ndarray, frame_id: str = FRAME_ID,
                max_block_size: int = MAX_BLOCK_SIZE,
                out: Optional[PointCloud2] = None, check_values: bool = True
                ) -> PointCloud2:
    """
    Pack samples already laid out as (n × 4) rows of t_offset, x, y, phase.

    The fast path of :func:`encode_block` for a producer that fills the rows itself; the
    same checks apply, except that a producer which guarantees finite values, increasing
    t_offset and wrapped phases itself may skip the value checks.

    Parameters
    ----------
    stamp_ns : int
        Time of the first sample [ns], ≥ 0.
    rows : numpy.ndarray
        C-contiguous float64 array of shape (n, 4).
    frame_id, max_block_size, out
        As for :func:`encode_block`.
    check_values : bool
        Check finiteness, t_offset order and phase range (shape, size and stamp are
        always checked).

    Returns
    -------
    sensor_msgs.msg.PointCloud2
        The message.

    Raises
    ------
    StreamError
        As :func:`encode_block`.

    """
    rows = check_rows(rows, stamp_ns, max_block_size, check_values)
    stamp_ns = int(stamp_ns)
    msg = out if out is not None else PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    msg.header.frame_id = frame_id
    msg.height = 1
    n = rows.shape[0]
    msg.width = n
    if len(msg.fields) != len(FIELD_NAMES):
        msg.fields = make_fields()
    msg.is_bigendian = False
    msg.point_step = POINT_STEP
    msg.row_step = POINT_STEP * n
    data = rows_to_bytes(rows, msg.data)
    if data is not msg.data:  # a reused message of the same size keeps its buffer
        msg.data = data
    msg.is_dense = True
    return msg


class RowsSerializer:
    """
    The serialized (CDR) probe-stream message of a block, for ``Publisher.publish(bytes)``.

    A typed publish converts the PointCloud2 to its C form (the field list, the header, a
    copy of the data) and then serializes it; for a 64 KiB block that costs about as much
    as the DDS delivery itself.  Here rclpy serializes one template message per block
    size and frame id, and each block's bytes are that template with its stamp and
    data spliced in: one copy of the data, no per-block conversion.  The bytes decode
    to the message :func:`encode_rows` builds (test_interface_probe_stream.py).

    Parameters
    ----------
    frame_id : str
        ``header.frame_id``.
    max_block_size : int
        Largest allowed number of samples.

    """

    #: Offset of ``header.stamp`` (int32 sec, uint32 nanosec) after the 4-byte
    #: encapsulation header; CDR aligns relative to the end of that header.
    _STAMP = slice(4, 12)

    def __init__(self, frame_id: str = FRAME_ID, max_block_size: int = MAX_BLOCK_SIZE
                 ) -> None:
        """Serialize no template yet: the first block's size makes the first one."""
        self.frame_id = frame_id
        self.max_block_size = max_block_size
        self._n = -1
        self._head = b''
        self._tail = b''

    def _template(self, n: int) -> None:
        wire = serialize_message(encode_rows(0, np.zeros((n, len(FIELD_NAMES))),
                                             self.frame_id, self.max_block_size,
                                             check_values=False))
        data_start = len(wire) - 1 - n * POINT_STEP   # then only is_dense (one byte)
        # The splice relies on little-endian CDR (encapsulation 0x0001), the stamp's
        # place and the data's length word just before the data: checked, not assumed.
        if wire[:2] != b'\x00\x01' or wire[self._STAMP] != bytes(8) or struct.unpack_from(
                '<I', wire, data_start - 4)[0] != n * POINT_STEP or wire[-1] != 1:
            raise RuntimeError('unexpected CDR layout of sensor_msgs/PointCloud2')
        self._head, self._tail, self._n = wire[:data_start], wire[-1:], n

    def __call__(self, stamp_ns: int, rows: np.ndarray, check_values: bool = True) -> bytes:
        """
        Return the serialized message of a block.

        Parameters
        ----------
        stamp_ns : int
            Time of the first sample [ns], ≥ 0.
        rows : numpy.ndarray
            C-contiguous float64 array of shape (n × 4): t_offset, x, y, phase.
        check_values : bool
            As for :func:`encode_rows`.

        Returns
        -------
        bytes
            CDR of the PointCloud2 that :func:`encode_rows` builds from the same block.

        Raises
        ------
        StreamError
            As :func:`encode_rows`.

        """
        rows = check_rows(rows, stamp_ns, self.max_block_size, check_values)
        if rows.shape[0] != self._n:
            self._template(rows.shape[0])
        head = self._head
        stamp = struct.pack('<iI', *divmod(int(stamp_ns), 1_000_000_000))
        return b''.join((head[:self._STAMP.start], stamp, head[self._STAMP.stop:],
                         memoryview(rows).cast('B'), self._tail))


def make_rotor_state(stamp_ns: int, phase: float, speed_rad_s: float,
                     out: Optional[JointState] = None) -> JointState:
    """
    Build the ``rotor_state`` message of a block.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the block [ns] (the probe block's ``header.stamp``).
    phase : float
        Keyphasor phase at the stamp [rad].
    speed_rad_s : float
        Rotor speed [rad/s] (positive: counterclockwise about +z).
    out : sensor_msgs.msg.JointState, optional
        A message to fill in place.

    Returns
    -------
    sensor_msgs.msg.JointState
        Joint ``rotor`` with one position and one velocity.

    """
    msg = out if out is not None else JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    if out is not None and len(msg.position) == 1 and len(msg.velocity) == 1 and \
            msg.name == [ROTOR_JOINT]:
        msg.position[0] = float(phase)  # in place: no new arrays per block
        msg.velocity[0] = float(speed_rad_s)
        return msg
    msg.header.frame_id = FRAME_ID
    msg.name = [ROTOR_JOINT]
    msg.position = [float(phase)]
    msg.velocity = [float(speed_rad_s)]
    return msg


def make_clock(stamp_ns: int, out: Optional[Clock] = None) -> Clock:
    """Build (or refill) a rosgraph_msgs/Clock message."""
    msg = out if out is not None else Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return msg


def status_message(status: Status, out: Optional[DiagnosticStatus] = None
                   ) -> DiagnosticStatus:
    """
    Convert a :class:`Status` to diagnostic_msgs/DiagnosticStatus.

    Parameters
    ----------
    status : Status
        The status.
    out : DiagnosticStatus, optional
        A message to refill: when it has as many KeyValues, they are overwritten in
        place (building a few dozen KeyValue objects costs more than the rest).

    """
    if out is None or len(out.values) != len(status.values):
        return DiagnosticStatus(level=_LEVELS[status.level], name=status.name,
                                message=status.message, hardware_id=status.hardware_id,
                                values=[KeyValue(key=k, value=v) for k, v in status.values])
    out.level = _LEVELS[status.level]
    out.name, out.message, out.hardware_id = status.name, status.message, status.hardware_id
    for kv, (k, v) in zip(out.values, status.values):
        kv.key, kv.value = k, v
    return out


def to_message(payload: Any) -> Any:
    """
    Turn a core's output into its message.

    Parameters
    ----------
    payload : Status, DiagnosticsReport or Spectrum
        What a core published.

    Returns
    -------
    DiagnosticStatus, DiagnosticArray or PointCloud2

    Raises
    ------
    TypeError
        For anything else.

    """
    if isinstance(payload, Status):
        return status_message(payload)
    if isinstance(payload, DiagnosticsReport):
        arr = DiagnosticArray()
        arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(int(payload.stamp_ns),
                                                                1_000_000_000)
        arr.status = [status_message(s) for s in payload.statuses]
        return arr
    if isinstance(payload, Spectrum):
        msg = PointCloud2()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(max(int(payload.stamp_ns), 0),
                                                                1_000_000_000)
        msg.header.frame_id = payload.frame_id
        data = payload.to_bytes()
        bins = len(data) // SPECTRUM_STEP
        msg.height, msg.width = 1, bins
        msg.fields = [PointField(name=n, offset=o, datatype=PointField.FLOAT64, count=1)
                      for n, o in SPECTRUM_FIELDS]
        msg.is_bigendian = False
        msg.point_step = SPECTRUM_STEP
        msg.row_step = SPECTRUM_STEP * bins
        msg.data = data
        msg.is_dense = True
        return msg
    raise TypeError(f'no message for {type(payload).__name__}')
