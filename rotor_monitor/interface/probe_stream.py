"""
Codec of the probe stream: blocks of proximity-probe samples in sensor_msgs/PointCloud2.

The interface (topic ``probes``) is fixed so that a real probe driver can publish it:

* height 1, width N samples, ``is_dense`` true, little-endian, ``point_step`` 32,
  ``row_step`` = 32 N, ``len(data)`` = 32 N;
* four FLOAT64 fields of count 1, in this order and at these offsets:

  ========== ====== ====================================================================
  field      offset meaning
  ========== ====== ====================================================================
  t_offset   0      time of the sample after ``header.stamp`` [s], strictly increasing
  x          8      reading of the X probe [m]: shaft displacement along its axis
  y          16     reading of the Y probe [m]
  phase      24     rotor angle from the once-per-revolution mark [rad], in [0, 2π)
  ========== ====== ====================================================================

* ``header.stamp`` is the time of the first sample (its ``t_offset`` is 0 for the
  simulator), ``header.frame_id`` is ``rotor_probe_plane`` (stator-fixed, z along the
  rotor axis, rotor spinning counterclockwise about +z).

The companion topic ``rotor_state`` (sensor_msgs/JointState, one per block, same stamp)
carries the joint ``rotor`` with position = keyphasor phase at the stamp [rad] and
velocity = rotor speed [rad/s]; see :func:`decode_rotor_state` (and
:func:`rotor_monitor.interface.messages.make_rotor_state`).

:func:`decode_block` validates everything a consumer relies on and raises
:class:`StreamError` whose ``kind`` is a short stable string (see :data:`ERROR_KINDS`), so
that a node can report each kind of fault once and keep running.  This module imports
neither rclpy nor a message package: it reads the messages' fields by name, so the
detector's core runs without ROS; :func:`check_rows` and :func:`rows_to_bytes` are the
producer's side, and :mod:`rotor_monitor.interface.messages` builds the messages.
"""

from __future__ import annotations

import array
from dataclasses import dataclass
import math
from typing import Any, Optional

import numpy as np

#: Frame of the probe readings (stator-fixed probe plane).
FRAME_ID = 'rotor_probe_plane'
#: Names of the fields in their order, with their byte offsets.
FIELD_NAMES = ('t_offset', 'x', 'y', 'phase')
FIELD_OFFSETS = (0, 8, 16, 24)
#: Bytes per sample.
POINT_STEP = 32
#: sensor_msgs/PointField.FLOAT64, the datatype of every field (fixed by the message
#: definition; test_interface_probe_stream checks it against the message class).
FLOAT64 = 8
#: Attributes a sensor_msgs/PointCloud2 and a sensor_msgs/JointState have.
CLOUD_ATTRS = ('header', 'height', 'width', 'fields', 'is_bigendian', 'point_step',
               'row_step', 'data')
JOINT_ATTRS = ('header', 'name', 'position', 'velocity')
#: Default upper limit of the samples in one block (2 MiB of data).
MAX_BLOCK_SIZE = 65536
#: Upper end of the phase range (phase may equal it only by round-off; see decode_block).
TWO_PI = 2.0 * math.pi

#: Structured dtype of one sample (little-endian float64 fields).
SAMPLE_DTYPE = np.dtype({'names': list(FIELD_NAMES), 'formats': ['<f8'] * 4,
                         'offsets': list(FIELD_OFFSETS), 'itemsize': POINT_STEP})

#: Every ``StreamError.kind`` that :func:`decode_block` or :func:`check_rows` raises.
ERROR_KINDS = (
    'type',          # not a PointCloud2
    'empty',         # no samples (width or height 0, or no data)
    'height',        # height is not 1
    'too_large',     # width above the allowed block size
    'fields',        # a field missing, repeated, unknown, of wrong type, count or offset
    'endianness',    # is_bigendian set
    'point_step',    # point_step is not 32
    'row_step',      # row_step is not width * point_step
    'size_mismatch',  # len(data) is not row_step * height (or array lengths differ)
    'non_finite',    # a NaN or infinite value
    't_offset',      # t_offset not strictly increasing
    'phase_range',   # phase outside [0, 2π]
    'stamp',         # header stamp invalid (negative or nanosec >= 1e9)
    'frame_id',      # header.frame_id differs from the expected one
    'joint',         # rotor_state without exactly one joint 'rotor' with position/velocity
)
#: Joint name of the rotor in ``rotor_state``.
ROTOR_JOINT = 'rotor'


