"""The recorder's pure parts: rosbag2's topic selection, and losses counted from sequence gaps."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from rclpy.qos import QoSProfile
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from cell_bag.cli import main
from cell_bag.reader import BagReader
from cell_bag.recorder import Recorder
from cell_bag.selection import Selection
from cell_bag.writer import BagWriter


def test_selection_is_rosbag2s() -> None:
    everything = Selection(all=True)
    assert everything.matches('/cell/daq/accel_z') and not everything.matches('/x/_action/status')
    assert Selection(all=True, include_hidden=True).matches('/x/_action/status')
    assert not everything.matches('/_hidden') and everything.matches('/a_b/c_')  # a part starting with '_'
    assert everything.selects('/x/_action/status')  # selected, but hidden
    # Regular expressions match whole names.
    assert Selection(regex='/cell/.*').matches('/cell/daq/accel_z')
    assert not Selection(regex='/cell').matches('/cell/daq/accel_z')
    assert not Selection(all=True, exclude='.*/daq/.*').matches('/cell/daq/accel_z')
    assert Selection(all=True, exclude='/daq/').matches('/cell/daq/accel_z')
    named = Selection(topics=('/a',), regex='/b.*')
    assert named.matches('/a') and named.matches('/bc') and not named.matches('/c')


class FakeNode:
    """What Recorder uses of a node: the graph, subscriptions, a clock and a logger."""

    def __init__(self, publishers: dict[str, int]) -> None:
        self.publishers = publishers
        self.callbacks: dict[str, Any] = {}
        self.warnings: list[str] = []

    def get_topic_names_and_types(self) -> list[tuple[str, list[str]]]:
        return [(name, ['std_msgs/msg/String']) for name in self.publishers]

    def get_publishers_info_by_topic(self, name: str) -> list[Any]:
        return [SimpleNamespace(qos_profile=QoSProfile(depth=10))] * self.publishers[name]

    def create_subscription(self, _type: Any, name: str, callback: Any, _qos: Any, raw: bool,
                            event_callbacks: Any) -> str:
        assert raw
        # One QoS event handler (rclpy's defaults add a second one to every wait): incompatible QoS.
        assert event_callbacks.incompatible_qos is not None and not event_callbacks.use_default_callbacks
        self.callbacks[name] = callback
        return name

    def get_clock(self) -> Any:
        return SimpleNamespace(now=lambda: SimpleNamespace(nanoseconds=0))

    def get_logger(self) -> Any:
        return SimpleNamespace(warning=self.warnings.append)


def test_gaps_in_the_publishers_sequence_numbers_are_counted_as_lost(tmp_path: Path) -> None:
    node = FakeNode({'/one': 1, '/two': 2, '/x/_action/status': 1})
    writer = BagWriter(tmp_path / 'bag')
    recorder = Recorder(node, writer, Selection(all=True))  # type: ignore[arg-type]
    assert recorder.discover() == ['/one', '/two']
    assert any('hidden topics' in w for w in node.warnings)
    data = serialize_message(String(data='x'))
    for sequence in (5, 6, 9, 10, 10, 14):  # 7, 8 and 11..13 never arrived; a repeat is no loss
        node.callbacks['/one'](data, {'received_timestamp': sequence * 1000, 'source_timestamp': sequence,
                                      'publication_sequence_number': sequence})
    for sequence in (1, 5):  # two publishers: their numbers interleave, so no count
        node.callbacks['/two'](data, {'received_timestamp': 20_000 + sequence, 'source_timestamp': 1,
                                      'publication_sequence_number': sequence})
    writer.close()
    assert (recorder.counts['/one'].written, recorder.counts['/one'].lost) == (6, 5)
    assert not recorder.counts['/two'].counted and recorder.counts['/two'].lost == 0
    report = recorder.report()
    assert '/one' in report and 'not counted (several publishers)' in report
    assert BagReader(tmp_path / 'bag').metadata['message_count'] == 8


def test_a_stop_takes_what_is_still_coming_before_the_bag_closes(tmp_path: Path) -> None:
    node = FakeNode({'/one': 1})
    writer = BagWriter(tmp_path / 'bag')
    recorder = Recorder(node, writer, Selection(all=True))  # type: ignore[arg-type]
    recorder.discover()
    data = serialize_message(String(data='x'))

    def publish(count: int, every_s: float) -> None:
        for sequence in range(1, count + 1):
            time.sleep(every_s)
            node.callbacks['/one'](data, {'received_timestamp': sequence, 'source_timestamp': sequence,
                                          'publication_sequence_number': sequence})

    # Messages still arriving for 0.4 s after the stop: the drain waits for them, then for its quiet
    # (0.5 s here, so that a loaded machine's late wake-up of the sender is not taken for the end).
    arriving = threading.Thread(target=publish, args=(20, 0.02))
    began = time.monotonic()
    arriving.start()
    recorder.drain(quiet_s=0.5, bound_s=5.0)
    waited = time.monotonic() - began
    assert recorder.written() == 20  # every one in before the drain returned
    arriving.join()
    assert 0.85 < waited < 3.0
    # A stream that never pauses ends the drain at its bound.
    endless = threading.Thread(target=publish, args=(100, 0.01))
    began = time.monotonic()
    endless.start()
    recorder.drain(quiet_s=0.2, bound_s=0.3)
    assert time.monotonic() - began < 0.6
    endless.join()
    writer.close()


@pytest.mark.parametrize(('options', 'named'), [
    (['--max-bag-duration', 'nan'], '--max-bag-duration'), (['--max-bag-duration', 'inf'], '--max-bag-duration'),
    (['--max-bag-duration', '-1'], '--max-bag-duration'), (['--max-bag-size', '-1'], '--max-bag-size'),
    (['--ros-args', '--no-such-argument'], '--ros-args'), (['--node-name', 'a b'], '--node-name'),
])
def test_a_refused_record_names_the_option_and_leaves_no_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                             options: list[str], named: str) -> None:
    # was: a traceback (ValueError, OverflowError, rclpy's), or internal field names, and an empty bag folder
    assert main(['record', '-a', '-o', str(tmp_path / 'bag'), *options]) == 2
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and named in err and err.count('\n') == 1, err
    assert not (tmp_path / 'bag').exists()
