"""The player without a graph: options, QoS from a bag, the playback clock, what it publishes in which order."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from cell_bag.cli import main
from cell_bag.layout import TopicInfo
from cell_bag.player import PlaybackClock, PlaybackError, Player, PlayOptions
from cell_bag.qos import qos_from_dict
from cell_bag.reader import BagReader
from cell_bag.writer import BagWriter
from cell_common.errors import ConfigError

T0 = 1_700_000_000_000_000_000


def test_options_select_and_check() -> None:
    options = PlayOptions(topics=('/a',), regex='/cell/.*', exclude='.*image')
    assert options.selects('/a') and options.selects('/cell/daq/accel_z')
    assert not options.selects('/cell/camera/image') and not options.selects('/b')
    # Whole names, as rosbag2's player: a part of a name is no match.
    assert not PlayOptions(regex='/cell').selects('/cell/daq/accel_z')
    assert PlayOptions(exclude='image').selects('/cell/camera/image')
    assert PlayOptions().selects('/anything')
    for bad in (PlayOptions(rate=0), PlayOptions(clock_hz=-1), PlayOptions(wait_for_all_acked_s=-1),
                PlayOptions(regex='(')):
        with pytest.raises(ConfigError):
            bad.check()


def test_qos_follows_what_was_offered() -> None:
    qos = qos_from_dict([{'reliability': 'best_effort', 'durability': 'transient_local', 'depth': 5}])
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT and qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.depth == 5
    assert qos_from_dict([]).reliability == ReliabilityPolicy.RELIABLE


def test_the_playback_clock_runs_at_its_rate_and_stops_while_paused() -> None:
    clock = PlaybackClock(1_000_000_000, rate=2.0, paused=True)
    time.sleep(0.05)
    assert clock.now_ns() == 1_000_000_000 and clock.wall_until(2e9) == float('inf')
    clock.set_paused(False)
    assert clock.changed.is_set()
    time.sleep(0.1)
    assert 1.15e9 < clock.now_ns() < 1.4e9  # 0.1 s of wall at rate 2
    clock.set_rate(1.0)
    position = clock.now_ns()
    assert clock.wall_until(position + 1e9) == pytest.approx(1.0, abs=0.05)


class FakePublisher:
    def __init__(self, name: str, node: FakeNode) -> None:
        self.name, self.node = name, node
        self.topic_name = name
        self.subscriptions = 1
        self.acked = True
        self.waited: list[Any] = []  # the timeouts wait_for_all_acked was given

    def get_subscription_count(self) -> int:
        return self.subscriptions

    def publish(self, data: bytes) -> None:
        self.node.sent.append((self.name, data))
        self.node.on_publish()

    def wait_for_all_acked(self, timeout: Any) -> bool:
        self.waited.append((timeout, len(self.node.sent)))
        return self.acked


class FakeNode:
    """What Player uses of a node: publishers (which record what is sent) and services."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, bytes]] = []
        self.on_publish: Any = lambda: None
        self.services: list[str] = []
        self.publishers: dict[str, FakePublisher] = {}
        self.warnings: list[str] = []

    def get_logger(self) -> Any:
        node = self

        class Logger:
            def warning(self, text: str) -> None:
                node.warnings.append(text)
        return Logger()

    def create_publisher(self, _type: Any, name: str, _qos: Any) -> FakePublisher:
        self.publishers[name] = FakePublisher(name, self)
        return self.publishers[name]

    def create_service(self, _type: Any, name: str, _callback: Any) -> str:
        self.services.append(name)
        return name

    def destroy_service(self, name: str) -> None:
        self.services.remove(name)