class StreamError(ValueError):
    """
    A probe-stream message that cannot be used, with a stable kind and a reason.

    Parameters
    ----------
    kind : str
        Short stable identifier of the fault, one of :data:`ERROR_KINDS`; use it to
        report each kind once and to throttle logs.
    message : str
        Human-readable reason naming the offending field and value.

    """

    def __init__(self, kind: str, message: str) -> None:
        """Store the kind and the reason; str() is 'kind: message'."""
        super().__init__(f'{kind}: {message}')
        self.kind = kind
        self.message = message


@dataclass(frozen=True)
class ProbeBlock:
    """
    One decoded block of synchronized probe samples.

    Attributes
    ----------
    stamp_ns : int
        Time of the first sample (``header.stamp``) [ns].
    t_offset : numpy.ndarray
        Time of each sample after ``stamp_ns`` [s], strictly increasing.
    t : numpy.ndarray
        Absolute time of each sample, ``stamp_ns * 1e-9 + t_offset`` [s].  For epoch
        stamps its resolution is ~0.2 µs; use ``stamp_ns`` and ``t_offset`` for exact
        continuity checks.
    x, y : numpy.ndarray
        Readings of the X and Y probes [m].
    phase : numpy.ndarray
        Rotor angle from the keyphasor mark [rad], in [0, 2π].
    frame_id : str
        ``header.frame_id`` of the message.

    """

    stamp_ns: int
    t_offset: np.ndarray
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    phase: np.ndarray
    frame_id: str = FRAME_ID

    def __len__(self) -> int:
        """Return the number of samples."""
        return int(self.t_offset.shape[0])

    @property
    def sample_period(self) -> Optional[float]:
        """Mean sample spacing [s], or None for a single sample."""
        n = len(self)
        if n < 2:
            return None
        return float((self.t_offset[-1] - self.t_offset[0]) / (n - 1))

    @property
    def end_ns(self) -> int:
        """
        Nominal stamp of the next block [ns] for an evenly sampled stream.

        It is the time of the last sample plus one mean sample period, so consecutive
        blocks of a gap-free stream satisfy ``next.stamp_ns == prev.end_ns`` up to
        rounding to whole nanoseconds.
        """
        period = self.sample_period or 0.0
        return self.stamp_ns + int(round((float(self.t_offset[-1]) + period) * 1e9))


def require_type(msg: Any, attrs: tuple, type_name: str) -> None:
    """
    Raise StreamError 'type' unless ``msg`` has the attributes of a message type.

    The codec reads messages by field name; this keeps it free of the message packages
    while refusing anything that is not shaped like the expected message.
    """
    if not all(hasattr(msg, a) for a in attrs):
        raise StreamError('type', f'expected {type_name}, got {type(msg).__name__}')


def stamp_to_ns(stamp: Any) -> int:
    """Return a builtin_interfaces/Time as ns; StreamError 'stamp' if it is invalid."""
    sec, nsec = int(stamp.sec), int(stamp.nanosec)
    if sec < 0 or not 0 <= nsec < 1_000_000_000:
        raise StreamError('stamp', f'header.stamp must have sec >= 0 and nanosec in '
                                   f'[0, 1e9); got sec={sec}, nanosec={nsec}')
    return sec * 1_000_000_000 + nsec


def _check_fields(fields: Any) -> None:
    seen = {}
    for f in fields:
        name = f.name
        if name in seen:
            raise StreamError('fields', f'field {name!r} appears more than once')
        seen[name] = f
    missing = [n for n in FIELD_NAMES if n not in seen]
    if missing:
        raise StreamError('fields', f'missing field(s) {", ".join(missing)}; expected '
                                    f'{", ".join(FIELD_NAMES)}')
    extra = sorted(set(seen) - set(FIELD_NAMES))
    if extra:
        raise StreamError('fields', f'unexpected field(s) {", ".join(extra)}; expected '
                                    f'exactly {", ".join(FIELD_NAMES)}')
    for name, offset in zip(FIELD_NAMES, FIELD_OFFSETS):
        f = seen[name]
        if f.datatype != FLOAT64:
            raise StreamError('fields', f'field {name!r} has datatype {f.datatype}, expected '
                                        f'FLOAT64 ({FLOAT64})')
        if f.count != 1:
            raise StreamError('fields', f'field {name!r} has count {f.count}, expected 1')
        if f.offset != offset:
            raise StreamError('fields', f'field {name!r} at offset {f.offset}, expected '
                                        f'{offset}')


