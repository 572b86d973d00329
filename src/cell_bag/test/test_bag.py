"""The bag library: round trips, the format as rosbag2 writes it, two independent decoders,
splitting, compression and the errors."""

from __future__ import annotations

import io
import zlib
from pathlib import Path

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
from std_msgs.msg import String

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
