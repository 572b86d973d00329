"""Recovery of a bag whose recorder died: every message of every complete chunk, rewritten.

The data files are the bag's regular ``*.mcap`` files. Each is rebuilt under its own name, with
the compression of the originals' chunks (none, the writer's default, when they have no chunk or
use lz4, which the writer does not write), into ``.recovering/`` first. Only once that is complete
are the originals renamed ``<name>.orig`` (metadata.yaml too, if there is one) and the new files
moved in: nothing is deleted.

Refused, with the bag left as it was: a data file that is not MCAP (empty, text, random bytes:
no MCAP magic at its start), or no complete message in any data file (there is nothing to
rebuild a bag from). A recovery that fails midway removes ``.recovering/``, so it can run again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC

from cell_bag.errors import BagError
from cell_bag.layout import METADATA_FILE, TopicInfo
from cell_bag.reader import MCAP_ERRORS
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
    return sorted((file for file in bag.glob('*.mcap') if file.is_file()), key=index)  # not a directory x.mcap


def _first_chunk_compression(file: Path) -> str | None:
    """The compression of ``file``'s first chunk (None: it has none); BagError if it is not MCAP."""
    with file.open('rb') as stream:
        start = stream.read(len(MCAP0_MAGIC))
        if start != MCAP0_MAGIC:
            raise BagError(f'{file}: not an MCAP file ({"empty" if not start else "no MCAP magic at its start"}); '
                           'nothing recovered, nothing changed (move it out of the bag to recover the others)')
        stream.seek(0)
        try:
            for record in StreamReader(stream, emit_chunks=True, validate_crcs=False).records:
                if isinstance(record, Chunk):
                    return record.compression
        except MCAP_ERRORS:
            pass
    return None


def _compression(files: list[Path]) -> str:
    """The chunk compression to rebuild with, as BagWriter names it; BagError if a file is not MCAP."""
    found = [_first_chunk_compression(file) for file in files]  # every file's magic is checked
    return 'zstd' if next((c for c in found if c is not None), '') == 'zstd' else 'none'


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
                    except MCAP_ERRORS:  # a CRC mismatch, or zstd data that does not decompress
                        corrupt += 1
                else:
                    records.append(record)
                good_end = stream.tell()
            good_end = stream.tell()  # the closing magic after the footer
        except MCAP_ERRORS:  # the first incomplete record: the end of what is recovered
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
    # All schemas and channels first, the first of each winning (a chunk's, CRC-checked): a complete
    # file's summary section repeats them, naming the later chunks' messages if the first chunk is corrupt.
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    for record in records:
        if isinstance(record, Schema):
            schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            channels.setdefault(record.id, record)
    added: set[int] = set()
    custom: dict[str, str] = {}
    count = 0
    for record in records:
        if isinstance(record, Metadata) and record.name == 'rosbag2':
            metadata = _yaml_or(record.metadata.get('serialized_metadata', ''), {})
            custom = dict(metadata.get('custom_data') or {}) if isinstance(metadata, dict) else custom
        elif isinstance(record, Message) and record.channel_id in channels:
            channel = channels[record.channel_id]
            schema = schemas.get(channel.schema_id)
            if schema is None:
                continue
            if record.channel_id not in added:  # each file's channels: a topic of another type is refused
                qos = _yaml_or(channel.metadata.get('offered_qos_profiles', ''), [])
                # A summary record is not CRC-checked: one spoilt there must not stop the recovery.
                writer.add_topic(TopicInfo(channel.topic, schema.name, qos if isinstance(qos, list) else [],
                                           channel.metadata.get('topic_type_hash', ''), channel.message_encoding),
                                 definition=schema.data.decode(errors='replace'))
                added.add(record.channel_id)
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

    Every message of every complete chunk of every data file is rewritten into a new file of the
    same name and chunk compression, with the schemas and channels the file carries, and a
    metadata.yaml is written. The originals are renamed ``<name>.orig`` (never deleted). BagError,
    with the bag as it was, if a data file is not MCAP or no complete message is found.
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
    try:
        writer = BagWriter(work, compression=_compression(files), file_names=[file.name for file in files])
    except OSError as error:
        raise BagError(f'{bag}: cannot recover ({error}); nothing changed') from error
    report = Recovery()
    try:
        for index, file in enumerate(files):
            if index:
                writer.split()
            records, chunks, lost, corrupt = _salvage(file)
            try:
                count, custom = _rewrite(writer, records)
            except BagError as error:
                raise BagError(f'{file}: {error}; nothing changed') from error
            writer.custom_data.update(custom)
            report.files.append((file.name, count, chunks, lost, corrupt))
        if not report.messages:
            raise BagError(f'{bag}: no complete chunk or message in {", ".join(file.name for file in files)}: '
                           'nothing to recover, nothing changed')
        writer.close()
    except BaseException as error:
        writer.discard()  # the originals were only read: the bag is as it was, and recover can run again
        if isinstance(error, OSError):
            raise BagError(f'{bag}: recovery failed ({error}); nothing changed') from error
        raise
    metadata = bag / METADATA_FILE
    originals = [*files, metadata] if os.path.lexists(metadata) else files
    report.kept = [_set_aside(file).name for file in originals]  # metadata.yaml too: QoS, custom data
    for produced in sorted(work.iterdir()):
        os.replace(produced, bag / produced.name)
    work.rmdir()
    return report
