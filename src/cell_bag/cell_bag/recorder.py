"""``cell bag record``: live topics into a rosbag2 MCAP bag, raw, counting what was lost.

The recorder is an rclpy node (default name ``cell_bag_recorder``). Every ``discovery_period_s``
it looks at the graph for topics matching the selection (as rosbag2's: a list of names, a regular
expression matching the whole name, or all, minus exclusions, hidden topics only on request) and
subscribes to each new one **raw** (the CDR bytes, never
deserialised) with a QoS that matches every publisher's offered QoS: reliable only if they all
offer reliable, transient-local only if they all do, depth ``queue_depth``. The publishers' offered
QoS profiles go into the bag. Each message is written with its receive time (or, with
``use_sim_time``, the graph's /clock time) as log time and its source time as publish time.

Lost messages are counted from gaps in the DDS publication sequence numbers of a topic's single
publisher (a topic with several publishers is marked "not counted": rclpy's message info does not
say which publisher sent a message). A gap is a message the publisher sent after our first
received one that never reached our callback: dropped on the wire (best effort), or pushed out of
our subscription's queue (``queue_depth``) while the recorder fell behind. Messages sent before
the subscription matched are not counted as lost.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, cast

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import qos_policy_name_from_kind

from cell_bag.layout import TopicInfo
from cell_bag.qos import matching_qos, qos_to_dict
from cell_bag.selection import Selection
from cell_bag.typesys import get_message
from cell_bag.writer import BagWriter


@dataclass
class TopicCount:
    written: int = 0
    lost: int = 0
    counted: bool = True  # False when the topic has several publishers
    last_sequence: int | None = None


class Recorder:
    """Records the selected topics of a node's graph into a BagWriter (call ``discover`` often)."""

    def __init__(self, node: Node, writer: BagWriter, selection: Selection, *, use_sim_time: bool = False,
                 queue_depth: int = 1000) -> None:
        self.node, self.writer, self.selection = node, writer, selection
        self.use_sim_time = use_sim_time
        self.queue_depth = queue_depth
        self.counts: dict[str, TopicCount] = {}
        self.problems: list[str] = []
        self._subscriptions: dict[str, Any] = {}
        self._lock = threading.Lock()

    def discover(self) -> list[str]:
        """Subscribe to matching topics not yet recorded; return the new ones."""
        new = []
        for name, types in self.node.get_topic_names_and_types():
            if name in self._subscriptions:
                count = self.counts.get(name)
                if count is not None and count.counted and len(self.node.get_publishers_info_by_topic(name)) > 1:
                    count.counted = False
                continue
            if not self.selection.matches(name):
                if self.selection.selects(name):
                    self._problem('hidden topics (such as actions\' _action/status) are not recorded; '
                                  '--include-hidden-topics records them')
                continue
            if len(types) != 1:
                self._problem(f'{name}: skipped, it has several types {types}')
                continue
            publishers = self.node.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # only subscribers so far: wait for a publisher and its offered QoS
            self._subscribe(name, types[0], publishers)
            new.append(name)
        return new

    def _problem(self, text: str) -> None:
        if text not in self.problems:
            self.problems.append(text)
            self.node.get_logger().warning(text)

    def _subscribe(self, name: str, type_name: str, publishers: Iterable[Any]) -> None:
        publishers = list(publishers)
        offered = [info.qos_profile for info in publishers]
        try:
            message_type = get_message(type_name)
            with self._lock:  # callbacks of other topics may be writing (a split re-registers topics)
                topic = self.writer.add_topic(TopicInfo(name, type_name, [qos_to_dict(q) for q in offered]))
        except (ValueError, ModuleNotFoundError, AttributeError, RuntimeError) as error:
            self._problem(f'{name}: skipped, type {type_name} cannot be recorded ({error})')
            self._subscriptions[name] = None
            return
        qos = matching_qos(offered, self.queue_depth)
        self.counts[name] = TopicCount(counted=len(publishers) == 1)

        def on_message(data: bytes, info: dict[str, int]) -> None:  # two arguments: rclpy passes msg_info
            self._on_message(topic.name, data, info)

        def on_incompatible(event: Any) -> None:
            self._problem(f'{name}: a publisher offers QoS the recording cannot receive '
                          f'({qos_policy_name_from_kind(event.last_policy_kind)}): its messages are not recorded')

        # Only the incompatible-QoS event, in the report: rclpy's defaults add an incompatible-type
        # handler too (a topic of several types is skipped), and every handler is one more entity
        # that the executor rebuilds into its wait set at every message (half of its time here).
        events = SubscriptionEventCallbacks(incompatible_qos=on_incompatible, use_default_callbacks=False)
        self._subscriptions[name] = self.node.create_subscription(message_type, name, cast(Any, on_message), qos,
                                                                  raw=True, event_callbacks=events)

    def _on_message(self, topic: str, data: bytes, info: dict[str, int]) -> None:
        count = self.counts[topic]
        log_time = self.node.get_clock().now().nanoseconds if self.use_sim_time else info['received_timestamp']
        with self._lock:
            self.writer.write(topic, data, log_time, info['source_timestamp'])
            count.written += 1
            sequence = info.get('publication_sequence_number')
            if count.counted and sequence and 0 < sequence < 2**63:
                if count.last_sequence is not None and sequence > count.last_sequence + 1:
                    count.lost += sequence - count.last_sequence - 1
                if count.last_sequence is None or sequence > count.last_sequence:
                    count.last_sequence = sequence

    def written(self) -> int:
        with self._lock:
            return sum(count.written for count in self.counts.values())

    def drain(self, *, quiet_s: float = 0.2, bound_s: float = 2.0) -> None:
        """Return once nothing new has been written for ``quiet_s`` (or after ``bound_s``), the
        executor still spinning: a stop asked for while the last messages wait in the subscriptions'
        queues, or are on their way, takes them into the bag first."""
        began = last_change = time.monotonic()
        written = self.written()
        while (now := time.monotonic()) - last_change < quiet_s and now - began < bound_s:
            time.sleep(0.02)
            if (count := self.written()) != written:
                written, last_change = count, time.monotonic()

    def report(self) -> str:
        width = max((len(t) for t in self.counts), default=5)
        lines = [f'{"topic":<{width}}  {"written":>8}  {"lost":>6}']
        for topic, count in sorted(self.counts.items()):
            lost = str(count.lost) if count.counted else 'not counted (several publishers)'
            lines.append(f'{topic:<{width}}  {count.written:>8}  {lost:>6}')
        lines += [f'problem: {p}' for p in self.problems]
        return '\n'.join(lines)