def _as_bytes_view(data: Any) -> memoryview:
    # Received messages carry array.array('B'); bytes/bytearray/numpy also expose a
    # buffer.  A plain list (hand-built message) is converted once.
    try:
        view = memoryview(data)
    except TypeError:
        view = memoryview(np.asarray(data, dtype=np.uint8))
    if view.itemsize != 1:
        view = view.cast('B')
    return view


def decode_block(msg: Any, max_block_size: int = MAX_BLOCK_SIZE,
                 expected_frame_id: Optional[str] = None) -> ProbeBlock:
    """
    Validate a probe-stream PointCloud2 and unpack it into arrays.

    Parameters
    ----------
    msg : sensor_msgs.msg.PointCloud2
        The message, as received or built by
        :func:`rotor_monitor.interface.messages.encode_block`.
    max_block_size : int
        Largest accepted number of samples (width); larger blocks raise 'too_large'.
    expected_frame_id : str, optional
        If given, ``header.frame_id`` must equal it ('frame_id').

    Returns
    -------
    ProbeBlock
        Contiguous float64 copies of the fields, independent of the message buffer.

    Raises
    ------
    StreamError
        On any violation of the interface; ``kind`` names the check (:data:`ERROR_KINDS`).

    """
    require_type(msg, CLOUD_ATTRS, 'sensor_msgs/PointCloud2')
    height, width = int(msg.height), int(msg.width)
    if width == 0 or height == 0:
        raise StreamError('empty', f'block has no samples (height={height}, width={width})')
    if height != 1:
        raise StreamError('height', f'height must be 1 (one row of samples), got {height}')
    if width > max_block_size:
        raise StreamError('too_large', f'width {width} exceeds the maximum block size '
                                       f'{max_block_size}')
    _check_fields(msg.fields)
    if msg.is_bigendian:
        raise StreamError('endianness', 'is_bigendian is set; the stream is little-endian')
    if msg.point_step != POINT_STEP:
        raise StreamError('point_step', f'point_step must be {POINT_STEP}, got '
                                        f'{msg.point_step}')
    if msg.row_step != width * POINT_STEP:
        raise StreamError('row_step', f'row_step must be width * point_step = '
                                      f'{width * POINT_STEP}, got {msg.row_step}')
    view = _as_bytes_view(msg.data)
    if view.nbytes != width * POINT_STEP:
        raise StreamError('size_mismatch', f'data has {view.nbytes} bytes, expected '
                                           f'width * point_step = {width * POINT_STEP}')
    frame_id = str(msg.header.frame_id)
    if expected_frame_id is not None and frame_id != expected_frame_id:
        raise StreamError('frame_id', f'frame_id is {frame_id!r}, expected '
                                      f'{expected_frame_id!r}')
    stamp_ns = stamp_to_ns(msg.header.stamp)

    rec = np.frombuffer(view, dtype=SAMPLE_DTYPE, count=width)
    # One contiguous (4, N) copy: the finiteness test and the per-field arrays use it.
    cols = np.empty((4, width), dtype=np.float64)
    for i, name in enumerate(FIELD_NAMES):
        cols[i] = rec[name]
    finite = np.isfinite(cols)
    if not finite.all():
        i, k = np.argwhere(~finite)[0]
        raise StreamError('non_finite', f'{FIELD_NAMES[i]}[{k}] is {float(cols[i, k])}; '
                                        f'{int((~finite).sum())} non-finite value(s)')
    t_offset, x, y, phase = cols
    if width > 1:
        steps = np.diff(t_offset)
        if not (steps > 0.0).all():
            k = int(np.argmin(steps > 0.0))
            raise StreamError('t_offset', f't_offset must be strictly increasing; '
                                          f't_offset[{k + 1}] = {float(t_offset[k + 1])} after '
                                          f'{float(t_offset[k])}')
    if phase.min() < 0.0 or phase.max() > TWO_PI:
        k = int(np.argmax((phase < 0.0) | (phase > TWO_PI)))
        raise StreamError('phase_range', f'phase[{k}] = {float(phase[k])} is outside [0, 2π]')
    return ProbeBlock(stamp_ns=stamp_ns, t_offset=t_offset,
                      t=stamp_ns * 1e-9 + t_offset, x=x, y=y, phase=phase,
                      frame_id=frame_id)