def two_topic_bag(path: Path) -> list[tuple[str, bytes, int]]:
    """Messages every 10 ms for 1 s, alternating /a and /b/c (same log time twice: order kept)."""
    written = []
    with BagWriter(path) as bag:
        for name in ('/a', '/b/c'):
            bag.add_topic(TopicInfo(name, 'std_msgs/msg/String', []))
        for i in range(101):
            topic = '/a' if i % 2 == 0 else '/b/c'
            time_ns = T0 + (i // 2) * 20_000_000
            data = serialize_message(String(data=f'{topic} {i}'))
            bag.write(topic, data, time_ns)
            written.append((topic, data, time_ns))
    return written


def test_play_keeps_the_order_and_honours_selection_offset_duration_and_loop(tmp_path: Path) -> None:
    written = two_topic_bag(tmp_path / 'bag')
    node = FakeNode()
    player = Player(node, BagReader(tmp_path / 'bag'), PlayOptions(rate=1000.0))  # type: ignore[arg-type]
    assert sorted(node.services) == ['~/get_rate', '~/is_paused', '~/pause', '~/resume', '~/set_rate',
                                     '~/toggle_paused']
    assert player.play() == 101
    assert node.sent == [(topic, data) for topic, data, _ in written]  # log-time order, ties as written
    player.close()
    assert node.services == []

    node.sent.clear()
    options = PlayOptions(rate=1000.0, exclude='/b/.*', start_offset_s=0.2, playback_duration_s=0.5,
                          remap={'/a': '/renamed'})
    Player(node, BagReader(tmp_path / 'bag'), options).play()  # type: ignore[arg-type]
    expected = [('/renamed', data) for topic, data, t in written
                if topic == '/a' and T0 + 200_000_000 <= t <= T0 + 700_000_000]
    assert node.sent == expected and len(expected) == 26

    node.sent.clear()
    looping = Player(node, BagReader(tmp_path / 'bag'), PlayOptions(rate=1000.0, loop=True,  # type: ignore[arg-type]
                                                                    topics=('/b/c',)))
    node.on_publish = lambda: len(node.sent) >= 120 and looping.stop()
    looping.play()
    once = [data for topic, data, _ in written if topic == '/b/c']
    assert [data for _, data in node.sent] == (once * 3)[:120]  # the second pass starts from the beginning


def test_an_offset_past_the_end_is_refused_not_played_as_nothing(tmp_path: Path) -> None:
    two_topic_bag(tmp_path / 'bag')
    with pytest.raises(ConfigError, match=r'--start-offset 1000 s is past the end of .* s long'):
        Player(FakeNode(), BagReader(tmp_path / 'bag'), PlayOptions(start_offset_s=1000.0))  # type: ignore[arg-type]


def test_a_type_that_is_not_installed_is_named(tmp_path: Path) -> None:
    with BagWriter(tmp_path / 'bag') as bag:  # a bag from elsewhere: its own definition, a type we lack
        bag.add_topic(TopicInfo('/thing', 'no_pkg/msg/Thing', [], 'RIHS01_' + '0' * 64), definition='int32 x\n')
        bag.write('/thing', b'\x00\x01\x00\x00\x05\x00\x00\x00', T0)
    with pytest.raises(ConfigError, match=r"/thing: unknown message type 'no_pkg/msg/Thing'"):
        Player(FakeNode(), BagReader(tmp_path / 'bag'), PlayOptions())  # type: ignore[arg-type]


def test_playback_waits_for_a_subscriber_on_every_topic_and_names_the_ones_without(tmp_path: Path) -> None:
    written = two_topic_bag(tmp_path / 'bag')
    node = FakeNode()
    options = PlayOptions(rate=1000.0, clock_hz=100.0, wait_for_subscribers_s=0.3, remap={'/a': '/renamed'})
    player = Player(node, BagReader(tmp_path / 'bag'), options)  # type: ignore[arg-type]
    node.publishers['/b/c'].subscriptions = 0
    node.publishers['/clock'].subscriptions = 0
    began = time.monotonic()
    with pytest.raises(PlaybackError, match=r'no subscriber within 0.3 s on /b/c, /clock'):
        player.play()
    assert time.monotonic() - began >= 0.3 and node.sent == []
    # Matched meanwhile: playback starts then, from the first message.
    timer = threading.Timer(0.1, lambda: [setattr(p, 'subscriptions', 1) for p in node.publishers.values()])
    timer.start()
    assert player.play() == len(written)
    assert next(m for m in node.sent if m[0] != '/clock') == ('/renamed', written[0][1])


def test_the_end_of_playback_waits_until_every_message_is_acknowledged(tmp_path: Path) -> None:
    written = two_topic_bag(tmp_path / 'bag')
    node = FakeNode()
    player = Player(node, BagReader(tmp_path / 'bag'), PlayOptions(rate=1000.0, wait_for_all_acked_s=2.5))  # type: ignore[arg-type]
    assert player.play() == len(written)
    for publisher in (node.publishers['/a'], node.publishers['/b/c']):  # once, after the last message
        assert [(timeout.nanoseconds, sent) for timeout, sent in publisher.waited] == [(2_500_000_000, len(written))]
    assert node.warnings == []
    node.publishers['/b/c'].acked = False
    assert not player.wait_for_all_acked()
    assert node.warnings == ['not acknowledged within 2.5 s on /b/c']


@pytest.mark.parametrize(('name', 'value', 'flag'), [
    ('rate', float('inf'), '--rate'), ('rate', float('nan'), '--rate'), ('rate', 0.0, '--rate'),
    ('clock_hz', float('nan'), '--clock'), ('clock_hz', float('inf'), '--clock'),
    ('start_offset_s', float('nan'), '--start-offset'), ('start_offset_s', -1.0, '--start-offset'),
    ('playback_duration_s', float('nan'), '--playback-duration'),
    ('playback_duration_s', float('inf'), '--playback-duration'),  # 0 is "to the end", inf is refused
    ('wait_for_subscribers_s', float('inf'), '--wait-for-subscribers'),
    ('wait_for_all_acked_s', float('nan'), '--wait-for-all-acked'),
    ('wait_for_all_acked_s', 1e10, '--wait-for-all-acked'),  # more than rclpy's Duration holds
])
def test_options_refuse_nan_inf_and_out_of_range_values_naming_the_flag(name: str, value: float, flag: str) -> None:
    with pytest.raises(ConfigError, match=f'({flag} must|got {flag} )'):  # the flag at fault is named
        PlayOptions(**{name: value}).check()  # type: ignore[arg-type]


@pytest.mark.parametrize('arguments', [['--rate', 'inf'], ['--start-offset', 'nan'], ['--playback-duration', 'nan'],
                                       ['--wait-for-all-acked', 'nan'], ['--clock', 'nan']], ids=' '.join)
def test_cell_bag_play_refuses_a_bad_number_in_one_line_before_opening_the_bag(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], arguments: list[str]) -> None:
    assert main(['play', str(tmp_path / 'no_bag'), *arguments]) == 2  # the options first: no bag needed
    err = capsys.readouterr().err
    assert err.startswith('cell: error: ') and err.count('\n') == 1 and arguments[0] in err, err
