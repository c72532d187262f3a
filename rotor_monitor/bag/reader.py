"""
Stream decoded messages out of a rosbag2 (MCAP) recording, also a truncated one.

A bag is a rosbag2 directory (``metadata.yaml`` naming its ``.mcap`` files; without it,
the directory's ``.mcap`` files in name order) or a single ``.mcap`` file.  Messages are
read with the ``mcap`` library and decoded with ``mcap-ros2-support`` from the schemas
stored in the file, so no ROS installation is needed; decoded messages are plain objects
with the fields of the definition, which the probe-stream codec reads by field name as it
reads rclpy messages.

A complete file (footer and summary) is read through its chunk index in log-time order;
only the chunks that overlap in time are held at once.  A file without a valid footer (a
recorder that crashed or was killed) is read linearly up to its last complete message:
the complete records of a torn final chunk are recovered too (its compressed prefix is
decompressed as far as it goes), and a warning says where the file ends.  A message that
does not decode is yielded with its error instead of a value: it never stops a run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import io
from pathlib import Path
from typing import Any, BinaryIO, Dict, Iterator, List, Optional, Sequence, Tuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import InvalidMagic, McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import read_magic, StreamReader
from mcap_ros2.decoder import DecoderFactory
import yaml

from rotor_monitor.bag.writer import METADATA_FILE  # noqa: I100 - ament: third party

#: Bytes of a record's framing: opcode (1) and length (8), and of the magic.
_FRAME, _MAGIC = 9, 8
#: Largest torn end read back (a chunk is 768 KiB by default, 4 MiB for zstd_small).
_TAIL_LIMIT = 64 << 20


class BagError(ValueError):
    """A path that is not a readable bag; the message says why."""


@dataclass(frozen=True)
class BagMessage:
    """
    One message of a bag.

    Attributes
    ----------
    topic : str
        Channel topic.
    channel_id : int
        MCAP channel id (one per topic and recorder; several for several writers).
    log_time_ns, publish_time_ns : int
        Receive and send time [ns].
    value : object or None
        The decoded message, None if it did not decode.
    error : Exception or None
        Why it did not decode.
    size : int
        Serialized size [bytes].

    """

    topic: str
    channel_id: int
    log_time_ns: int
    publish_time_ns: int
    value: Any
    error: Optional[Exception]
    size: int


@dataclass
class BagInfo:
    """
    What a bag holds, from its metadata and its files.

    Attributes
    ----------
    path : pathlib.Path
        The bag (directory or file).
    files : list of pathlib.Path
        Its MCAP files, in order.
    metadata : dict
        ``rosbag2_bagfile_information`` (empty without metadata.yaml).
    start_ns, end_ns : int or None
        Log times of the first and last message, where known before reading.
    warnings : list of str
        Problems met while reading (truncated files); filled as the bag is read.

    """

    path: Path
    files: List[Path]
    metadata: Dict[str, Any] = field(default_factory=dict)
    start_ns: Optional[int] = None
    end_ns: Optional[int] = None
    warnings: List[str] = field(default_factory=list)


def qualified(topic: str) -> str:
    """Return a topic name with its leading slash (``probes`` -> ``/probes``)."""
    return topic if topic.startswith('/') else '/' + topic


def _check_magic(path: Path) -> None:
    try:
        with open(path, 'rb') as f:
            read_magic(ReadDataStream(f))
    except (McapError, OSError) as exc:
        raise BagError(f'{path}: not an MCAP file ({exc})') from None


def _sibling_custom_data(mcap: Path) -> Dict[str, Any]:
    """
    Return the ``custom_data`` of the bag an .mcap file given alone belongs to (or {}).

    A file of a rosbag2 directory opened on its own keeps what its metadata.yaml says of
    the recording (e.g. the sim's machine, checked against the detector's); the times
    and counts there are the whole bag's, not this file's, and are not taken.
    """
    meta_path = mcap.parent / METADATA_FILE
    try:
        info = (yaml.safe_load(meta_path.read_text(encoding='utf-8')) or {}
                )['rosbag2_bagfile_information']
        if mcap.name in list(info['relative_file_paths']) and info.get('custom_data'):
            return {'custom_data': dict(info['custom_data'])}
    except (OSError, yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError):
        pass
    return {}


def open_bag(path: 'str | Path') -> BagInfo:
    """
    Find the files of a bag.

    Raises
    ------
    BagError
        If the path does not exist, holds no MCAP file, or metadata.yaml is unreadable or
        names a file that is missing.

    """
    path = Path(path)
    if path.is_file():
        _check_magic(path)
        return BagInfo(path, [path], _sibling_custom_data(path))
    if not path.is_dir():
        raise BagError(f'{path}: no such bag (a rosbag2 directory or an .mcap file)')
    meta_path = path / METADATA_FILE
    metadata: Dict[str, Any] = {}
    if meta_path.is_file():
        try:
            metadata = (yaml.safe_load(meta_path.read_text(encoding='utf-8')) or {}
                        )['rosbag2_bagfile_information']
            names = list(metadata['relative_file_paths'])
        except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as exc:
            raise BagError(f'{meta_path}: not a rosbag2 metadata file ({exc})') from None
        if metadata.get('storage_identifier', 'mcap') != 'mcap':
            raise BagError(f'{path}: storage {metadata.get("storage_identifier")!r} is not '
                           'mcap (convert it with `ros2 bag convert`)')
        files = [path / n for n in names]
        missing = [str(f) for f in files if not f.is_file()]
        if missing:
            raise BagError(f'{path}: metadata.yaml names missing file(s) {", ".join(missing)}')
    else:
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise BagError(f'{path}: neither metadata.yaml nor an .mcap file')
    for f in files:
        _check_magic(f)
    info = BagInfo(path, files, metadata)
    try:
        info.start_ns = int(metadata['starting_time']['nanoseconds_since_epoch'])
        info.end_ns = info.start_ns + int(metadata['duration']['nanoseconds'])
    except (KeyError, TypeError, ValueError):
        pass
    return info


def _complete_records(buf: bytes) -> Iterator[Any]:
    """Yield the complete records at the start of ``buf``; stop at a torn one."""
    # Only the framing is read here, to see where the torn record starts; mcap parses.
    pos = 0
    while pos + _FRAME <= len(buf):
        end = pos + _FRAME + int.from_bytes(buf[pos + 1:pos + _FRAME], 'little')
        if end > len(buf):
            return
        yield next(StreamReader(io.BytesIO(buf[pos:end]), skip_magic=True).records)
        pos = end


def _decompress_prefix(compression: str, data: bytes) -> bytes:
    """Decompress as much of a torn chunk's data as there is."""
    if compression == '':
        return data
    try:
        if compression == 'zstd':
            import zstandard
            return zstandard.ZstdDecompressor().decompressobj().decompress(data)
        if compression == 'lz4':
            import lz4.frame
            return lz4.frame.LZ4FrameDecompressor().decompress(data)
    except Exception:  # noqa: B902 - a corrupt prefix: nothing more to recover
        return b''
    return b''


