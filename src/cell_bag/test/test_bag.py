"""The bag library: round trips, the format as rosbag2 writes it, two independent decoders,
splitting, compression and the errors."""

from __future__ import annotations

import io
import math
import re
import zlib
from pathlib import Path
from typing import Any

import mcap.writer
import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory
from cell_msgs.msg import CutFeatures, SensorBlock
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from std_msgs.msg import Int32, String

import cell_bag.recover
from cell_bag.cli import main
from cell_bag.errors import BagError, UnknownTypeError
from cell_bag.layout import SEPARATOR, TopicInfo
from cell_bag.qos import qos_to_dict
from cell_bag.reader import BagReader, read_metadata
from cell_bag.recover import recover
from cell_bag.typesys import message_definition, type_hash
from cell_bag.writer import BagWriter, _mcap_writer

T0 = 1_765_000_000_000_000_000


def features(i: int) -> CutFeatures:
    message = CutFeatures(record_id=f'p1_h{i}_c1', panel=1, hole=i, cut=1, names=['mean', 'rms'],
                          values=[0.5 + i, 1.5 * i])
    message.header.stamp.sec = 100 + i
    return message


def block(i: int) -> SensorBlock:
    return SensorBlock(channel='accel_z', unit='g', rate=25600.0, first_sample_index=i * 256,
                       data=np.sin(np.arange(256) * 0.1 + i).astype(np.float32).tolist())


def write_sample(path: Path, count: int = 20, **options: object) -> list[tuple[str, bytes, int]]:
    """A bag of two topics and ``count`` messages of each; returns what was written."""
    written = []
    with BagWriter(path, **options) as bag:  # type: ignore[arg-type]
        bag.add_topic(TopicInfo('/cell/feature_extractor/features', 'cell_msgs/msg/CutFeatures',
                                [qos_to_dict(qos_profile_sensor_data)]))
        bag.add_topic(TopicInfo('/cell/daq/accel_z', 'cell_msgs/msg/SensorBlock',
                                [qos_to_dict(qos_profile_sensor_data)]))
        for i in range(count):
            for topic, message in (('/cell/feature_extractor/features', features(i)), ('/cell/daq/accel_z', block(i))):
                data = serialize_message(message)
                time_ns = T0 + i * 10_000_000 + len(written)
                bag.write(topic, data, time_ns, time_ns - 1000)
                written.append((topic, data, time_ns))
    return written


def test_a_written_bag_reads_back_the_same_bytes_counts_and_order(tmp_path: Path) -> None:
    written = write_sample(tmp_path / 'bag')
    reader = BagReader(tmp_path / 'bag')
    read = [(m.topic, m.data, m.log_time_ns) for m in reader.messages()]
    assert read == written
    assert all(m.publish_time_ns == m.log_time_ns - 1000 for m in reader.messages())
    assert [m.topic for m in reader.messages({'/cell/daq/accel_z'})] == ['/cell/daq/accel_z'] * 20
    metadata = reader.metadata
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap' and metadata['ros_distro'] == 'jazzy'
    assert metadata['message_count'] == 40 and metadata['relative_file_paths'] == ['bag_0.mcap']
    assert metadata['starting_time']['nanoseconds_since_epoch'] == written[0][2]
    assert metadata['duration']['nanoseconds'] == written[-1][2] - written[0][2]
    topic = reader.topics['/cell/feature_extractor/features']
    assert topic.type == 'cell_msgs/msg/CutFeatures' and topic.type_description_hash.startswith('RIHS01_')
    assert topic.offered_qos_profiles[0]['reliability'] == 'best_effort'
    assert topic.offered_qos_profiles[0]['deadline'] == {'sec': 9223372036, 'nsec': 854775807}