def decode_rotor_state(msg: Any) -> tuple:
    """
    Unpack a ``rotor_state`` message.

    Returns
    -------
    tuple
        (stamp_ns, phase [rad], speed [rad/s]).

    Raises
    ------
    StreamError
        'type', 'joint', 'non_finite' or 'stamp' for a message that does not fit.

    """
    require_type(msg, JOINT_ATTRS, 'sensor_msgs/JointState')
    if list(msg.name) != [ROTOR_JOINT] or len(msg.position) != 1 or len(msg.velocity) != 1:
        raise StreamError('joint', f'expected one joint {ROTOR_JOINT!r} with a position and a '
                                   f'velocity, got names {list(msg.name)}, '
                                   f'{len(msg.position)} position(s), '
                                   f'{len(msg.velocity)} velocity value(s)')
    phase, speed = float(msg.position[0]), float(msg.velocity[0])
    if not (math.isfinite(phase) and math.isfinite(speed)):
        raise StreamError('non_finite', f'rotor_state phase {phase}, speed {speed}')
    return stamp_to_ns(msg.header.stamp), phase, speed


def check_rows(rows: np.ndarray, stamp_ns: int, max_block_size: int = MAX_BLOCK_SIZE,
               check_values: bool = True) -> np.ndarray:
    """
    Check samples laid out as (n × 4) rows of t_offset, x, y, phase before they are sent.

    The checks of :func:`decode_block`: a publisher never emits a block it would refuse.

    Parameters
    ----------
    rows : numpy.ndarray
        Float64 array of shape (n, 4).
    stamp_ns : int
        Time of the first sample [ns], ≥ 0.
    max_block_size : int
        Largest allowed number of samples.
    check_values : bool
        Check finiteness, t_offset order and phase range (shape, size and stamp are
        always checked); a producer that guarantees them itself may skip these.

    Returns
    -------
    numpy.ndarray
        The rows as a C-contiguous little-endian float64 array.

    Raises
    ------
    StreamError
        'size_mismatch', 'empty', 'too_large', 'stamp', 'non_finite', 't_offset' or
        'phase_range'.

    """
    rows = np.ascontiguousarray(rows, dtype='<f8')
    if rows.ndim != 2 or rows.shape[1] != 4:
        raise StreamError('size_mismatch', f'rows must have shape (n, 4), got {rows.shape}')
    n = rows.shape[0]
    if n == 0:
        raise StreamError('empty', 'cannot encode a block without samples')
    if n > max_block_size:
        raise StreamError('too_large', f'{n} samples exceed the maximum block size '
                                       f'{max_block_size}')
    if int(stamp_ns) < 0:
        raise StreamError('stamp', f'stamp_ns must be >= 0, got {int(stamp_ns)}')
    if check_values:
        if not np.isfinite(rows).all():
            raise StreamError('non_finite', 'cannot encode non-finite samples')
        t = rows[:, 0]
        if n > 1 and not (t[1:] > t[:-1]).all():
            raise StreamError('t_offset', 't_offset must be strictly increasing')
        phase = rows[:, 3]
        if phase.min() < 0.0 or phase.max() > TWO_PI:
            raise StreamError('phase_range', 'phase must be in [0, 2π]')
    return rows


def rows_to_bytes(rows: np.ndarray, data: Any = None) -> array.array:
    """
    Return the message data of checked rows, reusing ``data`` if it has the right size.

    Parameters
    ----------
    rows : numpy.ndarray
        The output of :func:`check_rows`.
    data : array.array, optional
        The ``data`` of a message to reuse (overwritten in place, no allocation).

    Returns
    -------
    array.array
        Bytes of the rows (typecode 'B'), what rclpy holds in ``PointCloud2.data``.

    """
    src = memoryview(rows).cast('B')
    if isinstance(data, array.array) and len(data) == src.nbytes:
        memoryview(data).cast('B')[:] = src
        return data
    out = array.array('B')
    out.frombytes(src)
    return out
