"""Tests of the probe-stream codec (rotor_monitor.interface.probe_stream and .messages)."""

import array
import math
import struct

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

# PointCloud2 and PointField come through rotor_monitor.interface.messages so that this
# file's import order is the same for ament_flake8's default config and for the
# project's --application-import-names rotor_monitor (sensor_msgs would sort after it).
from rotor_monitor.interface.messages import (encode_block, encode_rows, make_fields,
                                              PointCloud2, PointField, RowsSerializer)
from rotor_monitor.interface.probe_stream import (decode_block, ERROR_KINDS, FLOAT64,
                                                  FRAME_ID, MAX_BLOCK_SIZE, ProbeBlock,
                                                  StreamError)


def test_the_field_datatype_is_the_message_constant():
    """The ROS-free codec's FLOAT64 is sensor_msgs/PointField.FLOAT64."""
    assert FLOAT64 == PointField.FLOAT64


def _block(n=16, fs=10_000.0, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fs
    x = rng.normal(0.0, 1e-4, n)
    y = rng.normal(0.0, 1e-4, n)
    phase = np.mod(2.0 * np.pi * 40.0 * t + 0.3, 2.0 * np.pi)
    return t, x, y, phase


def _manual_cloud(values, stamp_ns=5, fields=None, point_step=32, bigendian=False,
                  width=None, row_step=None, height=1):
    # Built by hand with struct, independent of encode_block.
    fmt = '>' if bigendian else '<'
    data = b''.join(struct.pack(fmt + 'dddd', *row) for row in values)
    msg = PointCloud2()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
    msg.header.frame_id = FRAME_ID
    msg.height = height
    msg.width = len(values) if width is None else width
    msg.fields = make_fields() if fields is None else fields
    msg.is_bigendian = bigendian
    msg.point_step = point_step
    msg.row_step = point_step * msg.width if row_step is None else row_step
    msg.data = array.array('B', data)
    msg.is_dense = True
    return msg


def test_round_trip_preserves_values_layout_and_stamp():
    """Encoded bytes follow the interface and decode back to the same arrays."""
    t, x, y, phase = _block(100)
    stamp = 1_700_000_000_123_456_789
    msg = encode_block(stamp, t, x, y, phase)
    assert (msg.height, msg.width, msg.point_step, msg.row_step) == (1, 100, 32, 3200)
    assert msg.is_dense and not msg.is_bigendian and msg.header.frame_id == FRAME_ID
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
    assert [(f.name, f.offset, f.datatype, f.count) for f in msg.fields] == [
        ('t_offset', 0, PointField.FLOAT64, 1), ('x', 8, PointField.FLOAT64, 1),
        ('y', 16, PointField.FLOAT64, 1), ('phase', 24, PointField.FLOAT64, 1)]
    # Byte layout read back with struct, independent of the numpy dtype.
    raw = bytes(msg.data)
    assert len(raw) == 3200
    assert struct.unpack_from('<dddd', raw, 32 * 7) == (t[7], x[7], y[7], phase[7])
    blk = decode_block(msg)
    assert isinstance(blk, ProbeBlock) and len(blk) == 100
    assert blk.stamp_ns == stamp
    for a, b in ((blk.t_offset, t), (blk.x, x), (blk.y, y), (blk.phase, phase)):
        assert np.array_equal(a, b)
        assert a.flags.c_contiguous and a.flags.writeable
    np.testing.assert_allclose(blk.t, stamp * 1e-9 + t, rtol=0, atol=1e-6)
    assert blk.sample_period == pytest.approx(1e-4, rel=1e-12)
    assert blk.end_ns == stamp + 100 * 100_000


def test_decode_of_a_serialized_message_and_of_a_hand_built_one():
    """Decode works on a message that went through CDR and on one packed by struct."""
    t, x, y, phase = _block(64)
    wire = serialize_message(encode_block(42, t, x, y, phase))
    # The payload is 64 * 32 bytes plus a small header.
    assert 64 * 32 < len(wire) < 64 * 32 + 400
    received = deserialize_message(wire, PointCloud2)
    blk = decode_block(received)
    assert np.array_equal(blk.x, x) and np.array_equal(blk.phase, phase)
    hand = _manual_cloud(list(zip(t, x, y, phase)), stamp_ns=42)
    assert np.array_equal(decode_block(hand).y, y)


def _rows(t, x, y, phase):
    return np.ascontiguousarray(np.column_stack([t, x, y, phase]))


def test_serialized_rows_are_the_message_encode_rows_builds():
    """The RowsSerializer's bytes deserialize to encode_rows's message, block sizes changing."""
    ser = RowsSerializer(frame_id='probe_frame_7')
    # Epoch stamps (sec near 1.8e9, odd nanoseconds), zero, sizes up and down again.
    for n, stamp in ((64, 1_797_927_504_740_691_901), (1, 0), (700, 123_456_789),
                     (64, 5), (MAX_BLOCK_SIZE, 1_800_000_000_999_999_999)):
        rows = _rows(*_block(n, seed=n))
        wire = ser(stamp, rows)
        assert isinstance(wire, bytes)
        got = deserialize_message(wire, PointCloud2)
        want = encode_rows(stamp, rows, frame_id='probe_frame_7')
        assert got == want
        # Same length as rclpy's own serialization (only padding bytes may differ).
        assert len(wire) == len(serialize_message(want))
        blk = decode_block(got, expected_frame_id='probe_frame_7')
        assert blk.stamp_ns == stamp
        assert np.array_equal(np.column_stack([blk.t_offset, blk.x, blk.y, blk.phase]), rows)


def test_serialized_rows_refuse_what_encode_rows_refuses():
    """The same checks as encode_rows: a bad block raises and no bytes are produced."""
    ser = RowsSerializer()
    t, x, y, phase = _block(8)
    bad = _rows(t, x, y, phase)
    bad[3, 1] = np.nan
    with pytest.raises(StreamError, match='non_finite'):
        ser(0, bad)
    with pytest.raises(StreamError, match='stamp'):
        ser(-1, _rows(t, x, y, phase))
    with pytest.raises(StreamError, match='too_large'):
        RowsSerializer(max_block_size=4)(0, _rows(t, x, y, phase))


def test_decoded_arrays_do_not_alias_the_message_buffer():
    """The block owns its arrays; later changes to the message do not leak in."""
    t, x, y, phase = _block(8)
    msg = encode_block(0, t, x, y, phase)
    blk = decode_block(msg)
    msg.data[8:16] = array.array('B', struct.pack('<d', 99.0))
    assert blk.x[0] == x[0]
    assert decode_block(msg).x[0] == 99.0


def test_field_order_in_the_list_does_not_matter():
    """Fields are found by name, not by their position in the list."""
    t, x, y, phase = _block(4)
    msg = _manual_cloud(list(zip(t, x, y, phase)), fields=list(reversed(make_fields())))
    assert np.array_equal(decode_block(msg).t_offset, t)


def _fields(**change):
    out = make_fields()
    for f in out:
        if f.name in change:
            for k, v in change[f.name].items():
                setattr(f, k, v)
    return out


GOOD = [(0.0, 1e-5, -2e-5, 0.1), (1e-4, 2e-5, -1e-5, 0.2), (2e-4, 3e-5, 0.0, 0.3)]


@pytest.mark.parametrize('kind, kwargs, values', [
    ('empty', {}, []),
    ('empty', {'height': 0}, GOOD),
    ('height', {'height': 2, 'width': 3}, GOOD),
    ('fields', {'fields': make_fields()[:3]}, GOOD),
    ('fields', {'fields': make_fields() + [PointField(name='x', offset=8, datatype=8,
                                                      count=1)]}, GOOD),
    ('fields', {'fields': make_fields() + [PointField(name='z', offset=32, datatype=8,
                                                      count=1)]}, GOOD),
    ('fields', {'fields': _fields(x={'datatype': PointField.FLOAT32})}, GOOD),
    ('fields', {'fields': _fields(y={'count': 2})}, GOOD),
    ('fields', {'fields': _fields(phase={'offset': 16})}, GOOD),
    ('endianness', {'bigendian': True}, GOOD),
    ('point_step', {'point_step': 24}, GOOD),
    ('point_step', {'point_step': 40}, GOOD),
    ('row_step', {'row_step': 95}, GOOD),
    ('size_mismatch', {'width': 4}, GOOD),
    ('non_finite', {}, [GOOD[0], (1e-4, math.nan, 0.0, 0.2)]),
    ('non_finite', {}, [GOOD[0], (1e-4, 0.0, 0.0, math.inf)]),
    ('non_finite', {}, [(-math.inf, 0.0, 0.0, 0.2), GOOD[1]]),
    ('t_offset', {}, [GOOD[1], GOOD[0]]),
    ('t_offset', {}, [GOOD[0], GOOD[0]]),
    ('phase_range', {}, [(0.0, 0.0, 0.0, -0.01)]),
    ('phase_range', {}, [(0.0, 0.0, 0.0, 7.0)]),
])
def test_each_malformed_message_raises_its_kind(kind, kwargs, values):
    """Every malformation raises StreamError with its stable kind and a reason."""
    msg = _manual_cloud(values, **kwargs)
    with pytest.raises(StreamError) as err:
        decode_block(msg)
    assert err.value.kind == kind, str(err.value)
    assert kind in ERROR_KINDS
    assert str(err.value).startswith(kind + ': ') and len(err.value.message) > 10


def test_too_large_is_checked_before_touching_the_data():
    """An oversized width is refused without reading the payload."""
    msg = _manual_cloud(GOOD, width=MAX_BLOCK_SIZE + 1)
    with pytest.raises(StreamError) as err:
        decode_block(msg)
    assert err.value.kind == 'too_large'
    with pytest.raises(StreamError) as err:
        decode_block(_manual_cloud(GOOD), max_block_size=2)
    assert err.value.kind == 'too_large'
    assert len(decode_block(_manual_cloud(GOOD), max_block_size=3)) == 3


def test_wrong_type_frame_and_stamp():
    """Wrong message type, unexpected frame and invalid stamp are named."""
    with pytest.raises(StreamError) as err:
        decode_block(b'\x00' * 32)
    assert err.value.kind == 'type'
    msg = _manual_cloud(GOOD)
    with pytest.raises(StreamError) as err:
        decode_block(msg, expected_frame_id='base_link')
    assert err.value.kind == 'frame_id' and 'rotor_probe_plane' in err.value.message
    assert len(decode_block(msg, expected_frame_id=FRAME_ID)) == 3
    msg.header.stamp.sec = -1
    with pytest.raises(StreamError) as err:
        decode_block(msg)
    assert err.value.kind == 'stamp'


def test_error_names_the_offending_sample():
    """The reason points at the field and index of the first bad value."""
    values = [(k * 1e-4, 0.0, 0.0, 0.5) for k in range(10)]
    values[6] = (6e-4, 0.0, math.nan, 0.5)
    with pytest.raises(StreamError, match=r'y\[6\]'):
        decode_block(_manual_cloud(values))


def test_encode_refuses_what_decode_would_refuse():
    """A publisher using encode_block cannot emit an invalid block."""
    t, x, y, phase = _block(5)
    for kind, args in (
            ('size_mismatch', (t, x[:4], y, phase)),
            ('empty', ([], [], [], [])),
            ('non_finite', (t, np.r_[x[:4], np.nan], y, phase)),
            ('t_offset', (t[::-1], x, y, phase)),
            ('phase_range', (t, x, y, phase + 10.0))):
        with pytest.raises(StreamError) as err:
            encode_block(0, *args)
        assert err.value.kind == kind
    with pytest.raises(StreamError) as err:
        encode_block(-1, t, x, y, phase)
    assert err.value.kind == 'stamp'
    with pytest.raises(StreamError) as err:
        encode_block(0, t, x, y, phase, max_block_size=4)
    assert err.value.kind == 'too_large'


def test_encode_reuses_an_output_message():
    """Filling a message in place gives the same result as a new one."""
    t, x, y, phase = _block(10)
    msg = encode_block(0, t, x, y, phase)
    t2, x2, y2, phase2 = _block(7, seed=3)
    again = encode_block(10 ** 9, t2, x2, y2, phase2, out=msg)
    assert again is msg and msg.width == 7 and len(msg.data) == 7 * 32
    blk = decode_block(msg)
    assert blk.stamp_ns == 10 ** 9 and np.array_equal(blk.x, x2)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.binary(max_size=400), width=st.integers(0, 20),
       height=st.integers(0, 3), point_step=st.sampled_from([0, 8, 24, 32, 33, 64]),
       row_step=st.integers(0, 700), bigendian=st.booleans())