def test_the_mcap_file_holds_what_rosbag2_writes(tmp_path: Path) -> None:
    write_sample(tmp_path / 'bag', count=3)
    with (tmp_path / 'bag' / 'bag_0.mcap').open('rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        metadata = list(reader.iter_metadata())
    assert header.profile == 'ros2'
    assert summary is not None and summary.statistics is not None and summary.statistics.message_count == 6
    assert summary.chunk_indexes  # chunked
    schema = next(s for s in summary.schemas.values() if s.name == 'cell_msgs/msg/CutFeatures')
    assert schema.encoding == 'ros2msg'
    text = schema.data.decode()
    assert text == message_definition('cell_msgs/msg/CutFeatures')
    assert text.startswith(share_text('cell_msgs/msg/CutFeatures.msg'))
    channel = next(c for c in summary.channels.values() if c.topic == '/cell/daq/accel_z')
    assert channel.message_encoding == 'cdr'
    assert channel.metadata['topic_type_hash'] == type_hash('cell_msgs/msg/SensorBlock')
    assert yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]['history'] == 'keep_last'
    assert [m.name for m in metadata] == ['rosbag2', 'rosbag2']  # at open and at close
    final = yaml.safe_load(metadata[-1].metadata['serialized_metadata'])
    assert final['message_count'] == 6 and final == read_metadata(tmp_path / 'bag')


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_the_fast_chunk_builder_writes_what_mcaps_own_writes(compression: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """BagWriter's Message records (one pack, one copy) and zlib-ng's CRCs are mcap's own with the
    standard zlib, byte for byte, chunk splits, CRCs and message indexes included; a change of the
    pinned mcap that broke this fails here."""
    payloads = [serialize_message(block(i)) for i in range(300)] + [b'', b'x' * 70_000]

    def write(fast: bool) -> bytes:
        stream = io.BytesIO()
        writer = _mcap_writer(stream, fast=fast, chunk_size=16_384,
                              compression=CompressionType.ZSTD if compression == 'zstd' else CompressionType.NONE)
        writer.start(profile='ros2', library='test')
        schema = writer.register_schema(name='cell_msgs/msg/SensorBlock', encoding='ros2msg', data=b'')
        channels = [writer.register_channel(topic=f'/t{k}', message_encoding='cdr', schema_id=schema)
                    for k in range(2)]
        for i, data in enumerate(payloads):  # times out of order now and then, as two topics' are
            writer.add_message(channels[i % 2], log_time=T0 + i * 1000 - (i % 7) * 3000, data=data,
                               publish_time=T0 + i, sequence=i)
        writer.finish()
        return stream.getvalue()

    fast = write(fast=True)
    monkeypatch.setattr(mcap.writer, 'zlib', zlib)
    assert fast == write(fast=False)


def test_every_message_decodes_with_rosbags_and_with_mcap_ros2(tmp_path: Path) -> None:
    write_sample(tmp_path / 'bag', count=5)
    with AnyReader([tmp_path / 'bag']) as reader:  # types from the bag's own schemas
        decoded = [(connection.topic, reader.deserialize(raw, connection.msgtype))
                   for connection, _, raw in reader.messages()]
    assert len(decoded) == 10
    features_read = [m for topic, m in decoded if topic.endswith('features')]
    assert [m.record_id for m in features_read] == [f'p1_h{i}_c1' for i in range(5)]
    assert list(features_read[3].values) == [3.5, 4.5] and features_read[3].header.stamp.sec == 103
    with (tmp_path / 'bag' / 'bag_0.mcap').open('rb') as stream:
        reader2 = make_reader(stream, decoder_factories=[DecoderFactory()])
        blocks = [m for _, channel, _, m in reader2.iter_decoded_messages() if channel.topic.endswith('accel_z')]
    assert len(blocks) == 5 and blocks[2].first_sample_index == 512
    np.testing.assert_allclose(blocks[2].data, np.sin(np.arange(256) * 0.1 + 2).astype(np.float32))


def test_splitting_by_size_and_duration_and_zstd(tmp_path: Path) -> None:
    written = write_sample(tmp_path / 'sized', count=60, max_bagfile_size=8_000, chunk_size=2_000,
                           compression='zstd')
    reader = BagReader(tmp_path / 'sized')
    assert len(reader.files) > 2 and reader.metadata['relative_file_paths'][1] == 'sized_1.mcap'
    assert [(m.topic, m.data, m.log_time_ns) for m in reader.messages()] == written
    assert sum(f['message_count'] for f in reader.metadata['files']) == 120
    with AnyReader([tmp_path / 'sized']) as any_reader:
        assert sum(1 for _ in any_reader.messages()) == 120
    timed = write_sample(tmp_path / 'timed', count=30, max_bagfile_duration_s=0.1)  # a message every 10 ms
    reader = BagReader(tmp_path / 'timed')
    assert len(reader.files) == 3
    assert [(m.topic, m.data, m.log_time_ns) for m in reader.messages()] == timed


def share_text(relative: str) -> str:
    """An installed interface file's text, byte for byte ('pkg/msg/Type.msg')."""
    package, rest = relative.split('/', 1)
    return (Path(get_package_share_directory(package)) / rest).read_bytes().decode()


def test_message_definitions_of_plain_and_nested_types() -> None:
    assert message_definition('std_msgs/msg/String') == share_text('std_msgs/msg/String.msg')
    assert message_definition('std_msgs/String') == message_definition('std_msgs/msg/String')
    # As rosbag2's LocalMessageDefinitionSource: each file's text as it is, then per dependency a
    # newline, 80 '=', "MSG: " and the name as the field wrote it; depth first.
    assert message_definition('sensor_msgs/msg/Image') == (
        share_text('sensor_msgs/msg/Image.msg') + f'\n{SEPARATOR}\nMSG: std_msgs/Header\n'
        + share_text('std_msgs/msg/Header.msg') + f'\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n'
        + share_text('builtin_interfaces/msg/Time.msg'))
    # Siblings sorted, each dependency's own dependencies right after it, every type once.
    names = [line[5:] for line in message_definition('geometry_msgs/msg/PoseStamped').split('\n')
             if line.startswith('MSG: ')]
    assert names == ['geometry_msgs/Pose', 'geometry_msgs/Point', 'geometry_msgs/Quaternion', 'std_msgs/Header',
                     'builtin_interfaces/Time']


def test_an_actions_messages_are_defined_from_its_action_file() -> None:
    goal, result, feedback = share_text('cell_msgs/action/Inspect.action').split('---\n')
    assert message_definition('cell_msgs/action/Inspect_Goal') == goal
    assert message_definition('cell_msgs/action/Inspect_Feedback') == feedback
    assert message_definition('cell_msgs/action/Inspect_Result').startswith(result)  # then its measurement's types
    text = message_definition('cell_msgs/action/Inspect_FeedbackMessage')  # what a feedback topic carries
    assert text.startswith('unique_identifier_msgs/UUID goal_id\ncell_msgs/action/Inspect_Feedback feedback\n')
    assert f'{SEPARATOR}\nMSG: cell_msgs/action/Inspect_Feedback\n{feedback}' in text
    assert f'{SEPARATOR}\nMSG: unique_identifier_msgs/UUID\n' in text
    assert type_hash('cell_msgs/action/Inspect_FeedbackMessage').startswith('RIHS01_')
    assert type_hash('cell_msgs/action/Inspect_FeedbackMessage') != type_hash('cell_msgs/action/Inspect_Feedback')
    with pytest.raises(UnknownTypeError, match='not one of an action'):
        message_definition('cell_msgs/action/Inspect_SendGoal')
    assert serialize_message(String(data='x'))  # the type is importable, so its files are installed


def test_errors_name_what_is_wrong(tmp_path: Path) -> None:
    write_sample(tmp_path / 'bag', count=1)
    with pytest.raises(BagError, match='never overwritten'):
        BagWriter(tmp_path / 'bag')
    with pytest.raises(UnknownTypeError, match="'no_pkg/msg/Thing'"), BagWriter(tmp_path / 'other') as bag:
        bag.add_topic(TopicInfo('/x', 'no_pkg/msg/Thing'))
    with pytest.raises(UnknownTypeError, match="'std_msgs/msg/NoSuchType'"):
        type_hash('std_msgs/msg/NoSuchType')
    with pytest.raises(BagError, match='compression'):
        BagWriter(tmp_path / 'c', compression='lz5')
    with BagWriter(tmp_path / 'unregistered') as bag, pytest.raises(BagError, match='was not added'):
        bag.write('/nope', b'', 0)
    with pytest.raises(BagError, match='no such directory'):
        BagReader(tmp_path / 'missing')
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match=r'no metadata\.yaml'):
        BagReader(tmp_path / 'empty')
    (tmp_path / 'bag' / 'metadata.yaml').write_text('{{{ not yaml')
    with pytest.raises(BagError, match='unreadable'):
        BagReader(tmp_path / 'bag')
    (tmp_path / 'bag' / 'metadata.yaml').write_text('something: else\n')
    with pytest.raises(BagError, match='not a rosbag2 metadata file'):
        BagReader(tmp_path / 'bag')
    write_sample(tmp_path / 'cut', count=5)
    data = tmp_path / 'cut' / 'cut_0.mcap'
    data.write_bytes(data.read_bytes()[:200])
    with pytest.raises(BagError, match='unreadable MCAP data'):
        list(BagReader(tmp_path / 'cut').messages())


