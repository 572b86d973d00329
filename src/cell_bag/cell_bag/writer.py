"""The bag writer: metadata.yaml and MCAP files as rosbag2 Jazzy writes them, with splits."""

from __future__ import annotations

import os
import shutil
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mcap.writer
import yaml
from mcap._chunk_builder import ChunkBuilder
from mcap.opcode import Opcode
from mcap.records import Message, MessageIndex
from mcap.writer import CompressionType, Writer
from zlib_ng import zlib_ng

from cell_bag.errors import BagError
from cell_bag.layout import DEFAULT_CHUNK_SIZE, LIBRARY, METADATA_FILE, METADATA_VERSION, ROOT_KEY, TopicInfo
from cell_bag.typesys import message_definition, type_hash


@dataclass
class _FileStats:
    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def add(self, time_ns: int) -> None:
        if self.start_ns is None or time_ns < self.start_ns:
            self.start_ns = time_ns
        if self.end_ns is None or time_ns > self.end_ns:
            self.end_ns = time_ns
        self.count += 1


# libyaml's emitter where PyYAML has it: the same YAML, ten times faster (the metadata is written
# three times per file, 13 ms of a 65 MB bag's 85 ms in bench/bag_bench.py with the Python one).
_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)


def _dump(data: Any) -> str:
    return yaml.dump(data, Dumper=_DUMPER, sort_keys=False)


# A Message record's opcode, length, channel id, sequence, log time and publish time.
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - 9  # what the record length counts before the data


class _ChunkBuilder(ChunkBuilder):
    """mcap's ChunkBuilder writing each Message record in one pack and one copy of its data.

    mcap's own writes a record in seven calls (a struct pack and a buffer write each) and seeks
    back to fill in its length; that was a third of the writer's time on the campaign's 16 kB
    blocks (bench/bag_bench.py). The bytes are the same (test_bag checks it against mcap's).
    """

    def add_message(self, message: Message) -> None:
        time_ns = message.log_time
        if self.num_messages == 0 or time_ns < self.message_start_time:
            self.message_start_time = time_ns
        self.message_end_time = max(self.message_end_time, time_ns)
        buffer = self.record_writer._buffer
        index = self.message_indices.get(message.channel_id)
        if index is None:
            index = self.message_indices[message.channel_id] = MessageIndex(channel_id=message.channel_id, records=[])
        index.records.append((time_ns, buffer.tell()))
        self.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(message.data), message.channel_id,
                                        message.sequence, time_ns, message.publish_time))
        buffer.write(message.data)


# mcap's Writer computes each chunk's CRC32 with the standard library's zlib, 4.9 GB/s here, a
# quarter of the writer's time on the campaign's blocks (bench/bag_bench.py: 989 MB/s with CRCs,
# 1280 without); zlib-ng's is the same CRC (test_bag checks the bytes) at 73 GB/s.
mcap.writer.zlib = zlib_ng


def _mcap_writer(stream: Any, *, fast: bool = True, **options: Any) -> Writer:
    """mcap's Writer, with the faster chunk builder unless ``fast`` is False."""
    writer = Writer(stream, **options)
    if fast:
        # Name-mangled: the Writer makes its ChunkBuilder itself and takes no other.
        writer._Writer__chunk_builder = _ChunkBuilder()  # type: ignore[attr-defined]
    return writer


# The longest split duration, in s: a log time's int64 nanoseconds (nan and inf are refused with it).
MAX_DURATION_S = (2**63 - 1) / 1e9


