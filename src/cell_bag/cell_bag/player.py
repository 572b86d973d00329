"""``cell bag play``: a bag's messages published raw into a live graph with their recorded timing.

The player is an rclpy node (default name ``cell_bag_player``) with one publisher per played
topic (the bag's type, the QoS the recorder saw offered: reliability, durability, depth) that
publishes the recorded CDR bytes as they are. Messages go out in log-time order, one thread, so
the order is kept at any rate. Message i is due at ``start + (t_i - t_0) / rate`` on a monotonic
clock that stops while paused; the player sleeps until 1 ms before and spins for the rest.

Control, as rosbag2's player: the services ``~/pause``, ``~/resume``, ``~/toggle_paused``,
``~/is_paused``, ``~/get_rate`` and ``~/set_rate`` with rosbag2_interfaces' types (``ros2 service
call /cell_bag_player/set_rate rosbag2_interfaces/srv/SetRate "{rate: 2.0}"``; a rate change keeps
the current position, a rate that is not > 0 and finite is refused). With ``clock_hz`` > 0 it
publishes ``/clock`` from the bag's time at that rate while playing, so ``use_sim_time`` nodes
follow the bag.

With ``wait_for_subscribers_s`` > 0 (ROS 1 rosbag's ``--wait-for-subscribers``; rosbag2 has no
such option) playback starts only once every publisher, /clock included, has matched a
subscription, waiting at most that long (then PlaybackError names the topics without one): a
best-effort message published before its subscription matched is lost, which lost the first cut
of a replayed bag on a loaded machine.

The options are checked before the bag is opened: the rate finite and > 0, the clock rate and the
times finite and >= 0 (inf is refused, not taken as "all": a playback duration and an ack wait of 0
already mean to the end and as long as it takes), the times at most 292 years (64-bit nanoseconds).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rosbag2_interfaces.srv import GetRate, IsPaused, Pause, Resume, SetRate, TogglePaused
from rosgraph_msgs.msg import Clock

from cell_bag.layout import BagMessage
from cell_bag.qos import qos_from_dict
from cell_bag.reader import BagReader
from cell_bag.selection import Selection, check_patterns
from cell_bag.typesys import get_message
from cell_common.errors import CellError, ConfigError

SPIN_S = 0.001  # the last millisecond before a message is due is spun, not slept
# The longest time option, s: a bag's times and rclpy's Duration are signed 64-bit nanoseconds
# (--wait-for-all-acked 1e13 ms overflowed Duration at the end of playback).
MAX_TIME_S = 9.2e9


class PlaybackError(CellError):
    """Playback cannot go on (no subscriber came in time)."""


@dataclass
class PlayOptions:
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    exclude: str = ''
    regex: str = ''
    remap: dict[str, str] = field(default_factory=dict)
    clock_hz: float = 0.0
    start_offset_s: float = 0.0
    playback_duration_s: float = 0.0
    start_paused: bool = False
    wait_for_subscribers_s: float = 0.0
    # After the last message, how long reliable publishers may take to have every message
    # acknowledged (rosbag2's --wait-for-all-acked, in ms there; 0: as long as it takes).
    wait_for_all_acked_s: float = 5.0

    def check(self) -> None:
        # NaN and inf fail here too (not only negatives): inf as a rate spun a core forever, NaN
        # reached int() and a traceback. 0 already means "to the end" and "as long as it takes".
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ConfigError(f'--rate must be > 0 and finite, got {self.rate}')
        times = {'--start-offset': self.start_offset_s, '--playback-duration': self.playback_duration_s,
                 '--wait-for-subscribers': self.wait_for_subscribers_s,
                 '--wait-for-all-acked': self.wait_for_all_acked_s}
        for flag, value in {'--clock': self.clock_hz, **times}.items():
            shown = f'{value * 1000:g} ms' if flag == '--wait-for-all-acked' else f'{value:g}'  # as the flag takes it
            if not 0 <= value < math.inf:  # False for NaN too
                raise ConfigError('--clock, --start-offset, --playback-duration, --wait-for-subscribers and '
                                  f'--wait-for-all-acked must be >= 0 and finite, got {flag} {shown}')
            if flag in times and value > MAX_TIME_S:
                raise ConfigError(f'{flag} must be at most {MAX_TIME_S:g} s (292 years: 64-bit nanoseconds), '
                                  f'got {shown}')
        check_patterns(self.exclude, self.regex)

    def selects(self, topic: str) -> bool:
        """Whether to play a topic; the expressions match whole names, as rosbag2's."""
        return Selection.named_or_all(self.topics, self.regex, self.exclude).selects(topic)


