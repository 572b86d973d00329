"""The bag reader: metadata, messages in log-time order, decoding without rclpy; and filter."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from cell_bag.errors import BagError
from cell_bag.layout import METADATA_FILE, ROOT_KEY, BagMessage, TopicInfo
from cell_bag.typesys import get_message
from cell_bag.writer import BagWriter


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
                    reader = make_reader(stream, validate_crcs=True)  # a corrupt chunk is named, not played
                    for _, channel, message in reader.iter_messages(
                            topics=sorted(topics) if topics is not None else None, log_time_order=True):
                        yield BagMessage(channel.topic, bytes(message.data), message.log_time, message.publish_time)
            except (McapError, OSError, ValueError) as error:
                raise BagError(f'{file}: unreadable MCAP data ({type(error).__name__}: {error}); '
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
    with BagWriter(destination, compression=compression,
                   custom_data=reader.metadata.get('custom_data') or {}) as writer:
        for info in topics.values():
            writer.add_topic(info)
        for message in reader.messages(set(topics)):
            writer.write(message.topic, message.data, message.log_time_ns, message.publish_time_ns)
        return dict(writer.counts)