def test_info_prints_what_ros2_bag_info_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    written = write_sample(tmp_path / 'bag', count=4)
    assert main(['info', str(tmp_path / 'bag')]) == 0
    text = capsys.readouterr().out
    assert 'Files:             bag_0.mcap' in text and 'Storage id:        mcap' in text
    assert 'Messages:          8' in text
    seconds = written[-1][2] - written[0][2]
    assert f'Duration:          {seconds // 1_000_000_000}.{seconds % 1_000_000_000:09d}s' in text
    assert 'Topic: /cell/daq/accel_z                | Type: cell_msgs/msg/SensorBlock | Count: 4 | ' \
           'Serialization Format: cdr' in text
    assert main(['info', str(tmp_path / 'nothing')]) == 2
    assert 'not a bag' in capsys.readouterr().err


def complete_chunk_messages(file: Path, cut: int) -> int:
    """Messages in the chunks of an intact file that end before byte ``cut``."""
    count = 0
    with file.open('rb') as stream:
        for record in StreamReader(stream, emit_chunks=True).records:
            if isinstance(record, Chunk):
                if stream.tell() > cut:
                    break
                count += sum(isinstance(r, Message) for r in breakup_chunk(record))
    return count


@pytest.mark.parametrize('seed', range(6))
def test_a_killed_recorders_bag_is_recovered_chunk_by_chunk(tmp_path: Path, seed: int) -> None:
    written = write_sample(tmp_path / 'intact', count=80, chunk_size=3_000)
    intact = tmp_path / 'intact' / 'intact_0.mcap'
    size = intact.stat().st_size
    cut = int(np.random.default_rng(seed).integers(200, size - 100))
    killed = tmp_path / 'killed'
    killed.mkdir()
    (killed / 'killed_0.mcap').write_bytes(intact.read_bytes()[:cut])  # no metadata.yaml, cut mid-record
    expected = complete_chunk_messages(intact, cut)
    report = recover(killed)
    assert report.messages == expected and report.files[0][0] == 'killed_0.mcap'
    assert (killed / 'killed_0.mcap.orig').stat().st_size == cut  # the original is kept
    reader = BagReader(killed)
    assert [(m.topic, m.data, m.log_time_ns) for m in reader.messages()] == written[:expected]
    assert reader.metadata['message_count'] == expected
    if expected:
        with AnyReader([killed]) as any_reader:
            assert sum(1 for _ in any_reader.messages()) == expected
    assert 'recovered' in report.summary()


