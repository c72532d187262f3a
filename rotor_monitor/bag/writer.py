"""
Write a rosbag2 recording as ``ros2 bag record -s mcap`` of ROS 2 Jazzy does.

Layout (rosbag2 0.26, the Jazzy release): a directory ``DIR`` holding ``DIR_0.mcap`` and
``metadata.yaml`` (``rosbag2_bagfile_information``, version 9).  The MCAP file has the
``ros2`` profile; one schema per message type (encoding ``ros2msg``, the full definition
of :func:`rotor_monitor.bag.schemas.message_definition`, named e.g.
``sensor_msgs/msg/PointCloud2``); one channel per topic (message encoding ``cdr``, user
data ``offered_qos_profiles`` and ``topic_type_hash``); messages with ``sequence`` 0,
``log_time`` = receive time and ``publish_time`` = send time; chunks of 768 KiB without
compression (the storage plugin's defaults); and, before the summary, a metadata record
``rosbag2`` whose ``serialized_metadata`` is the YAML of the bag's metadata.

Messages are serialized with ``rclpy.serialization.serialize_message``, the CDR bytes the
middleware sends and the recorder stores.  The directory must not exist: nothing a user
recorded is ever overwritten.  Closing (also on an exception or Ctrl-C) finishes the MCAP
file and writes ``metadata.yaml``, so what was written up to then is a complete bag.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence

from mcap.writer import CompressionType, Writer
import yaml

from rotor_monitor.bag.commands import COMPRESSION_NAMES  # noqa: I100 - as below
from rotor_monitor.bag.schemas import (  # noqa: I100 - ament counts it as third party
    message_definition, MESSAGE_ENCODING, OfferedQos, qos_profiles_yaml, SCHEMA_ENCODING,
    type_hash)

#: Version of the metadata that rosbag2 of Jazzy writes.
METADATA_VERSION = 9
METADATA_FILE = 'metadata.yaml'
#: Chunk size of libmcap's writer, which the rosbag2 MCAP plugin keeps [bytes].
CHUNK_SIZE = 768 * 1024
COMPRESSIONS = dict(zip(COMPRESSION_NAMES,
                        (CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4)))


class BagExistsError(FileExistsError):
    """The output of a recording exists already; it is left as it is."""


@dataclass
class _Topic:
    name: str
    type_name: str
    qos: Sequence[OfferedQos]
    channel_id: int
    count: int = 0


class _Dumper(yaml.SafeDumper):
    """Indent sequences inside mappings as yaml-cpp does (rosbag2's emitter)."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        super().increase_indent(flow, False)

    def ignore_aliases(self, data: Any) -> bool:
        return True


@dataclass
class _Span:
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None
    count: int = 0

    def add(self, t_ns: int) -> None:
        self.start_ns = t_ns if self.start_ns is None else min(self.start_ns, t_ns)
        self.end_ns = t_ns if self.end_ns is None else max(self.end_ns, t_ns)
        self.count += 1

    def as_dict(self) -> Dict[str, Any]:
        return {'starting_time': {'nanoseconds_since_epoch': self.start_ns or 0},
                'duration': {'nanoseconds': (self.end_ns or 0) - (self.start_ns or 0)}}


@dataclass
class BagWriter:
    """
    A rosbag2 (MCAP) recording being written.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag directory to create (it must not exist; its parent is created).
    compression : str
        Chunk compression: ``'none'`` (rosbag2's default), ``'zstd'`` or ``'lz4'``.
    custom_data : mapping, optional
        ``custom_data`` of the metadata (``ros2 bag record --custom-data``).
    ros_distro : str
        ``ros_distro`` of the metadata.

    Raises
    ------
    BagExistsError
        If ``path`` exists.

    """

    path: Path
    compression: str = 'none'
    custom_data: Mapping[str, str] = field(default_factory=dict)
    ros_distro: str = 'jazzy'

    def __post_init__(self) -> None:
        """Create the directory and start the MCAP file."""
        self.path = Path(self.path)
        if self.path.exists() or self.path.is_symlink():
            raise BagExistsError(f'{self.path} exists; refusing to overwrite it')
        if self.compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {", ".join(COMPRESSIONS)}, got '
                             f'{self.compression!r}')
        self.path.mkdir(parents=True)
        self.file_name = f'{self.path.name}_0.mcap'
        self._stream = open(self.path / self.file_name, 'wb')
        from rotor_monitor import __version__ as ours  # noqa: I202 - after the path check
        from mcap import __version__ as theirs
        self._mcap = Writer(self._stream, chunk_size=CHUNK_SIZE,
                            compression=COMPRESSIONS[self.compression])
        self._mcap.start(profile='ros2', library=f'rotor_monitor {ours} (python mcap {theirs})')
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, _Topic] = {}
        self._span = _Span()
        self._closed = False
        from rclpy.serialization import serialize_message
        self._serialize = serialize_message

    def add_topic(self, name: str, type_name: str, qos: Sequence[OfferedQos] = (OfferedQos(),)
                  ) -> None:
        """
        Create a topic (its schema on first use of the type, and its channel).

        Parameters
        ----------
        name : str
            Fully qualified topic name, e.g. ``'/probes'``.
        type_name : str
            e.g. ``'sensor_msgs/msg/PointCloud2'``.
        qos : sequence of OfferedQos
            The QoS offered by each publisher of the topic.

        """
        if name in self._topics:
            return
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            schema_id = self._mcap.register_schema(
                type_name, SCHEMA_ENCODING, message_definition(type_name).encode())
            self._schemas[type_name] = schema_id
        channel_id = self._mcap.register_channel(
            name, MESSAGE_ENCODING, schema_id,
            metadata={'offered_qos_profiles': qos_profiles_yaml(qos),
                      'topic_type_hash': type_hash(type_name)})
        self._topics[name] = _Topic(name, type_name, tuple(qos), channel_id)

    def write(self, topic: str, msg: Any, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """
        Serialize a message to CDR and append it.

        Parameters
        ----------
        topic : str
            A topic created with :meth:`add_topic`.
        msg : ROS message
            The message (an rclpy message object of the topic's type).
        log_time_ns : int
            Receive time [ns].
        publish_time_ns : int, optional
            Send time [ns] (default: the receive time).

        """
        self.write_serialized(topic, self._serialize(msg), log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, log_time_ns: int,
                         publish_time_ns: Optional[int] = None) -> None:
        """Append a message already serialized to CDR (as a recorder receives it)."""
        t = self._topics[topic]
        log_time_ns = int(log_time_ns)
        self._mcap.add_message(t.channel_id, log_time=log_time_ns, data=data,
                               publish_time=log_time_ns if publish_time_ns is None
                               else int(publish_time_ns), sequence=0)
        t.count += 1
        self._span.add(log_time_ns)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._span.count

    def metadata(self) -> Dict[str, Any]:
        """Return the content of ``rosbag2_bagfile_information`` for the bag."""
        topics = [{'topic_metadata': {
            'name': t.name, 'type': t.type_name, 'serialization_format': MESSAGE_ENCODING,
            'offered_qos_profiles': [q.as_dict() for q in t.qos],
            'type_description_hash': type_hash(t.type_name)},
            'message_count': t.count} for t in self._topics.values()]
        span = self._span.as_dict()
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': span['duration'],
            'starting_time': span['starting_time'],
            'message_count': self._span.count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name, **span, 'message_count': self._span.count}],
            'custom_data': dict(self.custom_data),
            'ros_distro': self.ros_distro,
        }

    def close(self) -> None:
        """Finish the MCAP file (metadata record, summary, footer); write metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        meta = self.metadata()
        try:
            self._mcap.add_metadata('rosbag2', {'serialized_metadata': _dump(meta)})
            self._mcap.finish()
        finally:
            self._stream.close()
            (self.path / METADATA_FILE).write_text(
                _dump({'rosbag2_bagfile_information': meta}), encoding='utf-8')

    def __enter__(self) -> 'BagWriter':
        """Return the writer."""
        return self

    def __exit__(self, *exc: Any) -> None:
        """Close the bag, also after an exception: what was written stays readable."""
        self.close()


def _dump(obj: Any) -> str:
    return yaml.dump(obj, Dumper=_Dumper, sort_keys=False, default_flow_style=False,
                     allow_unicode=True)
