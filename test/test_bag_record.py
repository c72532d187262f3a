"""
The bag writer and ``record-sim``: rosbag2's layout, and the sim node's messages in it.

The layout is checked against what rosbag2 0.26 (Jazzy) writes (its metadata_io/yaml
sources and its MCAP storage plugin), read back with the ``mcap`` library; the messages
against those the ``sim`` node itself publishes with the same parameters, byte for byte.
"""

from diagnostic_msgs.msg import DiagnosticStatus
from mcap.reader import make_reader
import pytest
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
import yaml

from rotor_monitor.bag.schemas import message_definition, type_hash  # noqa: I100
from rotor_monitor.bag.sim_recording import record_sim, SimBlocks
from rotor_monitor.bag.writer import BagExistsError, BagWriter
from rotor_monitor.core.cli import main
from rotor_monitor.interface.messages import JointState, PointCloud2
from rotor_monitor.sim.node import SimNode
from rotor_monitor.sim.params import SimConfig

TYPES = {'/probes': 'sensor_msgs/msg/PointCloud2', '/rotor_state': 'sensor_msgs/msg/JointState',
         '/sim/ground_truth': 'diagnostic_msgs/msg/DiagnosticStatus',
         '/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}

CLASSES = {'/probes': PointCloud2, '/rotor_state': JointState,
           '/sim/ground_truth': DiagnosticStatus}


def _read(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        header = reader.get_header()
        msgs = [(c.topic, m.log_time, m.publish_time, m.sequence, bytes(m.data))
                for _, c, m in reader.iter_messages()]
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return header, summary, msgs, meta


def test_layout_metadata_schemas_and_channels_are_rosbag2s(tmp_path):
    """DIR/DIR_0.mcap + metadata.yaml v9; ros2msg schemas with dependencies; QoS in channels."""
    cfg = SimConfig(block_size=1000, reliable=False)
    out = tmp_path / 'run'
    record_sim(cfg, str(out), 1.0, epoch_ns=1_700_000_000_000_000_000)
    assert sorted(p.name for p in out.iterdir()) == ['metadata.yaml', 'run_0.mcap']
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    header, summary, msgs, meta = _read(out / 'run_0.mcap')
    assert header.profile == 'ros2'
    # The file's own statistics agree with metadata.yaml.
    stats = summary.statistics
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == stats.message_count == len(msgs) == 4 * 10
    assert info['starting_time']['nanoseconds_since_epoch'] == stats.message_start_time
    assert info['duration']['nanoseconds'] == stats.message_end_time - stats.message_start_time
    assert info['files'][0]['path'] == 'run_0.mcap' and info['files'][0]['message_count'] == 40
    assert info['ros_distro'] == 'jazzy' and info['custom_data']['sim.mu'] == '0.2'
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    # The first block is logged when its last sample has passed: 0.1 s after its stamp.
    assert stats.message_start_time == 1_700_000_000_000_000_000 + 100_000_000
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(TYPES)
    for name, t in topics.items():
        tm = t['topic_metadata']
        assert tm['type'] == TYPES[name] and tm['serialization_format'] == 'cdr'
        assert t['message_count'] == 10
        assert tm['type_description_hash'].startswith('RIHS01_')
        (qos,) = tm['offered_qos_profiles']
        assert qos['reliability'] == ('best_effort' if name in ('/probes', '/rotor_state')
                                      else 'reliable')
        assert qos['history'] == 'unknown' and qos['depth'] == 0
        assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert ch.message_encoding == 'cdr' and schema.encoding == 'ros2msg'
        assert schema.name == TYPES[ch.topic]
        assert yaml.safe_load(ch.metadata['offered_qos_profiles']) == \
            topics[ch.topic]['topic_metadata']['offered_qos_profiles']
        assert ch.metadata['topic_type_hash'] == type_hash(schema.name)
    # rosbag2's own copy of the metadata inside the file.
    inner = yaml.safe_load(meta['rosbag2']['serialized_metadata'])
    assert inner['message_count'] == 40 and inner['version'] == 9
    # rosbag2's concatenation: root text, then each dependency once, sorted, depth first.
    text = message_definition('sensor_msgs/msg/PointCloud2')
    heads = [line for line in text.splitlines() if line.startswith('MSG: ')]
    assert heads == ['MSG: sensor_msgs/PointField', 'MSG: std_msgs/Header',
                     'MSG: builtin_interfaces/Time']
    assert text.count('=' * 80 + '\n') == 3 and 'uint8[] data' in text
    # Every message and its send/receive times, with rosbag2's sequence 0.
    assert all(seq == 0 and log == pub for _, log, pub, seq, _ in msgs)


def test_the_bag_holds_the_messages_the_sim_node_publishes(ctx, tmp_path):
    """
    Same parameters (a ramp, noise, runout, probes at 30/120 deg): equal messages.

    Compared decoded: Fast CDR leaves its alignment padding uninitialised, so two
    serializations of one message may differ in those bytes.
    """
    context, _ = ctx
    params = {'block_size': 700, 'noise_m_rms': 2e-6, 'noise_seed': 3, 'runout_m': 1e-6,
              'runout_angle_deg': 30.0, 'probe_x_angle_deg': 30.0,
              'probe_y_angle_deg': 120.0, 'profile': 'ramp', 'ramp_start_rpm': 1800.0,
              'ramp_end_rpm': 3000.0, 'ramp_rate_rpm_per_s': 2000.0, 'mu': 0.25}
    node = SimNode('sim', context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in dict(params, rate_factor=0.0).items()])
    sent = {'/probes': [], '/rotor_state': [], '/sim/ground_truth': []}
    # The node reuses its message objects: keep the bytes of each publication (and it
    # builds a topic's messages only while someone subscribes).
    for pub in (node._probe_pub, node._state_pub, node._truth_pub):
        pub.get_subscription_count = lambda: 1
    node._probe_pub.publish = lambda m: sent['/probes'].append(  # sent serialized
        m if isinstance(m, bytes) else serialize_message(m))
    node._state_pub.publish = lambda m: sent['/rotor_state'].append(serialize_message(m))
    node._truth_pub.publish = lambda m: sent['/sim/ground_truth'].append(
        serialize_message(m))
    try:
        for _ in range(8):
            assert node.step()
    finally:
        node.destroy_node()
    cfg = SimConfig(**params)
    record_sim(cfg, str(tmp_path / 'b'), 8 * 700 / cfg.sample_rate_hz,
               epoch_ns=node.epoch_ns)
    _, _, msgs, _ = _read(tmp_path / 'b' / 'b_0.mcap')
    for topic, expected in sent.items():
        cls = CLASSES[topic]
        got = [deserialize_message(data, cls) for t, _, _, _, data in msgs if t == topic]
        assert len(got) == len(expected) == 8
        assert got == [deserialize_message(data, cls) for data in expected], topic


def test_blocks_follow_each_other_without_gaps(tmp_path):
    """Stamps advance by exactly one block; the ground truth names the block it describes."""
    cfg = SimConfig(block_size=512, sample_rate_hz=5000.0)
    blocks = list(SimBlocks(cfg, epoch_ns=10**9).blocks(1.0))
    assert len(blocks) == 10  # 1 s in blocks of 0.1024 s, rounded up
    for k, b in enumerate(blocks):
        assert b.stamp_ns == 10**9 + round(k * 512 / 5000.0 * 1e9)
        truth = {kv.key: kv.value for kv in b.messages[2][1].values}
        assert int(truth['stamp_ns']) == b.stamp_ns and int(truth['sequence']) == k


def test_an_existing_output_is_never_overwritten(tmp_path, capsys):
    """record-sim into an existing directory: one line, exit 2, the directory untouched."""
    out = tmp_path / 'mine'
    out.mkdir()
    (out / 'data.txt').write_text('precious')
    assert main(['record-sim', str(out), '--duration', '1']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'refusing to overwrite' in err
    assert [p.name for p in out.iterdir()] == ['data.txt']
    assert (out / 'data.txt').read_text() == 'precious'
    with pytest.raises(BagExistsError):
        BagWriter(out)


def test_a_missing_parent_folder_is_refused_not_created(tmp_path, capsys):
    """record-sim /missing/dir/bag: one line naming the folder, exit 2, nothing created."""
    out = tmp_path / 'missing' / 'dir' / 'bag'
    assert main(['record-sim', str(out), '--duration', '0.2']) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and 'output' in err and 'does not exist' in err, err
    assert str(tmp_path / 'missing' / 'dir') in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('signame', ['SIGTERM', 'SIGINT'])
def test_a_signal_closes_the_bag_with_its_metadata_and_every_message(tmp_path, signame):
    """A recording ended by SIGTERM (kill, docker stop) or Ctrl-C reads back complete."""
    import os
    from pathlib import Path
    import signal
    import subprocess
    import sys
    import time
    from rotor_monitor.bag.reader import MessageStream, open_bag
    out = tmp_path / 'long'
    repo = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(repo))
    proc = subprocess.Popen([sys.executable, '-m', 'rotor_monitor.core.cli', 'record-sim',
                             str(out), '--duration', '100000', '-q', '--topics', 'probes'],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        mcap = out / 'long_0.mcap'
        deadline = time.monotonic() + 60
        # Some blocks written (a chunk flushed), the run far from its end.
        while not (mcap.exists() and mcap.stat().st_size > 0):
            assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()
            time.sleep(0.05)
        time.sleep(0.5)
        proc.send_signal(getattr(signal, signame))
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert 'interrupted' in err and 'Traceback' not in err, err
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    n = meta['message_count']
    assert 0 < n < 100000 * 5000 / 512
    # Every message counted is in the file (the signal never cuts a chunk being flushed).
    assert len(list(MessageStream(open_bag(out), ['/probes']))) == n


@pytest.mark.parametrize('args, text', [
    (['-p', 'mu=abc'], "-p mu: 'abc' is not a number"),
    (['-p', 'block_size=abc'], "-p block_size: 'abc' is not an integer"),
    (['-p', 'reliable=yes'], "-p reliable: 'yes' is not true or false"),
])
def test_an_unreadable_value_is_named_in_words(tmp_path, capsys, args, text):
    assert main(['record-sim', str(tmp_path / 'x'), *args]) == 2
    assert capsys.readouterr().err.strip() == f'rotor-monitor record-sim: error: {text}'


def test_a_hint_gives_this_command_lines_syntax_not_ros(tmp_path, capsys):
    """The sim config's hint (reliable:=true for the node) as record-sim takes it."""
    assert main(['record-sim', str(tmp_path / 'x'), '-p', 'block_size=16384']) == 2
    err = capsys.readouterr().err.strip()
    assert 'use -p reliable=true or' in err and ':=' not in err, err


@pytest.mark.parametrize('args, needle', [
    (['-p', 'mu=abc'], '-p mu'),
    (['-p', 'nope=1'], '-p nope: unknown'),
    (['-p', 'rate_factor=2'], '-p rate_factor'),
    (['-p', 'clearance_m=0.01'], 'clearance_m'),
    (['--duration', '0'], '--duration'),
    (['--topics', '/tf'], '--topics'),
])
def test_bad_arguments_get_one_line_and_status_2(tmp_path, capsys, args, needle):
    """Every refusal names the option; nothing is created."""
    out = tmp_path / 'x'
    assert main(['record-sim', str(out), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_a_selection_of_topics_is_recorded_as_ros2_bag_record_topics(tmp_path, capsys):
    """--topics probes rotor_state: what `ros2 bag record /probes /rotor_state` keeps."""
    out = tmp_path / 'two'
    assert main(['record-sim', str(out), '--duration', '0.5', '--topics', 'probes',
                 'rotor_state', '--json', '--compression', 'zstd']) == 0
    _, summary, msgs, _ = _read(out / 'two_0.mcap')
    assert {c.topic for c in summary.channels.values()} == {'/probes', '/rotor_state'}
    assert {t for t, *_ in msgs} == {'/probes', '/rotor_state'}
    assert all(ci.compression == 'zstd' for ci in summary.chunk_indexes)


def test_every_machine_parameter_of_the_recorded_sim_is_checked_against_the_detector():
    """A bag's machine (custom_data) differing from the detector's is named, field by field."""
    from dataclasses import fields

    from rotor_monitor.bag.cli import _machine_mismatch
    from rotor_monitor.bag.sim_recording import custom_data
    from rotor_monitor.core.machine import Machine
    from rotor_monitor.detector.params import DetectorConfig
    from rotor_monitor.sim.params import SimConfig

    assert _machine_mismatch({'custom_data': custom_data(SimConfig())}, DetectorConfig()) == []
    for f in fields(Machine):
        if f.name == 'machine_name':
            continue
        value = getattr(SimConfig(), f.name)
        sim = SimConfig(**{f.name: value * 0.7 if value else 0.01})
        mismatch = _machine_mismatch({'custom_data': custom_data(sim)}, DetectorConfig())
        assert [m.split('=')[0] for m in mismatch] == [f.name], f.name


def test_one_file_of_a_bag_keeps_the_recorded_machine(tmp_path):
    """An .mcap given alone reads its bag's custom_data (the machine check needs it)."""
    from rotor_monitor.bag.reader import open_bag

    cfg = SimConfig(block_size=1000, reliable=False, mu=0.31)
    out = tmp_path / 'run'
    record_sim(cfg, str(out), 0.2, epoch_ns=1_700_000_000_000_000_000)
    whole, one = open_bag(out), open_bag(out / 'run_0.mcap')
    assert one.metadata['custom_data'] == whole.metadata['custom_data']
    assert float(one.metadata['custom_data']['sim.mu']) == 0.31
    assert one.start_ns is None     # the bag's times are not this file's
    copy = tmp_path / 'alone.mcap'      # the same file outside its bag: nothing to take
    copy.write_bytes((out / 'run_0.mcap').read_bytes())
    assert open_bag(copy).metadata == {}
