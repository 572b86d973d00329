"""The bag reader: metadata, messages in log-time order, decoding without rclpy; and filter.

Bad input is a BagError naming the file: metadata.yaml without a key that info or play needs, and
data that is not MCAP (too short, cut, corrupt). A filter that fails leaves no output bag.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader

from cell_bag.errors import BagError
from cell_bag.layout import METADATA_FILE, ROOT_KEY, BagMessage, TopicInfo
from cell_bag.typesys import get_message
from cell_bag.writer import BagWriter

# What mcap raises on bytes that are not valid MCAP: its own errors, and those of unpacking a cut
# record (struct.error: a file under 8 bytes), reading a corrupt length (MemoryError: one read of
# that many bytes, refused before anything is held) or decompressing a corrupt zstd chunk.
MCAP_ERRORS = (McapError, ValueError, EOFError, OverflowError, MemoryError, struct.error, zstandard.ZstdError)
# What info and play read of metadata.yaml (the topics' entries are checked too).
REQUIRED_INTEGERS = ('starting_time.nanoseconds_since_epoch', 'duration.nanoseconds', 'message_count')


def _get(document: Any, path: str) -> Any:
    """The value at a dotted path of nested mappings (None where a key is missing)."""
    for key in path.split('.'):
        document = document.get(key) if isinstance(document, dict) else None
    return document


def _problems(metadata: dict[str, Any]) -> list[str]:
    """What the metadata lacks of what rosbag2 always writes and this package reads."""
    problems = []
    for path in REQUIRED_INTEGERS:
        value = _get(metadata, path)
        if value is None:
            problems.append(f'no {path}')
        elif not isinstance(value, int) or isinstance(value, bool):
            problems.append(f'{path} is not an integer')
    topics = metadata.get('topics_with_message_count')
    if not isinstance(topics, list):
        return [*problems, 'no topics_with_message_count list']
    for index, entry in enumerate(topics):
        problems += [f'no topics_with_message_count[{index}].{path}' for path in
                     ('topic_metadata.name', 'topic_metadata.type', 'message_count') if _get(entry, path) is None]
    return problems


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A bag directory's metadata (without the root key); BagError if it is not a usable bag."""
    bag = Path(path)
    if not bag.is_dir():
        raise BagError(f'{bag}: not a bag (no such directory)' if not bag.exists() else f'{bag}: not a bag directory')
    file = bag / METADATA_FILE
    if not file.is_file():
        raise BagError(f'{bag}: not a bag, or an unfinished one (no {METADATA_FILE}; `cell bag recover` rebuilds it)')
    try:
        document = yaml.safe_load(file.read_text(encoding='utf-8'))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:  # not UTF-8: random bytes, a spoilt copy
        raise BagError(f'{file}: unreadable ({error})') from error
    if not isinstance(document, dict) or not isinstance(document.get(ROOT_KEY), dict):
        raise BagError(f'{file}: not a rosbag2 metadata file (no {ROOT_KEY})')
    metadata = document[ROOT_KEY]
    if metadata.get('storage_identifier') != 'mcap':
        raise BagError(f'{file}: storage {metadata.get("storage_identifier")!r}, this reader reads mcap')
    files = metadata.get('relative_file_paths')
    if not isinstance(files, list) or not all(isinstance(name, str) for name in files):
        raise BagError(f'{file}: no relative_file_paths (a list of file names)')
    if problems := _problems(metadata):
        raise BagError(f'{file}: {"; ".join(problems)} (`cell bag recover` rebuilds metadata.yaml from the data '
                       'files, keeping this one as metadata.yaml.orig)')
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
            for entry in self.metadata['topics_with_message_count']}

    def messages(self, topics: set[str] | None = None) -> Iterator[BagMessage]:
        """Every message (of ``topics``, if given), file after file, each file in log-time order."""
        for file in self.files:
            try:
                with file.open('rb') as stream:
                    reader = make_reader(stream, validate_crcs=True)  # a corrupt chunk is named, not played
                    for _, channel, message in reader.iter_messages(
                            topics=sorted(topics) if topics is not None else None, log_time_order=True):
                        yield BagMessage(channel.topic, bytes(message.data), message.log_time, message.publish_time)
            except (OSError, *MCAP_ERRORS) as error:
                kind = 'struct.error' if isinstance(error, struct.error) else type(error).__name__
                raise BagError(f'{file}: unreadable MCAP data ({kind}: {error}); '
                               '`cell bag recover` keeps every intact chunk') from error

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
    writer = BagWriter(destination, compression=compression, custom_data=reader.metadata.get('custom_data') or {})
    try:
        for info in topics.values():
            writer.add_topic(info)
        for message in reader.messages(set(topics)):
            writer.write(message.topic, message.data, message.log_time_ns, message.publish_time_ns)
        writer.close()
    except BaseException:
        writer.discard()  # a half-copied bag that looked whole blocked the retry (never overwritten)
        raise
    return dict(writer.counts)
