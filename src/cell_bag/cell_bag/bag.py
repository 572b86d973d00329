"""rosbag2 bags with MCAP storage, written and read as rosbag2 Jazzy does (no graph needed).

A bag is a directory: ``metadata.yaml`` (version 9, root ``rosbag2_bagfile_information``) and
``<bag>_0.mcap``, ``<bag>_1.mcap``, ... after splits. Inside each MCAP file (through the ``mcap``
package, never hand-written records): profile ``ros2``; one ``ros2msg`` schema per type, its
``.msg`` text followed by every type it references (depth first, siblings sorted, each once, as
rosbag2's LocalMessageDefinitionSource) after a newline, a line of 80 ``=`` and ``MSG: pkg/Type``;
one channel per topic with ``message_encoding: cdr`` and metadata ``offered_qos_profiles`` (YAML)
and ``topic_type_hash`` (RIHS01); messages with ``log_time`` = the receive time and
``publish_time`` = the source time; a metadata record ``rosbag2`` holding the bag's metadata as
YAML, written at open, at every split and at close. Chunked (768 KiB, as rosbag2), uncompressed by
default, zstd as an option. The ``.msg`` texts and type hashes come from the files installed with
every interface package (``share/<pkg>/msg/<Type>.msg`` and ``.json``), found through the ament
index.

The command line (``cell bag ...``) is :mod:`cell_bag.cli`; recording and playback through a live
graph (:mod:`cell_bag.recorder`, :mod:`cell_bag.player`) build on this module.
"""

from __future__ import annotations

import importlib
import json
import os
import re
import struct
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from cell_common.errors import CellError

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROOT_KEY = 'rosbag2_bagfile_information'
DEFAULT_CHUNK_SIZE = 768 * 1024
SEPARATOR = '=' * 80
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
LIBRARY = 'cell_bag.bag (rosbag2 jazzy compatible)'


class BagError(CellError):
    """A bag that cannot be written or read; the message names the path and the reason."""


class UnknownTypeError(BagError):
    """A message type whose definition is not installed (the message names the type)."""


@dataclass(frozen=True)
class TopicInfo:
    """A topic as a bag keeps it."""

    name: str
    type: str  # pkg/msg/Type
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ''
    serialization_format: str = 'cdr'


@dataclass(frozen=True)
class BagMessage:
    topic: str
    data: bytes
    log_time_ns: int  # received
    publish_time_ns: int  # sent (source timestamp)


# ----- type definitions