class PlaybackClock:
    """Bag time from a monotonic clock at a rate, stopping while paused (thread-safe)."""

    def __init__(self, bag_start_ns: int, rate: float, paused: bool) -> None:
        self._lock = threading.Lock()
        self._bag_ns = float(bag_start_ns)
        self._wall = time.monotonic()
        self._rate = rate
        self._paused = paused
        self.changed = threading.Event()  # set on every pause, resume or rate change (wakes the player)

    def now_ns(self) -> float:
        with self._lock:
            return self._now_ns()

    def _now_ns(self) -> float:
        return self._bag_ns if self._paused else self._bag_ns + (time.monotonic() - self._wall) * 1e9 * self._rate

    def _rebase(self) -> None:
        self._bag_ns = self._now_ns()
        self._wall = time.monotonic()

    @property
    def rate(self) -> float:
        return self._rate

    def set_rate(self, rate: float) -> None:
        with self._lock:
            self._rebase()
            self._rate = rate
        self.changed.set()

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            self._rebase()
            self._paused = paused
        self.changed.set()

    @property
    def paused(self) -> bool:
        return self._paused

    def wall_until(self, bag_ns: float) -> float:
        """Seconds of wall time until the bag time ``bag_ns`` (inf while paused)."""
        with self._lock:
            if self._paused:
                return float('inf')
            return (bag_ns - self._now_ns()) / 1e9 / self._rate