def test_arbitrary_bytes_decode_or_raise_stream_error(data, width, height, point_step,
                                                      row_step, bigendian):
    """Arbitrary payloads and layouts either decode to valid data or raise StreamError."""
    msg = PointCloud2()
    msg.height, msg.width = height, width
    msg.fields = make_fields()
    msg.point_step, msg.row_step, msg.is_bigendian = point_step, row_step, bigendian
    msg.data = array.array('B', data)
    try:
        blk = decode_block(msg)
    except StreamError as err:
        assert err.kind in ERROR_KINDS
        return
    # Anything accepted satisfies the whole interface.
    assert len(blk) == width and height == 1 and len(data) == 32 * width
    assert np.isfinite(blk.x).all() and np.isfinite(blk.y).all()
    assert (np.diff(blk.t_offset) > 0).all()
    assert ((blk.phase >= 0) & (blk.phase <= 2 * np.pi)).all()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True),
                          st.floats(allow_nan=True, allow_infinity=True),
                          st.floats(allow_nan=True, allow_infinity=True),
                          st.floats(-1.0, 7.0)), min_size=1, max_size=30))
def test_arbitrary_samples_decode_exactly_or_raise(values):
    """Arbitrary sample values decode exactly, or are refused only when invalid."""
    msg = _manual_cloud(values)
    arr = np.array(values, dtype=float)
    try:
        blk = decode_block(msg)
    except StreamError as err:
        assert err.kind in ('non_finite', 't_offset', 'phase_range')
        ok = (np.isfinite(arr).all() and (np.diff(arr[:, 0]) > 0).all()
              and (arr[:, 3] >= 0).all() and (arr[:, 3] <= 2 * np.pi).all())
        assert not ok
        return
    assert np.array_equal(blk.t_offset, arr[:, 0]) and np.array_equal(blk.x, arr[:, 1])
    assert np.array_equal(blk.y, arr[:, 2]) and np.array_equal(blk.phase, arr[:, 3])