def _torn_tail(tail: bytes) -> Tuple[List[Any], str]:
    """Return the records recoverable after the last complete top-level record."""
    if not tail:
        return [], 'the end of a complete record'
    if len(tail) < _FRAME:
        return [], f'{len(tail)} byte(s) of a torn record'
    if tail[0] != Opcode.CHUNK:
        return [], f'a torn record (opcode {tail[0]:#x}, {len(tail)} bytes)'
    chunk = Chunk.read(ReadDataStream(io.BytesIO(tail[_FRAME:])))  # data: what is there
    records = list(_complete_records(_decompress_prefix(chunk.compression, chunk.data)))
    return records, (f'a torn chunk of {len(tail)} bytes ({chunk.compression or "no"} '
                     f'compression), of which {sum(isinstance(r, Message) for r in records)} '
                     'complete message(s) were recovered')


def _linear_records(stream: BinaryIO, name: str, warnings: List[str]) -> Iterator[Any]:
    """Yield the records of a file in file order, recovering what a torn end allows."""
    good_end = _MAGIC
    try:
        for record in StreamReader(stream).records:
            yield record
            good_end = stream.tell()  # the reader has consumed the whole record
    except (McapError, EOFError, ValueError) as exc:
        stream.seek(good_end)
        tail = stream.read(_TAIL_LIMIT + 1)
        if len(tail) > _TAIL_LIMIT:  # not a torn end: a corrupt record inside the file
            warnings.append(f'{name}: unreadable record at byte {good_end} '
                            f'({type(exc).__name__}: {exc}); the rest of the file is skipped')
            return
        records, what = _torn_tail(tail)
        yield from records
        warnings.append(f'{name}: no footer (truncated, as after a crash): the file ends in '
                        f'{what} at byte {good_end}; read up to its last complete message '
                        f'({type(exc).__name__})')