class Player:
    """Publishes a bag into the node's graph (``play`` blocks until done or ``stop``)."""

    def __init__(self, node: Node, reader: BagReader, options: PlayOptions) -> None:
        options.check()
        self.node, self.reader, self.options = node, reader, options
        self.topics = [t for t in reader.topics.values() if options.selects(t.name)]
        if not self.topics:
            raise ConfigError(f'{reader.path}: no topic of the bag is selected (it has {sorted(reader.topics)})')
        self.publishers = {}
        for topic in self.topics:
            try:
                message_type = get_message(topic.type)
            except (ValueError, ModuleNotFoundError, AttributeError) as error:
                raise ConfigError(f'{topic.name}: unknown message type {topic.type!r} ({error})') from None
            name = options.remap.get(topic.name, topic.name)
            self.publishers[topic.name] = node.create_publisher(
                message_type, name, qos_from_dict(topic.offered_qos_profiles))
        self.clock_publisher = node.create_publisher(Clock, '/clock', 10) if options.clock_hz > 0 else None
        self.published = 0
        self.errors_ns: list[float] = []  # lateness of each publication, ns (wall)
        self._stop = threading.Event()
        start = int(reader.metadata['starting_time']['nanoseconds_since_epoch'])
        duration_ns = int(reader.metadata['duration']['nanoseconds'])
        if options.start_offset_s * 1e9 > duration_ns:  # it would play nothing and call that done
            raise ConfigError(f'--start-offset {options.start_offset_s:g} s is past the end of {reader.path} '
                              f'({duration_ns / 1e9:.3f} s long)')
        self.first_ns = start + int(options.start_offset_s * 1e9)
        self.last_ns = self.first_ns + int(options.playback_duration_s * 1e9) if options.playback_duration_s else None
        self.clock = PlaybackClock(self.first_ns, options.rate, options.start_paused)
        self.services = [
            node.create_service(Pause, '~/pause', self._pause_service(True)),
            node.create_service(Resume, '~/resume', self._pause_service(False)),
            node.create_service(TogglePaused, '~/toggle_paused', self._pause_service(None)),
            node.create_service(IsPaused, '~/is_paused', self._on_is_paused),
            node.create_service(GetRate, '~/get_rate', self._on_get_rate),
            node.create_service(SetRate, '~/set_rate', self._on_set_rate)]

    def _pause_service(self, paused: bool | None) -> Any:
        def serve(_: Any, response: Any) -> Any:
            self.clock.set_paused(not self.clock.paused if paused is None else paused)
            return response
        return serve

    def _on_is_paused(self, _: IsPaused.Request, response: IsPaused.Response) -> IsPaused.Response:
        response.paused = self.clock.paused
        return response

    def _on_get_rate(self, _: GetRate.Request, response: GetRate.Response) -> GetRate.Response:
        response.rate = self.clock.rate
        return response

    def _on_set_rate(self, request: SetRate.Request, response: SetRate.Response) -> SetRate.Response:
        response.success = math.isfinite(request.rate) and request.rate > 0
        if response.success:
            self.clock.set_rate(request.rate)
        else:
            self.node.get_logger().warning(f'set_rate refused: the rate must be > 0 and finite, got {request.rate}')
        return response

    def close(self) -> None:
        """Take the control services out of the node (a node may host several players in turn)."""
        for service in self.services:
            self.node.destroy_service(service)
        self.services = []

    def stop(self) -> None:
        self._stop.set()
        self.clock.changed.set()

    def _messages(self) -> Iterator[BagMessage]:
        names = {t.name for t in self.topics}
        for message in self.reader.messages(names):
            if message.log_time_ns < self.first_ns:
                continue
            if self.last_ns is not None and message.log_time_ns > self.last_ns:
                return
            yield message

    def _wait_until(self, bag_ns: float) -> bool:
        """Sleep until ``bag_ns`` is due (publishing /clock meanwhile); False if stopped."""
        period = 1.0 / self.options.clock_hz if self.clock_publisher else None
        next_clock = time.monotonic()
        while not self._stop.is_set():
            remaining = self.clock.wall_until(bag_ns)
            if self.clock_publisher is not None and period is not None and time.monotonic() >= next_clock:
                self._publish_clock()
                next_clock = time.monotonic() + period
            if remaining <= 0:
                return True
            if remaining > SPIN_S:
                pause = remaining - SPIN_S
                if period is not None:
                    pause = min(pause, max(next_clock - time.monotonic(), 0.0))
                if self.clock.changed.wait(min(pause, 1.0)):  # woken early by resume, rate or stop
                    self.clock.changed.clear()
        return False

    def _publish_clock(self) -> None:
        assert self.clock_publisher is not None
        now = int(self.clock.now_ns())
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(now, 1_000_000_000)
        self.clock_publisher.publish(message)

    def unmatched(self) -> list[str]:
        """The published topics (as remapped, and /clock) that no subscription has matched yet."""
        publishers = list(self.publishers.values()) + ([self.clock_publisher] if self.clock_publisher else [])
        return sorted(p.topic_name for p in publishers if p.get_subscription_count() == 0)

    def wait_for_subscribers(self) -> None:
        """Wait (at most ``wait_for_subscribers_s``) until every publisher has matched a subscription."""
        deadline = time.monotonic() + self.options.wait_for_subscribers_s
        while (missing := self.unmatched()) and not self._stop.is_set():
            if time.monotonic() >= deadline:
                raise PlaybackError(f'no subscriber within {self.options.wait_for_subscribers_s:g} s on '
                                    f'{", ".join(missing)}')
            self._stop.wait(0.02)

    def play(self) -> int:
        """Play (in loops if asked) until the end or ``stop``; return the messages published."""
        if self.options.wait_for_subscribers_s > 0:
            self.wait_for_subscribers()
        while True:
            for message in self._messages():
                if not self._wait_until(message.log_time_ns):
                    return self.published
                lateness = -self.clock.wall_until(message.log_time_ns)
                self.publishers[message.topic].publish(message.data)
                self.errors_ns.append(lateness * 1e9)
                self.published += 1
            if not self.options.loop or self._stop.is_set():
                self.wait_for_all_acked()
                return self.published
            self.clock = PlaybackClock(self.first_ns, self.clock.rate, False)

    def wait_for_all_acked(self) -> bool:
        """Wait (``wait_for_all_acked_s``) until every reliable subscriber acknowledged every message.

        A reliable message still unacknowledged when the player's participant goes is lost to a
        subscriber that had not taken it yet (a graph test under load lost the last of 21 so).
        False, with a warning, if some were not acknowledged in time.
        """
        limit = self.options.wait_for_all_acked_s
        timeout = Duration(seconds=-1) if limit == 0 else Duration(nanoseconds=round(limit * 1e9))
        late = [topic for topic, publisher in self.publishers.items() if not publisher.wait_for_all_acked(timeout)]
        if late:
            self.node.get_logger().warning(f'not acknowledged within {limit:g} s on {", ".join(sorted(late))}')
        return not late
