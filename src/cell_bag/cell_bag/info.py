"""What ``ros2 bag info`` prints for a bag."""

from __future__ import annotations

import os
import time
from pathlib import Path

from cell_bag.errors import BagError
from cell_bag.reader import read_metadata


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
    missing = [f for f in metadata['relative_file_paths'] if not (bag / f).is_file()]
    if missing:
        raise BagError(f'{bag}: data file(s) {", ".join(missing)} missing (`cell bag recover` rebuilds the '
                       'metadata from the files present)')
    size = sum((bag / f).stat().st_size for f in metadata['relative_file_paths'])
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
        serialization = topic.get('serialization_format', 'cdr')  # optional, as the reader takes it
        lines.append(f'{label}Topic: {topic["name"]:<{width}} | Type: {topic["type"]} | '
                     f'Count: {entry["message_count"]} | Serialization Format: {serialization}')
    if not topics:
        lines.append('Topic information: ')
    lines += ['Service:           0', 'Service information: ']
    return '\n'.join(lines)
