"""
Faulty recordings: reported as the live detector reports them, and never fatal.

* truncated files (no footer, as after a crash): analysed up to the last complete
  message, uncompressed and zstd chunks, with a warning;
* malformed messages (wrong layout, NaN, missing fields, CDR bytes that do not decode, a
  bad rotor_state), gaps, repeats and two publishers interleaved on one topic: the same
  fault kinds, counts and texts as the detector core fed the original messages, and the
  analysis goes on after them;
* existing outputs are never overwritten.
"""

import json
import math

from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk, StreamReader
from mcap.writer import Writer
import numpy as np
import pytest
from rclpy.serialization import serialize_message

from rotor_monitor.bag.analyze import BagAnalysis
from rotor_monitor.bag.reader import BagMessage, MessageStream, open_bag
from rotor_monitor.bag.schemas import message_definition
from rotor_monitor.bag.sim_recording import record_sim
from rotor_monitor.core.cli import main
from rotor_monitor.detector.params import DetectorConfig
from rotor_monitor.interface.messages import JointState, PointField
from rotor_monitor.interface.probe_stream import decode_block
from rotor_monitor.sim.params import SimConfig
from support.signals import (  # noqa: I100, I201 - the tests' helpers
    FN, pack, rolling_orbit, stream)

PC2, JS = 'sensor_msgs/msg/PointCloud2', 'sensor_msgs/msg/JointState'


def analyze_json(capsys, bag, tmp_path, *args):
    """Run analyze in process; return its JSON summary."""
    assert main(['analyze', str(bag), '-o', str(tmp_path / 'r.csv'), '--no-rerun', '--json',
                 *args]) == 0
    return json.loads(capsys.readouterr().out)


def probe_payloads(path):
    """Return the CDR bytes of every probe message of a complete file, in order."""
    out = []
    with open(path, 'rb') as f:
        for _, _, m in make_reader(f).iter_messages(topics=['/probes']):
            out.append(bytes(m.data))
    return out