class MessageStream:
    """
    Iterate over the messages of selected topics of a bag.

    Parameters
    ----------
    info : BagInfo
        The bag (:func:`open_bag`).
    topics : sequence of str
        Topic names; ``name`` and ``/name`` are the same topic (as for a node in the root
        namespace).

    """

    def __init__(self, info: BagInfo, topics: Sequence[str]) -> None:
        """Select the topics."""
        self.info = info
        self.topics = {qualified(t) for t in topics}
        self.channels: Dict[int, Channel] = {}  #: channels seen (per file, last file)
        self.topic_channels: Dict[str, set] = {}  #: topic -> channel ids seen
        self._factory = DecoderFactory()

    def __iter__(self) -> Iterator[BagMessage]:
        """Yield the messages of the selected topics, file after file."""
        for path in self.info.files:
            self._factory = DecoderFactory()  # schema ids are per file
            with open(path, 'rb') as stream:
                yield from self._file(stream, path.name)

    def _file(self, stream: BinaryIO, name: str) -> Iterator[BagMessage]:
        try:
            reader = SeekingReader(stream)
        except InvalidMagic as exc:
            raise BagError(f'{name}: not an MCAP file ({exc})') from None
        try:
            summary = reader.get_summary()
        except Exception:  # noqa: B902 - a torn footer raises many kinds: read linearly
            summary = None
        if summary is not None and summary.chunk_indexes:
            for channel in summary.channels.values():
                self._channel(channel)
            topics = sorted({c.topic for c in summary.channels.values()
                             if qualified(c.topic) in self.topics})
            for schema, channel, msg in reader.iter_messages(topics=topics):
                yield self._message(schema, channel, msg)
            return
        stream.seek(0)
        schemas: Dict[int, Schema] = {}
        for record in _linear_records(stream, name, self.info.warnings):
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                self._channel(record)
            elif isinstance(record, Message):
                channel = self.channels.get(record.channel_id)
                if channel is None or qualified(channel.topic) not in self.topics:
                    continue
                yield self._message(schemas.get(channel.schema_id), channel, record)

    def _channel(self, channel: Channel) -> None:
        self.channels[channel.id] = channel
        if qualified(channel.topic) in self.topics:
            self.topic_channels.setdefault(qualified(channel.topic), set()).add(channel.id)

    def _message(self, schema: Optional[Schema], channel: Channel, msg: Message) -> BagMessage:
        value, error = None, None
        try:
            decoder = self._factory.decoder_for(channel.message_encoding, schema)
            if decoder is None:
                raise McapError(f'no decoder for encoding {channel.message_encoding!r} and '
                                f'schema {getattr(schema, "name", None)!r}')
            value = decoder(msg.data)
        except Exception as exc:  # noqa: B902 - a broken message is reported, not fatal
            error = exc
        return BagMessage(qualified(channel.topic), channel.id, msg.log_time,
                          msg.publish_time, value, error, len(msg.data))