class BagWriter:
    """Writes one bag directory; refuses to overwrite an existing path.

    ``max_bagfile_size`` (bytes) and ``max_bagfile_duration_s`` split the bag into files, as
    rosbag2's options of the same names (0: no split). The files are ``<file_prefix>_<k>.mcap``,
    or the ``file_names`` given, in order (``recover`` keeps the originals' names).
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = 'none',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, max_bagfile_size: int = 0, max_bagfile_duration_s: float = 0.0,
                 custom_data: dict[str, str] | None = None, file_prefix: str | None = None,
                 file_names: Sequence[str] = (), chunk_crcs: bool = True) -> None:
        self.path = Path(path)
        self.file_prefix = file_prefix or self.path.name
        self.file_names = list(file_names)
        if compression not in ('none', 'zstd'):
            raise BagError(f'unknown compression {compression!r} (none or zstd)')
        if chunk_size <= 0 or max_bagfile_size < 0 or not 0 <= max_bagfile_duration_s <= MAX_DURATION_S:
            raise BagError(f'chunk_size must be > 0, max_bagfile_size >= 0 and max_bagfile_duration_s 0 to '
                           f'{MAX_DURATION_S:.0f}, got {chunk_size}, {max_bagfile_size}, {max_bagfile_duration_s}')
        if self.path.exists():
            raise BagError(f'{self.path} exists: a bag is never overwritten')
        try:
            self.path.mkdir(parents=True)
        except OSError as error:
            raise BagError(f'cannot create {self.path}: {error}') from error
        self.compression = compression
        self.chunk_size = chunk_size
        self.chunk_crcs = chunk_crcs  # each chunk's CRC32, as rosbag2's writer sets it (0: not computed)
        self.max_size = max_bagfile_size
        self.max_duration_ns = int(max_bagfile_duration_s * 1e9)
        self.custom_data = dict(custom_data or {})
        self.topics: dict[str, TopicInfo] = {}
        self.counts: dict[str, int] = {}
        self.files: list[_FileStats] = []
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._definitions: dict[str, str] = {}
        self._stream: Any = None
        self._writer: Writer | None = None
        self._closed = False
        self._open_file()

    # -- files

    def _open_file(self) -> None:
        index = len(self.files)
        name = self.file_names[index] if index < len(self.file_names) else f'{self.file_prefix}_{index}.mcap'
        self._stream = (self.path / name).open('wb')
        self._writer = _mcap_writer(self._stream, chunk_size=self.chunk_size, enable_crcs=self.chunk_crcs,
                                    compression=CompressionType.ZSTD if self.compression == 'zstd'
                                    else CompressionType.NONE)
        self._writer.start(profile='ros2', library=LIBRARY)
        self.files.append(_FileStats(name))
        self._schemas, self._channels = {}, {}
        for topic in self.topics.values():
            self._register(topic)
        self._write_metadata_record()

    def _close_file(self) -> None:
        assert self._writer is not None
        self._write_metadata_record()
        self._writer.finish()
        self._stream.close()
        self._writer = None

    def _register(self, topic: TopicInfo) -> None:
        assert self._writer is not None
        if topic.type not in self._schemas:
            if topic.type not in self._definitions:
                self._definitions[topic.type] = message_definition(topic.type)
            self._schemas[topic.type] = self._writer.register_schema(
                name=topic.type, encoding='ros2msg', data=self._definitions[topic.type].encode())
        self._channels[topic.name] = self._writer.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format, schema_id=self._schemas[topic.type],
            metadata={'offered_qos_profiles': _dump(topic.offered_qos_profiles),
                      'topic_type_hash': topic.type_description_hash})

    def _write_metadata_record(self) -> None:
        assert self._writer is not None
        self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(self.metadata())})

    # -- API

    def add_topic(self, topic: TopicInfo, definition: str | None = None) -> TopicInfo:
        """Register a topic. Its ``ros2msg`` definition and hash are looked up among the installed
        interfaces unless given (a recovered bag brings its own)."""
        if definition is not None:
            self._definitions.setdefault(topic.type, definition)
        if self._closed:
            raise BagError(f'{self.path} is closed')
        if topic.name in self.topics:
            if self.topics[topic.name].type != topic.type:
                raise BagError(f'topic {topic.name} is already in the bag with type {self.topics[topic.name].type}')
            return self.topics[topic.name]
        if not topic.type_description_hash and definition is None:
            topic = TopicInfo(topic.name, topic.type, topic.offered_qos_profiles, type_hash(topic.type),
                              topic.serialization_format)
        self._register(topic)  # fails with UnknownTypeError before the topic is kept
        self.topics[topic.name] = topic
        self.counts[topic.name] = 0
        return topic

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message of a registered topic."""
        if self._closed:
            raise BagError(f'{self.path} is closed')
        if topic not in self.topics:
            raise BagError(f'topic {topic} was not added to the bag')
        log_time_ns = int(log_time_ns)
        current = self.files[-1]
        if current.count and (
                (self.max_size and self._stream.tell() >= self.max_size)
                or (self.max_duration_ns and current.start_ns is not None
                    and log_time_ns - current.start_ns >= self.max_duration_ns)):
            self._close_file()
            self._open_file()
            current = self.files[-1]
        assert self._writer is not None
        self._writer.add_message(self._channels[topic], log_time=log_time_ns, data=bytes(data),
                                 publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns))
        current.add(log_time_ns)
        self.counts[topic] += 1

    def split(self) -> None:
        """Close the current file and go on in the next one (as a size or duration split does)."""
        if self._closed:
            raise BagError(f'{self.path} is closed')
        self._close_file()
        self._open_file()

    def metadata(self) -> dict[str, Any]:
        """The bag's metadata as rosbag2 writes it (without the root key)."""
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        start = min(starts) if starts else 0
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': (max(ends) - start) if ends else 0},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(self.counts.values()),
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': t.serialization_format,
                                    'offered_qos_profiles': t.offered_qos_profiles,
                                    'type_description_hash': t.type_description_hash},
                 'message_count': self.counts[t.name]} for t in self.topics.values()],
            'compression_format': '',  # zstd here is MCAP chunk compression, as rosbag2's storage preset
            'compression_mode': '',
            'relative_file_paths': [f.path for f in self.files],
            'files': [{'path': f.path, 'starting_time': {'nanoseconds_since_epoch': f.start_ns or 0},
                       'duration': {'nanoseconds': (f.end_ns - f.start_ns) if f.start_ns is not None
                                    and f.end_ns is not None else 0},
                       'message_count': f.count} for f in self.files],
            'custom_data': self.custom_data,
            'ros_distro': 'jazzy',
        }

    def close(self) -> None:
        """Finish the MCAP file and write metadata.yaml (atomically)."""
        if self._closed:
            return
        self._close_file()
        self._closed = True
        temporary = self.path / f'.{METADATA_FILE}.tmp'
        temporary.write_text(_dump({ROOT_KEY: self.metadata()}))
        os.replace(temporary, self.path / METADATA_FILE)

    def discard(self) -> None:
        """Stop writing and delete the bag directory (what a failed filter or recovery leaves of it).

        The directory is the writer's own: it refuses a path that exists.
        """
        if self._stream is not None:
            self._stream.close()
        self._closed = True
        shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


# ----- reading
