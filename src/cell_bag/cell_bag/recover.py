"""Recovery of a bag whose recorder died: every message of every complete chunk, rewritten."""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from cell_bag.errors import BagError
from cell_bag.layout import TopicInfo
from cell_bag.writer import BagWriter


@dataclass
class Recovery:
    """What ``recover`` rebuilt, per data file: messages kept, chunks, and bytes cut off."""

    # name, messages, chunks kept, bytes lost at the end, corrupt chunks dropped
    files: list[tuple[str, int, int, int, int]] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)  # the original files, renamed aside

    @property
    def messages(self) -> int:
        return sum(f[1] for f in self.files)

    def summary(self) -> str:
        lines = [f'{name}: {count} messages from {chunks} complete chunks'
                 + (f', {corrupt} corrupt chunk(s) (CRC mismatch) dropped' if corrupt else '')
                 + (f', {lost} bytes after the last complete record dropped' if lost else ', complete')
                 for name, count, chunks, lost, corrupt in self.files]
        lines.append(f'recovered {self.messages} messages; the originals are kept as {", ".join(self.kept)}')
        return '\n'.join(lines)


def _data_files(bag: Path) -> list[Path]:
    def index(file: Path) -> tuple[int, str]:
        tail = file.stem.rsplit('_', 1)[-1]
        return (int(tail) if tail.isdigit() else 1 << 30, file.name)
    return sorted(bag.glob('*.mcap'), key=index)


def _salvage(file: Path) -> tuple[list[Any], int, int, int]:
    """The records of ``file`` up to the first incomplete one, without the chunks whose content fails
    its CRC: (records, chunks, lost bytes, corrupt chunks)."""
    records: list[Any] = []
    chunks = corrupt = 0
    good_end = 0
    with file.open('rb') as stream:
        # Chunks are checked one by one below: a corrupt one is dropped and the next record read,
        # since its length prefix still frames it (the data section's own CRC would fail at the end).
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    try:
                        records.extend(breakup_chunk(record, validate_crc=True))  # whole, or raises
                        chunks += 1
                    except (McapError, ValueError, struct.error):
                        corrupt += 1
                else:
                    records.append(record)
                good_end = stream.tell()
            good_end = stream.tell()  # the closing magic after the footer
        except (EndOfFile, McapError, ValueError, struct.error):
            pass
    return records, chunks, max(0, file.stat().st_size - good_end), corrupt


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
        records, chunks, lost, corrupt = _salvage(file)
        count, custom = _rewrite(writer, records)
        writer.custom_data.update(custom)
        report.files.append((file.name, count, chunks, lost, corrupt))
    writer.close()
    report.kept = [_set_aside(file).name for file in files]
    for produced in sorted(work.iterdir()):
        os.replace(produced, bag / produced.name)
    work.rmdir()
    return report