def test_truncated_uncompressed_bag_is_read_to_its_last_complete_message(tmp_path, capsys):
    """Cut inside probe message 12: blocks 0..11 are analysed, as in the complete bag."""
    bag = tmp_path / 'crash'
    record_sim(SimConfig(), str(bag), 4.0, topics=['/probes', '/rotor_state'])
    file = bag / 'crash_0.mcap'
    full = analyze_json(capsys, bag, tmp_path)
    (tmp_path / 'r.csv').unlink()
    payloads = probe_payloads(file)
    data = file.read_bytes()
    k = 12
    at = data.find(payloads[k])
    assert at > 0 and data.find(payloads[k], at + 1) < 0
    file.write_bytes(data[:at + len(payloads[k]) // 2])
    cut = analyze_json(capsys, bag, tmp_path)
    assert cut['blocks'] == k and cut['faults'] == {}
    assert any('truncated' in w and 'complete message' in w for w in cut['warnings'])
    # Windows of the first k blocks: the complete bag's first k - 1 windows.
    assert cut['windows'] == k - 1
    assert cut['segments'][0]['regime'] == full['segments'][0]['regime']


def test_truncated_zstd_bag_recovers_the_complete_records_of_the_torn_chunk(tmp_path, capsys):
    """A cut at 70 % of a zstd file: at least every message of the complete chunks."""
    bag = tmp_path / 'z'
    record_sim(SimConfig(), str(bag), 6.0, compression='zstd',
               topics=['/probes', '/rotor_state'])
    file = bag / 'z_0.mcap'
    with open(file, 'rb') as f:
        summary = make_reader(f).get_summary()
    cut_at = int(file.stat().st_size * 0.7)
    complete = [c for c in summary.chunk_indexes
                if c.chunk_start_offset + c.chunk_length <= cut_at]
    expected = [m for _, _, m in _iter_all(file)
                if any(c.message_start_time <= m.log_time <= c.message_end_time
                       for c in complete)]
    n_complete_probes = sum(1 for m in expected if m.channel_id == _channel(summary, '/probes'))
    file.write_bytes(file.read_bytes()[:cut_at])
    msgs = list(MessageStream(open_bag(bag), ['/probes']))
    assert len(msgs) >= n_complete_probes > 0
    assert all(m.error is None for m in msgs)
    stamps = [decode_block(m.value).stamp_ns for m in msgs]
    assert stamps == sorted(stamps) and len(set(np.diff(stamps))) == 1  # a gap-free prefix
    result = analyze_json(capsys, bag, tmp_path)
    assert result['blocks'] == len(msgs) and result['faults'] == {}
    assert any('torn chunk' in w and 'zstd' in w for w in result['warnings'])


def _iter_all(path):
    with open(path, 'rb') as f:
        yield from make_reader(f).iter_messages()


def _channel(summary, topic):
    return next(c.id for c in summary.channels.values() if c.topic == topic)


# ------------------------------------------------------------ malformed and interleaved

class RawBag:
    """An MCAP file written with mcap's plain writer: any bytes on any channel."""

    def __init__(self, path):
        """Start the file with both schemas."""
        self.f = open(path, 'wb')
        self.w = Writer(self.f)
        self.w.start(profile='ros2', library='test')
        self.schema = {t: self.w.register_schema(t, 'ros2msg', message_definition(t).encode())
                       for t in (PC2, JS)}

    def channel(self, topic, type_name):
        """Register another channel: two on one topic are two publishers."""
        return self.w.register_channel(topic, 'cdr', self.schema[type_name])

    def write(self, channel, data, t_ns):
        """Append a message."""
        self.w.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns)

    def close(self):
        """Finish the file."""
        self.w.finish()
        self.f.close()


def bad_blocks(good):
    """Malformed variants of a good block: (label, message)."""
    def copy():
        m = pack(0, [0.0], [0.0], [0.0], [0.0])
        m.header, m.height, m.width = good.header, good.height, good.width
        m.fields, m.is_bigendian = list(good.fields), good.is_bigendian
        m.point_step, m.row_step, m.data = good.point_step, good.row_step, bytes(good.data)
        m.is_dense = good.is_dense
        return m
    step = copy()
    step.point_step = 24
    nan = copy()
    arr = np.frombuffer(bytes(nan.data), dtype='<f8').copy()
    arr[5] = math.nan
    nan.data = arr.tobytes()
    fields = copy()
    fields.fields = [PointField(name=n, offset=8 * i, datatype=PointField.FLOAT64, count=1)
                     for i, n in enumerate(('t_offset', 'x', 'y'))]
    return [step, nan, fields]


def test_malformed_messages_and_interleaved_publishers_are_reported_as_live(tmp_path, capsys):
    """Every fault of the live core, same kinds, counts and texts; analysis goes on."""
    omega = 0.4
    orbit, _, _ = rolling_orbit(omega)
    good = stream(orbit, omega, 4.096, block=1024, t0_ns=50 * 10**9)  # 40 blocks
    other = stream(orbit, omega, 0.4096, block=1024, t0_ns=10 * 10**9, seed=7)
    speed = omega * 2 * math.pi * FN
    sequence = []  # (topic, message or raw bytes) in recording order
    for k, blk in enumerate(good):
        if k == 6:
            continue  # a dropped block: a gap
        sequence.append(('/probes', blk))
        if k == 8:
            sequence.append(('/probes', blk))  # a repeated block
        if k == 12:
            sequence += [('/probes', b) for b in bad_blocks(blk)]
            sequence.append(('/probes', b'\x00\x01\x00\x00garbage'))  # not CDR at all
        if k in (20, 21):  # a second publisher with an older clock, interleaved
            sequence.append(('/probes2', other[k - 20]))
        st = JointState()
        st.header.stamp = blk.header.stamp
        st.name = ['rotor'] if k != 15 else ['rotor', 'spare']
        st.position, st.velocity = [0.0] * len(st.name), [speed] * len(st.name)
        sequence.append(('/rotor_state', st))
    bag = RawBag(tmp_path / 'bad.mcap')
    ch = {'/probes': bag.channel('/probes', PC2), '/probes2': bag.channel('/probes', PC2),
          '/rotor_state': bag.channel('/rotor_state', JS)}
    t = 60 * 10**9
    for topic, msg in sequence:
        t += 50_000_000
        bag.write(ch[topic], msg if isinstance(msg, bytes) else serialize_message(msg), t)
    bag.close()
    result = analyze_json(capsys, tmp_path / 'bad.mcap', tmp_path)

    # The reference: the core fed the original messages at the same times.
    ref = BagAnalysis(DetectorConfig(rerun_mode='off'), lambda row: None)
    t = 60 * 10**9
    for topic, msg in sequence:
        t += 50_000_000
        if isinstance(msg, bytes):
            value, error = None, ValueError('not CDR')
        else:
            value, error = msg, None
        ref.feed(BagMessage('/probes' if topic == '/probes2' else topic, 0, t, t, value,
                            error, 0))
    faults = result['faults']
    assert {'stamp_gap', 'stamp_repeated', 'stamp_backwards', 'malformed_point_step',
            'malformed_non_finite', 'malformed_fields', 'malformed_type',
            'rotor_state'} <= set(faults)
    expected = ref.faults()
    assert set(faults) == set(expected)
    for kind, f in faults.items():
        assert f['count'] == expected[kind]['count'] and f['level'] == expected[kind]['level']
        if kind != 'malformed_type':  # the decoder's own exception text differs
            assert f['detail'] == expected[kind]['detail'], kind
    assert 'undecodable message' in faults['malformed_type']['detail']
    assert faults['malformed_non_finite']['level'] == 'ERROR'
    # Each old block steps back; each return to the new stream and the dropped block gap.
    assert faults['stamp_backwards']['count'] == 2 and faults['stamp_gap']['count'] == 3
    assert faults['stamp_repeated']['count'] == 1

    def same(text):  # the decoder's own exception text is the one difference
        return text.split('undecodable message:')[0]
    assert [same(line['text']) for line in result['log']] == \
        [same(line.text) for line in ref.log_lines]
    assert result['undecodable'] == 1
    assert any('2 channels' in w for w in result['warnings'])
    # Nothing stopped the run: windows after every fault, the last one pure rolling.
    assert result['segments'][-1]['regime'] == 'pure_rolling'
    assert result['segments'][-1]['end'] > 3.5


def test_existing_outputs_are_never_overwritten(tmp_path, capsys):
    """An existing report or recording: one line, exit 2, the file untouched."""
    omega = 0.4
    orbit, _, _ = rolling_orbit(omega)
    bag = RawBag(tmp_path / 'b.mcap')
    ch = bag.channel('/probes', PC2)
    for k, blk in enumerate(stream(orbit, omega, 0.4096, block=1024)):
        bag.write(ch, serialize_message(blk), k)
    bag.close()
    for option in ('-o', '--rerun'):
        target = tmp_path / ('mine.csv' if option == '-o' else 'mine.rrd')
        target.write_text('precious')
        args = ['analyze', str(tmp_path / 'b.mcap'), option, str(target)]
        if option == '--rerun':
            args += ['-o', str(tmp_path / 'new.csv')]
        assert main(args) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and 'refusing to overwrite' in err
        assert target.read_text() == 'precious'
        assert not (tmp_path / 'new.csv').exists()


@pytest.mark.parametrize('make, needle', [
    (lambda p: p, 'no such bag'),
    (lambda p: (p.mkdir(), p)[1], 'neither metadata.yaml nor'),
    (lambda p: (p.write_bytes(b'not an mcap file at all'), p)[1], 'not an MCAP file'),
])
def test_a_path_that_is_not_a_bag_gets_one_line(tmp_path, capsys, make, needle):
    """Missing path, empty directory, not MCAP: exit 2 with the reason."""
    path = make(tmp_path / 'x')
    assert main(['analyze', str(path), '-o', str(tmp_path / 'r.csv'), '--no-rerun']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_a_bag_cut_between_two_chunks_keeps_every_message_before_the_cut(tmp_path):
    """The file ends exactly after a chunk: all its messages, a warning, nothing torn."""
    bag = tmp_path / 'c'
    record_sim(SimConfig(), str(bag), 4.0, topics=['/probes', '/rotor_state'])
    file = bag / 'c_0.mcap'
    with open(file, 'rb') as f:
        first = make_reader(f).get_summary().chunk_indexes[0]
    with open(file, 'rb') as f:
        chunk = next(r for r in StreamReader(f, emit_chunks=True).records
                     if isinstance(r, Chunk))
    expected = [r.log_time for r in breakup_chunk(chunk) if isinstance(r, Message)]
    file.write_bytes(file.read_bytes()[:first.chunk_start_offset + first.chunk_length])
    info = open_bag(bag)
    got = [m.log_time_ns for m in MessageStream(info, ['/probes', '/rotor_state'])]
    assert got == expected and len(got) > 4
    assert len(info.warnings) == 1 and 'the end of a complete record' in info.warnings[0]