def _split_type(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise UnknownTypeError(f'{type_name!r} is not a message type name (pkg/msg/Type)')
    return parts[0], parts[1], parts[2]


def _interface_file(type_name: str, suffix: str) -> Path:
    package, kind, name = _split_type(type_name)
    try:
        share = Path(get_package_share_directory(package))
    except (PackageNotFoundError, ValueError) as error:
        raise UnknownTypeError(f'unknown message type {type_name!r}: package {package!r} is not installed') from error
    path = share / kind / f'{name}{suffix}'
    if not path.is_file():
        raise UnknownTypeError(f'unknown message type {type_name!r}: no {path}')
    return path


def _action_part(type_name: str) -> tuple[str, str, str] | None:
    """(package, action, part) of one of an action's messages (``pkg/action/Fibonacci_Feedback``:
    part Goal, Result, Feedback, or FeedbackMessage, what an action's feedback topic carries)."""
    package, kind, name = _split_type(type_name)
    if kind != 'action':
        return None
    action, _, part = name.rpartition('_')
    if not action or part not in ('Goal', 'Result', 'Feedback', 'FeedbackMessage'):
        raise UnknownTypeError(f'{type_name!r} is not one of an action\'s messages (Goal, Result, Feedback, '
                               'FeedbackMessage)')
    return package, action, part


def _msg_text(type_name: str) -> str:
    """A message type's .msg text as installed. An action's messages have no .msg file: theirs is
    the section of the .action file, and a FeedbackMessage is the goal id and the feedback (as
    rosidl makes it)."""
    action = _action_part(type_name)
    if action is None:
        return _interface_file(type_name, '.msg').read_bytes().decode()
    package, name, part = action
    if part == 'FeedbackMessage':  # its Feedback dependency reads the .action file
        return f'unique_identifier_msgs/UUID goal_id\n{package}/action/{name}_Feedback feedback\n'
    text = _interface_file(f'{package}/action/{name}', '.action').read_bytes().decode()
    sections = re.split(r'^---[ \t]*\r?\n', text, flags=re.MULTILINE)
    if len(sections) != 3:
        raise UnknownTypeError(f'unknown message type {type_name!r}: its .action file has not 3 sections')
    return sections[('Goal', 'Result', 'Feedback').index(part)]


def type_hash(type_name: str) -> str:
    """The type's RIHS01 hash, from its installed type description (an action's messages: the action's)."""
    action = _action_part(type_name)
    described = type_name if action is None else f'{action[0]}/action/{action[1]}'
    description = json.loads(_interface_file(described, '.json').read_text())
    for entry in description.get('type_hashes', []):
        if entry.get('type_name') == '/'.join(_split_type(type_name)):
            return str(entry['hash_string'])
    raise UnknownTypeError(f'no type hash for {type_name!r} in its type description')


# A field's type in a .msg text ("foo_msgs/Bar" in "foo_msgs/Bar[] bar"), the expression rosbag2 uses.
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset({'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
                              'int32', 'uint32', 'int64', 'uint64', 'string'})


def _msg_dependencies(text: str, package: str) -> list[str]:
    """The types a .msg text's fields name, as written (a bare name is of the same package), sorted."""
    found = set()
    for match in _MSG_FIELD_TYPE.finditer(text):
        name = match.group(1)
        if name not in _PRIMITIVE_TYPES:
            found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of a type, as rosbag2 Jazzy writes it (its
    LocalMessageDefinitionSource): the type's .msg text, then each type it depends on, depth first,
    siblings sorted, each once, as a newline, a line of 80 ``=``, ``MSG: <name as written>`` and its
    .msg text. rosbag2 Jazzy finds no .msg for an action's feedback topic and writes an empty
    schema of encoding "unknown", which makes rosbags refuse the whole bag; we write the
    FeedbackMessage's definition from the .action file instead."""
    seen: set[str] = set()

    def text_with_dependencies(name: str) -> str:
        text = _msg_text(name)
        for dependency in _msg_dependencies(text, _split_type(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                text += f'\n{SEPARATOR}\nMSG: {dependency}\n' + text_with_dependencies(dependency)
        return text

    return text_with_dependencies(type_name)


# ----- QoS as rosbag2 writes it


def _duration(nanoseconds: int) -> dict[str, int]:
    """A QoS duration; 0 (RMW's "unspecified", which DDS offers as infinite) is written as infinite,
    as the offered QoS of a publisher's endpoint info says."""
    if nanoseconds >= 9223372036854775807 or nanoseconds <= 0:
        return dict(INFINITE_DURATION)
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def qos_to_dict(qos: Any) -> dict[str, Any]:
    """An rclpy QoSProfile as a version 9 ``offered_qos_profiles`` entry."""
    return {
        'history': qos.history.name.lower(), 'depth': int(qos.depth),
        'reliability': qos.reliability.name.lower(), 'durability': qos.durability.name.lower(),
        'deadline': _duration(qos.deadline.nanoseconds), 'lifespan': _duration(qos.lifespan.nanoseconds),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _duration(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


# ----- writing


@dataclass
class _FileStats:
    path: str
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0

    def add(self, time_ns: int) -> None:
        self.start_ns = time_ns if self.start_ns is None else min(self.start_ns, time_ns)
        self.end_ns = time_ns if self.end_ns is None else max(self.end_ns, time_ns)
        self.count += 1


class BagWriter:
    """Writes one bag directory; refuses to overwrite an existing path.

    ``max_bagfile_size`` (bytes) and ``max_bagfile_duration_s`` split the bag into files, as
    rosbag2's options of the same names (0: no split).
    """

    def __init__(self, path: str | os.PathLike[str], *, compression: str = 'none',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, max_bagfile_size: int = 0, max_bagfile_duration_s: float = 0.0,
                 custom_data: dict[str, str] | None = None, file_prefix: str | None = None) -> None:
        self.path = Path(path)
        self.file_prefix = file_prefix or self.path.name
        if compression not in ('none', 'zstd'):
            raise BagError(f'unknown compression {compression!r} (none or zstd)')
        if chunk_size <= 0 or max_bagfile_size < 0 or max_bagfile_duration_s < 0:
            raise BagError('chunk_size must be > 0, max_bagfile_size and max_bagfile_duration_s >= 0')
        if self.path.exists():
            raise BagError(f'{self.path} exists: a bag is never overwritten')
        try:
            self.path.mkdir(parents=True)
        except OSError as error:
            raise BagError(f'cannot create {self.path}: {error}') from error
        self.compression = compression
        self.chunk_size = chunk_size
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
        name = f'{self.file_prefix}_{len(self.files)}.mcap'
        self._stream = (self.path / name).open('wb')
        self._writer = Writer(self._stream, chunk_size=self.chunk_size,
                              compression=CompressionType.ZSTD if self.compression == 'zstd' else CompressionType.NONE)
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
            metadata={'offered_qos_profiles': yaml.safe_dump(topic.offered_qos_profiles, sort_keys=False),
                      'topic_type_hash': topic.type_description_hash})

    def _write_metadata_record(self) -> None:
        assert self._writer is not None
        self._writer.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(self.metadata(), sort_keys=False)})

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
        current = self.files[-1]
        if current.count and (
                (self.max_size and self._stream.tell() >= self.max_size)
                or (self.max_duration_ns and current.start_ns is not None
                    and log_time_ns - current.start_ns >= self.max_duration_ns)):
            self._close_file()
            self._open_file()
            current = self.files[-1]
        assert self._writer is not None
        self._writer.add_message(self._channels[topic], log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns))
        current.add(int(log_time_ns))
        self.counts[topic] += 1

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
        temporary.write_text(yaml.safe_dump({ROOT_KEY: self.metadata()}, sort_keys=False))
        os.replace(temporary, self.path / METADATA_FILE)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


# ----- reading


def get_message(type_name: str) -> Any:
    """The Python class of ``pkg/msg/Type`` (what rosidl_runtime_py.utilities.get_message does;
    that package is not among the wheels here), or of one of an action's messages such as
    ``pkg/action/Fibonacci_FeedbackMessage``, which rosidl keeps inside the action's class."""
    package, kind, name = type_name.split('/')
    module = importlib.import_module(f'{package}.{kind}')
    if kind == 'action' and not hasattr(module, name):
        action, _, part = name.rpartition('_')
        action_class = getattr(module, action)
        return getattr(action_class, part, None) or getattr(action_class.Impl, part)
    return getattr(module, name)


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A bag directory's metadata (without the root key); BagError if it is not a usable bag."""
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f'{bag}: not a bag (no such directory)' if not bag.exists() else f'{bag}: not a bag directory')
    file = bag / METADATA_FILE
    if not file.is_file():
        raise BagError(f'{bag}: not a bag, or an unfinished one (no {METADATA_FILE}; `cell bag recover` rebuilds it)')
    try:
        document = yaml.safe_load(file.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise BagError(f'{file}: unreadable ({error})') from error
    if not isinstance(document, dict) or not isinstance(document.get(ROOT_KEY), dict):
        raise BagError(f'{file}: not a rosbag2 metadata file (no {ROOT_KEY})')
    metadata = document[ROOT_KEY]
    if metadata.get('storage_identifier') != 'mcap':
        raise BagError(f'{file}: storage {metadata.get("storage_identifier")!r}, this reader reads mcap')
    if not isinstance(metadata.get('relative_file_paths'), list):
        raise BagError(f'{file}: no relative_file_paths')
    return metadata


class BagReader:
    """Reads a bag directory: its topics, and its messages in receive-time order."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self.metadata = read_metadata(self.path)
        self.files = [self.path / name for name in self.metadata['relative_file_paths']]
        for file in self.files:
            if not file.is_file():
                raise BagError(f'{self.path}: data file {file.name} is missing')
        self.topics = {entry['topic_metadata']['name']: TopicInfo(
            entry['topic_metadata']['name'], entry['topic_metadata']['type'],
            list(entry['topic_metadata'].get('offered_qos_profiles') or []),
            entry['topic_metadata'].get('type_description_hash', ''),
            entry['topic_metadata'].get('serialization_format', 'cdr'))
            for entry in self.metadata.get('topics_with_message_count', [])}

    def messages(self, topics: set[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``, if given), file after file, each file in log-time order."""
        for file in self.files:
            try:
                with file.open('rb') as stream:
                    reader = make_reader(stream)
                    for _, channel, message in reader.iter_messages(
                            topics=sorted(topics) if topics is not None else None, log_time_order=True):
                        yield BagMessage(channel.topic, bytes(message.data), message.log_time, message.publish_time)
            except (McapError, OSError, ValueError) as error:
                raise BagError(f'{file}: unreadable MCAP data ({type(error).__name__}: {error})') from error

    def decoded(self, topics: Iterable[str]) -> dict[str, list[Any]]:
        """The messages of ``topics`` deserialized (rclpy), per topic as ``messages`` orders them; a
        topic the bag lacks has none."""
        from rclpy.serialization import deserialize_message  # noqa: PLC0415 (reading needs no ROS)

        found: dict[str, list[Any]] = {name: [] for name in topics}
        types = {name: get_message(self.topics[name].type) for name in found if name in self.topics}
        for message in self.messages(set(types)):
            found[message.topic].append(deserialize_message(message.data, types[message.topic]))
        return found


def filter_bag(source: str | os.PathLike[str], destination: str | os.PathLike[str], *,
               keep: Callable[[str], bool], compression: str = 'none') -> dict[str, int]:
    """Copy the messages of the topics ``keep`` accepts into a new bag (what ``ros2 bag convert`` does
    with an output's topic selection); returns the messages written per topic."""
    reader = BagReader(source)
    topics = {name: info for name, info in reader.topics.items() if keep(name)}
    if not topics:
        raise BagError(f'{source}: no topic is selected')
    with BagWriter(destination, compression=compression,
                   custom_data=reader.metadata.get('custom_data') or {}) as writer:
        for info in topics.values():
            writer.add_topic(info)
        for message in reader.messages(set(topics)):
            writer.write(message.topic, message.data, message.log_time_ns, message.publish_time_ns)
        return dict(writer.counts)


# ----- recovery


@dataclass
class Recovery:
    """What ``recover`` rebuilt, per data file: messages kept, chunks, and bytes cut off."""

    files: list[tuple[str, int, int, int]] = field(default_factory=list)  # name, messages, chunks, lost bytes
    kept: list[str] = field(default_factory=list)  # the original files, renamed aside

    @property
    def messages(self) -> int:
        return sum(f[1] for f in self.files)

    def summary(self) -> str:
        lines = [f'{name}: {count} messages from {chunks} complete chunks'
                 + (f', {lost} bytes after the last complete record dropped' if lost else ', complete')
                 for name, count, chunks, lost in self.files]
        lines.append(f'recovered {self.messages} messages; the originals are kept as {", ".join(self.kept)}')
        return '\n'.join(lines)


def _data_files(bag: Path) -> list[Path]:
    def index(file: Path) -> tuple[int, str]:
        tail = file.stem.rsplit('_', 1)[-1]
        return (int(tail) if tail.isdigit() else 1 << 30, file.name)
    return sorted(bag.glob('*.mcap'), key=index)


def _salvage(file: Path) -> tuple[list[Any], int, int]:
    """The records of ``file`` up to the first incomplete or corrupt one: (records, chunks, lost bytes)."""
    records: list[Any] = []
    chunks = 0
    good_end = 0
    with file.open('rb') as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    records.extend(breakup_chunk(record, validate_crc=True))  # whole, or raises
                    chunks += 1
                else:
                    records.append(record)
                good_end = stream.tell()
            good_end = stream.tell()  # the closing magic after the footer
        except (EndOfFile, McapError, ValueError, struct.error):
            pass
    return records, chunks, max(0, file.stat().st_size - good_end)


def _yaml_or(text: str, default: Any) -> Any:
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return default
    return default if value is None else value


def _rewrite(writer: BagWriter, records: list[Any]) -> tuple[int, dict[str, str]]:
    """Write the messages of salvaged records; return their count and the bag's custom data."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    custom: dict[str, str] = {}
    count = 0
    for record in records:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Metadata) and record.name == 'rosbag2':
            metadata = _yaml_or(record.metadata.get('serialized_metadata', ''), {})
            custom = dict(metadata.get('custom_data') or {}) if isinstance(metadata, dict) else custom
        elif isinstance(record, Message) and record.channel_id in channels:
            channel = channels[record.channel_id]
            schema = schemas.get(channel.schema_id)
            if schema is None:
                continue
            if channel.topic not in writer.topics:
                writer.add_topic(TopicInfo(channel.topic, schema.name,
                                           list(_yaml_or(channel.metadata.get('offered_qos_profiles', ''), [])),
                                           channel.metadata.get('topic_type_hash', ''), channel.message_encoding),
                                 definition=schema.data.decode())
            writer.write(channel.topic, record.data, record.log_time, record.publish_time)
            count += 1
    return count, custom


def _set_aside(file: Path) -> Path:
    target = file.with_name(file.name + '.orig')
    suffix = 1
    while target.exists():  # an earlier recovery's original stays too
        target = file.with_name(f'{file.name}.orig{suffix}')
        suffix += 1
    os.replace(file, target)
    return target


def recover(path: str | os.PathLike[str]) -> Recovery:
    """Rebuild a bag whose recorder died (no metadata.yaml, a data file cut mid-chunk).

    Every message of every complete chunk of every data file is rewritten into new files of the
    same names, with the schemas and channels the files carry, and a metadata.yaml is written.
    The originals are renamed ``<name>.mcap.orig`` (never deleted).
    """
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f'{bag}: not a bag directory')
    files = _data_files(bag)
    if not files:
        raise BagError(f'{bag}: no .mcap data files to recover')
    work = bag / '.recovering'
    if work.exists():
        raise BagError(f'{work} exists: an earlier recovery was interrupted; look at it, then remove it')
    report = Recovery()
    writer = BagWriter(work, file_prefix=bag.name)
    for file in files:
        records, chunks, lost = _salvage(file)
        count, custom = _rewrite(writer, records)
        writer.custom_data.update(custom)
        report.files.append((file.name, count, chunks, lost))
    writer.close()
    report.kept = [_set_aside(file).name for file in files]
    for produced in sorted(work.iterdir()):
        os.replace(produced, bag / produced.name)
    work.rmdir()
    return report


# ----- info


def _human_size(size: int) -> str:
    value = float(size)
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if value < 1024 or unit == 'GiB':
            return f'{value:.1f} {unit}' if unit != 'B' else f'{size} B'
        value /= 1024
    raise AssertionError('unreachable')


def _stamp(ns: int) -> str:
    seconds, rest = divmod(ns, 1_000_000_000)
    text = time.strftime('%b %d %Y %H:%M:%S', time.localtime(seconds))
    return f'{text}.{rest:09d} ({seconds}.{rest:09d})'


def info_text(path: str | os.PathLike[str]) -> str:
    """What ``ros2 bag info`` prints for the bag."""
    metadata = read_metadata(path)
    bag = Path(path)
    size = sum((bag / f).stat().st_size for f in metadata['relative_file_paths'] if (bag / f).is_file())
    start = int(metadata['starting_time']['nanoseconds_since_epoch'])
    duration = int(metadata['duration']['nanoseconds'])
    topics = metadata.get('topics_with_message_count', [])
    width = max((len(t['topic_metadata']['name']) for t in topics), default=0)
    lines = [
        f'Files:             {(chr(10) + " " * 19).join(metadata["relative_file_paths"])}',
        f'Bag size:          {_human_size(size)}',
        'Storage id:        mcap',
        f'ROS Distro:        {metadata.get("ros_distro", "")}',
        f'Duration:          {duration // 1_000_000_000}.{duration % 1_000_000_000:09d}s',
        f'Start:             {_stamp(start)}',
        f'End:               {_stamp(start + duration)}',
        f'Messages:          {metadata["message_count"]}',
    ]
    for index, entry in enumerate(topics):
        topic = entry['topic_metadata']
        label = 'Topic information: ' if index == 0 else ' ' * 19
        lines.append(f'{label}Topic: {topic["name"]:<{width}} | Type: {topic["type"]} | '
                     f'Count: {entry["message_count"]} | Serialization Format: {topic["serialization_format"]}')
    if not topics:
        lines.append('Topic information: ')
    lines += ['Service:           0', 'Service information: ']
    return '\n'.join(lines)