def test_recovering_a_complete_bag_keeps_everything(tmp_path: Path) -> None:
    written = write_sample(tmp_path / 'bag', count=10, max_bagfile_size=3_000, chunk_size=1_000)
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    report = recover(tmp_path / 'bag')
    assert report.messages == 20 and len(report.files) > 1 and all(f[3] == 0 for f in report.files)
    assert [(m.topic, m.data, m.log_time_ns) for m in BagReader(tmp_path / 'bag').messages()] == written
    with pytest.raises(BagError, match=r'no \.mcap data files'):
        (tmp_path / 'none').mkdir()
        recover(tmp_path / 'none')


def test_cell_bag_recover_says_how_much_it_recovered(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    write_sample(tmp_path / 'bag', count=30, chunk_size=2_000)
    (tmp_path / 'bag' / 'metadata.yaml').unlink()
    data = tmp_path / 'bag' / 'bag_0.mcap'
    data.write_bytes(data.read_bytes()[:-3000])
    assert main(['info', str(tmp_path / 'bag')]) == 2
    assert 'cell bag recover' in capsys.readouterr().err
    assert main(['recover', str(tmp_path / 'bag')]) == 0
    out = capsys.readouterr().out
    assert 'bag_0.mcap: ' in out and 'bytes after the last complete record dropped' in out and 'Messages:' in out
    assert main(['recover', str(tmp_path / 'nothing')]) == 2


def test_cell_bag_filter_keeps_the_selected_topics_byte_for_byte(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    written = write_sample(tmp_path / 'full', count=12)
    assert main(['filter', str(tmp_path / 'full'), str(tmp_path / 'small'), '-x', '.*/daq/.*',
                 '--compression', 'zstd']) == 0
    assert '12 messages of 1 topics' in capsys.readouterr().out
    small = BagReader(tmp_path / 'small')
    assert list(small.topics) == ['/cell/feature_extractor/features']
    assert small.topics['/cell/feature_extractor/features'].offered_qos_profiles == \
        BagReader(tmp_path / 'full').topics['/cell/feature_extractor/features'].offered_qos_profiles
    kept = [(m.topic, m.data, m.log_time_ns) for m in small.messages()]
    assert kept == [w for w in written if w[0] == '/cell/feature_extractor/features']
    # Nothing selected, an existing output, a bad regex: clear errors, nothing written.
    assert main(['filter', str(tmp_path / 'full'), str(tmp_path / 'none'), '-e', '^/nothing$']) == 2
    # Expressions match whole names, as rosbag2's: a part of a name selects nothing.
    assert main(['filter', str(tmp_path / 'full'), str(tmp_path / 'none'), '-e', 'features']) == 2
    assert not (tmp_path / 'none').exists()
    assert main(['filter', str(tmp_path / 'full'), str(tmp_path / 'small')]) == 2
    with pytest.raises(SystemExit) as exit_info:
        main(['filter', str(tmp_path / 'full'), str(tmp_path / 'x'), '-e', '(unclosed'])
    assert exit_info.value.code == 2


def snapshot(path: Path) -> dict[str, bytes | None]:
    """Every file (its bytes) and directory (None) under ``path``: what "left as it was" compares."""
    return {str(p.relative_to(path)): p.read_bytes() if p.is_file() else None for p in sorted(path.rglob('*'))}


def chunk_compressions(file: Path) -> set[str]:
    with file.open('rb') as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    return {index.compression for index in summary.chunk_indexes}


@pytest.mark.parametrize('size', [0, 1, 7, 12])
def test_a_data_file_too_short_for_mcap_is_named_not_a_traceback(tmp_path: Path, size: int,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    write_sample(tmp_path / 'bag', count=3)
    data = tmp_path / 'bag' / 'bag_0.mcap'
    data.write_bytes(data.read_bytes()[:size])  # under 8 bytes, struct.error escaped from mcap
    with pytest.raises(BagError, match=r'bag_0\.mcap: unreadable MCAP data'):
        list(BagReader(tmp_path / 'bag').messages())
    assert main(['filter', str(tmp_path / 'bag'), str(tmp_path / 'out')]) == 2
    assert capsys.readouterr().err.startswith('cell: error: ')


def test_a_corrupt_zstd_chunk_is_named_and_recover_drops_only_it(tmp_path: Path) -> None:
    written = write_sample(tmp_path / 'bag', count=40, chunk_size=2_000, compression='zstd')
    data = tmp_path / 'bag' / 'bag_0.mcap'
    content = data.read_bytes()
    frame = content.index(b'\x28\xb5\x2f\xfd')  # the first chunk's zstd frame: its magic spoilt
    data.write_bytes(content[:frame] + bytes(4) + content[frame + 4:])
    with pytest.raises(BagError, match='unreadable MCAP data'):  # ZstdError escaped
        list(BagReader(tmp_path / 'bag').messages())
    (_, kept, _, lost, corrupt), = recover(tmp_path / 'bag').files
    assert corrupt == 1 and lost == 0
    assert [(m.topic, m.data, m.log_time_ns) for m in BagReader(tmp_path / 'bag').messages()] == written[-kept:]


def unrecoverable(kind: str, tmp_path: Path) -> bytes:
    if kind == 'header only':  # a recorder killed before its first chunk
        writer = BagWriter(tmp_path / 'open')
        writer._stream.flush()
        return (tmp_path / 'open' / 'open_0.mcap').read_bytes()
    return {'empty': b'', 'text': b'hello\n', 'random': np.random.default_rng(0).bytes(5_000)}[kind]


@pytest.mark.parametrize('kind', ['empty', 'text', 'random', 'header only'])
def test_recover_refuses_a_bag_it_cannot_recover_and_leaves_it_as_it_was(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], kind: str) -> None:
    write_sample(tmp_path / 'bag', count=3, custom_data={'run': 'r1'})
    (tmp_path / 'bag' / 'bag_0.mcap').write_bytes(unrecoverable(kind, tmp_path))
    before = snapshot(tmp_path / 'bag')
    assert main(['recover', str(tmp_path / 'bag')]) == 2  # was: "recovered 0 messages", metadata.yaml replaced
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and err.count('\n') == 1 and 'nothing changed' in err, err
    assert ('no complete chunk or message' if kind == 'header only' else 'not an MCAP file') in err
    assert snapshot(tmp_path / 'bag') == before


def test_recover_keeps_the_metadata_it_replaces_as_metadata_yaml_orig(tmp_path: Path) -> None:
    write_sample(tmp_path / 'bag', count=5, custom_data={'run': 'r1'})
    original = (tmp_path / 'bag' / 'metadata.yaml').read_bytes()
    report = recover(tmp_path / 'bag')
    assert (tmp_path / 'bag' / 'metadata.yaml.orig').read_bytes() == original
    assert report.kept == ['bag_0.mcap.orig', 'metadata.yaml.orig'] and 'metadata.yaml.orig' in report.summary()
    assert read_metadata(tmp_path / 'bag')['custom_data'] == {'run': 'r1'}  # from the MCAP's own metadata record
    recover(tmp_path / 'bag')
    assert (tmp_path / 'bag' / 'metadata.yaml.orig').read_bytes() == original  # an earlier original stays too
    assert (tmp_path / 'bag' / 'metadata.yaml.orig1').is_file()


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_recover_keeps_the_chunk_compression_and_the_file_names(tmp_path: Path, compression: str) -> None:
    written = write_sample(tmp_path / 'recorded', count=60, chunk_size=2_000, max_bagfile_size=8_000,
                           compression=compression)
    names = read_metadata(tmp_path / 'recorded')['relative_file_paths']
    sizes = [(tmp_path / 'recorded' / name).stat().st_size for name in names]
    bag = (tmp_path / 'recorded').rename(tmp_path / 'renamed')  # the files keep their names, not the folder's
    (bag / 'metadata.yaml').unlink()
    recover(bag)
    assert len(names) > 1 and read_metadata(bag)['relative_file_paths'] == names
    assert sorted(p.name for p in bag.glob('*.mcap')) == sorted(names)
    for name, size in zip(names, sizes, strict=True):
        assert chunk_compressions(bag / name) == {'' if compression == 'none' else 'zstd'}
        assert (bag / name).stat().st_size < size * 1.1  # the zstd bag came back 5x larger
    assert [(m.topic, m.data, m.log_time_ns) for m in BagReader(bag).messages()] == written


@pytest.mark.parametrize('failure', ['a topic of two types', 'a read error'])
def test_a_failed_recovery_leaves_the_bag_as_it_was_and_can_run_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                      failure: str) -> None:
    bag = tmp_path / 'bag'
    bag.mkdir()
    for index, (kind, data) in enumerate((('std_msgs/msg/String', serialize_message(String(data='x'))),
                                          ('std_msgs/msg/Int32', serialize_message(Int32(data=5))))):
        with BagWriter(tmp_path / str(index)) as writer:  # one topic, the second file with another type
            writer.add_topic(TopicInfo('/x', kind if failure == 'a topic of two types' else 'std_msgs/msg/String'))
            writer.write('/x', data, T0 + index)
        (tmp_path / str(index) / f'{index}_0.mcap').rename(bag / f'bag_{index}.mcap')
    if failure == 'a read error':
        salvage = cell_bag.recover._salvage

        def failing(file: Path) -> Any:
            if file.name == 'bag_1.mcap':
                raise OSError(5, 'Input/output error')
            return salvage(file)
        monkeypatch.setattr(cell_bag.recover, '_salvage', failing)
    before = snapshot(bag)
    for _ in range(2):  # the second time too: no ".recovering exists: an earlier recovery was interrupted"
        with pytest.raises(BagError, match=r'(bag_1\.mcap: topic /x is already in the bag|Input/output error)'):
            recover(bag)
        assert snapshot(bag) == before


def test_recover_takes_only_regular_files_as_data_files(tmp_path: Path) -> None:
    written = write_sample(tmp_path / 'bag', count=5)
    (tmp_path / 'bag' / 'x.mcap').mkdir()  # was: IsADirectoryError, and .recovering left behind
    assert recover(tmp_path / 'bag').messages == len(written)
    assert (tmp_path / 'bag' / 'x.mcap').is_dir() and not (tmp_path / 'bag' / '.recovering').exists()
    (tmp_path / 'only').mkdir()
    (tmp_path / 'only' / 'x.mcap').mkdir()
    with pytest.raises(BagError, match=r'no \.mcap data files'):
        recover(tmp_path / 'only')


def test_a_failed_filter_leaves_no_output_bag_so_it_can_be_retried(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    write_sample(tmp_path / 'bag', count=20)
    data = tmp_path / 'bag' / 'bag_0.mcap'
    intact = data.read_bytes()
    data.write_bytes(intact[:300])
    assert main(['filter', str(tmp_path / 'bag'), str(tmp_path / 'out')]) == 2
    assert 'unreadable MCAP data' in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()  # was: an empty bag that looked whole, and the retry refused
    data.write_bytes(intact)
    assert main(['filter', str(tmp_path / 'bag'), str(tmp_path / 'out')]) == 0
    assert BagReader(tmp_path / 'out').metadata['message_count'] == 40


SPARSE_METADATA = 'rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths: [bag_0.mcap]\n'


@pytest.mark.parametrize(('spoil', 'named'), [
    (lambda m: yaml.safe_load(SPARSE_METADATA)['rosbag2_bagfile_information'],
     'no starting_time.nanoseconds_since_epoch; no duration.nanoseconds; no message_count'),
    (lambda m: {k: v for k, v in m.items() if k != 'duration'}, 'no duration.nanoseconds'),
    (lambda m: {**m, 'message_count': 'many'}, 'message_count is not an integer'),
    (lambda m: {**m, 'topics_with_message_count': [{'topic_metadata': {'name': '/x'}, 'message_count': 1}]},
     r'no topics_with_message_count\[0\]\.topic_metadata\.type'),
], ids=['sparse', 'no duration', 'a count not an integer', 'a topic without a type'])
def test_info_names_the_key_missing_from_metadata_yaml(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       spoil: Any, named: str) -> None:
    write_sample(tmp_path / 'bag', count=2)
    file = tmp_path / 'bag' / 'metadata.yaml'
    metadata = yaml.safe_load(file.read_text())['rosbag2_bagfile_information']
    file.write_text(yaml.safe_dump({'rosbag2_bagfile_information': spoil(metadata)}))
    assert main(['info', str(tmp_path / 'bag')]) == 2  # was: KeyError: 'starting_time'
    err = capsys.readouterr().err
    assert err.startswith(f'cell: error: {file}: ') and err.count('\n') == 1
    assert re.search(named, err), err
    with pytest.raises(BagError, match=named):
        BagReader(tmp_path / 'bag')


def test_a_metadata_yaml_that_is_not_text_is_named_not_a_traceback(tmp_path: Path,
                                                                  capsys: pytest.CaptureFixture[str]) -> None:
    write_sample(tmp_path / 'bag', count=2)
    file = tmp_path / 'bag' / 'metadata.yaml'
    file.write_bytes(np.random.default_rng(0).bytes(300))  # not UTF-8
    assert main(['info', str(tmp_path / 'bag')]) == 2  # was: UnicodeDecodeError
    err = capsys.readouterr().err
    assert err.startswith(f'cell: error: {file}: unreadable') and err.count('\n') == 1, err
    with pytest.raises(BagError, match='unreadable'):
        BagReader(tmp_path / 'bag')


@pytest.mark.parametrize('duration_s', [math.nan, math.inf, -1.0, 1e300])
def test_a_split_duration_out_of_range_is_refused_before_the_bag_is_created(tmp_path: Path,
                                                                           duration_s: float) -> None:
    with pytest.raises(BagError, match='max_bagfile_duration_s'):
        BagWriter(tmp_path / 'bag', max_bagfile_duration_s=duration_s)  # was: ValueError, OverflowError
    assert not (tmp_path / 'bag').exists()
