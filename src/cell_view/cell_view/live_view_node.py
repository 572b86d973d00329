"""live_view: the running cell served over Foxglove's WebSocket protocol (foxglove-sdk).

Open Foxglove (app.foxglove.dev or the desktop app), "Open connection", Foxglove WebSocket,
``ws://127.0.0.1:8765`` (parameters ``host`` and ``port``), and import
``share/cell_view/layouts/cell.json`` (src/cell_view/layouts/).

What it serves:

- every topic of the graph, as the recorder records it: ros2msg schema, CDR bytes taken raw and
  never deserialised. A topic is subscribed in ROS only while some client subscribes to it, so an
  unwatched cell costs next to nothing; the topics are looked up every ``discovery_period_s``.
- derived channels, from the cell's own records (never the simulator's truth):
  ``/view/scene`` (foxglove.SceneUpdate: the panel with each hole coloured by its state, the tool
  with its pressure foot, the camera, the anvil), ``/view/tf`` (foxglove.FrameTransforms: cell,
  panel, the flanges, tool tip, camera, from the robots' TCP poses), ``/view/cuts`` (JSON, one
  message per cut of a finished hole: the predicted std against theta, the depth against the
  nominal and the tolerance band) and ``/view/cell`` (JSON: the cell's state and the inspections
  so far). Log times are wall-clock times of reception (a live view's timeline; the messages keep
  their own stamps, simulated time in the cell), and the node does not follow /clock (a 100 Hz
  subscription for nothing).

The derived plot channels are sent only while watched (a live plot starts when its client comes);
the scene is a state, sent whole on every change and every ``SCENE_REFRESH_S`` to whoever watches.
A client that subscribes gets what stands now at once: a latched topic's last messages (as many
as its ROS subscription, made for the first client, took once), the cell's summary, the scene.

The orchestrator's state and hole records are always subscribed (a few messages per hole: the
scene must know the holes finished before a client came); the robots' poses only while
``/view/tf`` or ``/view/scene`` is watched.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any, cast

import foxglove
from cell_msgs.msg import CellState, HoleRecord
from foxglove import Schema
from foxglove.websocket import ChannelView, Client, ServerListener
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy
from rclpy.serialization import deserialize_message

from cell_bag.errors import UnknownTypeError
from cell_bag.qos import matching_qos
from cell_bag.typesys import get_message, message_definition
from cell_common.errors import EXIT_USAGE
from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS, RECORD_QOS
from cell_sim.scenario import load_scenario
from cell_view.channels import DERIVED, SCENE_TOPIC, TF_TOPIC, ViewChannels

# How often a watched scene and the frames are sent again whether or not they changed (a client
# that just came), s (wall).
SCENE_REFRESH_S = 1.0


class _Watchers(ServerListener):
    """Which topics clients watch (the server's listener runs in the SDK's thread)."""

    def __init__(self, changed: Any) -> None:
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self._joined: set[str] = set()  # topics a client subscribed to since the last look
        self._changed = changed  # a guard condition: the executor's thread acts on the change

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        del client
        with self._lock:
            self._counts[channel.topic] = self._counts.get(channel.topic, 0) + 1
            self._joined.add(channel.topic)
        self._changed.trigger()

    def joined(self) -> set[str]:
        """The topics a client subscribed to since the last call."""
        with self._lock:
            joined, self._joined = self._joined, set()
            return joined

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        del client
        with self._lock:
            left = self._counts.get(channel.topic, 0) - 1
            if left > 0:
                self._counts[channel.topic] = left
            else:
                self._counts.pop(channel.topic, None)
        self._changed.trigger()

    def watched(self) -> set[str]:
        with self._lock:
            return set(self._counts)


# A client's queue, messages: the images are 2.6 MB, the rest small; a reading client keeps it short.
CLIENT_BACKLOG = 256


class LiveViewNode(Node):
    def __init__(self) -> None:
        super().__init__('live_view')
        self.declare_parameter('host', '127.0.0.1', descriptor('Address the WebSocket server binds.', read_only=True))
        self.declare_parameter('port', 8765, descriptor('Its port (0: any free one, logged).', (0, 65535),
                                                        read_only=True))
        self.declare_parameter('client_backlog', CLIENT_BACKLOG, descriptor(
            'Messages queued per client before the oldest are dropped (a client that stops reading costs at most '
            'this many; the SDK would keep 1024, some 2.6 GB of camera images).', (16, 4096), read_only=True))
        self.declare_parameter('discovery_period_s', 2.0, descriptor('How often the graph is searched for new '
                                                                     'topics, s (wall).', (0.1, 60.0)))
        self.declare_parameter('scenario_file', '', descriptor('Scenario YAML of the cell (its panel layout; '
                                                               'empty: the default).', read_only=True))
        layout = load_scenario(str(self.get_parameter('scenario_file').value) or None).layout
        self._foxglove = foxglove.Context()  # this server's channels only (not rclpy's self._context)
        self.view = ViewChannels(self._foxglove, layout)
        self._forwarded: dict[str, foxglove.Channel] = {}
        self._ros_subscriptions: dict[str, Any] = {}
        self._latched: dict[str, collections.deque[bytes]] = {}  # each latched topic's last messages
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)

        self._changed = self.create_guard_condition(self._reconcile)
        self._watchers = _Watchers(self._changed)
        host, port = str(self.get_parameter('host').value), int(self.get_parameter('port').value)
        try:
            self.server = foxglove.start_server(
                name=f'cell {self.get_namespace()}', host=host, port=port, server_listener=self._watchers,
                context=self._foxglove, message_backlog_size=int(self.get_parameter('client_backlog').value))
        except RuntimeError as error:  # the SDK's FoxgloveError: a port in use, an address not ours
            self.get_logger().error(f'cannot serve at ws://{host}:{port}: {error}')
            raise SystemExit(EXIT_USAGE) from error
        self.get_logger().info(f'serving the cell at ws://{host}:{self.server.port} (Foxglove WebSocket)')

        self.create_subscription(CellState, 'orchestrator/state', self._on_state, LATCHED_QOS)
        self.create_subscription(HoleRecord, 'orchestrator/hole_records', self._on_record, RECORD_QOS)
        self.create_timer(float(self.get_parameter('discovery_period_s').value), self._discover, clock=self._steady)
        self.create_timer(SCENE_REFRESH_S, self._refresh_scene, clock=self._steady)
        self._discover()

    # -- forwarding the graph's topics

    def _discover(self) -> None:
        own = set(DERIVED)
        for name, types in self.get_topic_names_and_types():
            if name in self._forwarded or name in own or len(types) != 1:
                continue
            try:
                definition = message_definition(types[0])
            except (UnknownTypeError, ValueError, LookupError) as error:  # a type this install lacks: said once
                self.get_logger().warning(f'{name}: not served, type {types[0]} unknown here ({error})')
                own.add(name)
                self._forwarded[name] = cast(Any, None)
                continue
            self._forwarded[name] = foxglove.Channel(
                name, message_encoding='cdr', context=self._foxglove,
                schema=Schema(name=types[0], encoding='ros2msg', data=definition.encode()))
        self._reconcile()

    def _reconcile(self) -> None:
        """Subscribe in ROS to what clients watch, and only that; a latched value to who joins."""
        watched = self._watchers.watched()
        wanted = {t for t in watched if self._forwarded.get(t) is not None}
        if watched & {TF_TOPIC, SCENE_TOPIC}:
            wanted |= {self.resolve_topic_name(f'{robot}/tcp_pose') for robot in ('master_robot', 'slave_robot')}
        # A latched topic's last messages came once, to the subscription that the first client's
        # watching made; a later client gets them again (those watching already, once more).
        for topic in self._watchers.joined():
            if topic in self._latched and topic in self._ros_subscriptions:
                for data in self._latched[topic]:
                    self._forwarded[topic].log(data, log_time=self._time_ns())
            elif topic in DERIVED:
                self.view.send_again(topic, self._time_ns())
        for topic in set(self._ros_subscriptions) - wanted:
            self.destroy_subscription(self._ros_subscriptions.pop(topic))
            self._latched.pop(topic, None)  # a new subscription gets it from ROS
        for topic in wanted - set(self._ros_subscriptions):
            subscription = self._subscribe(topic)
            if subscription is not None:
                self._ros_subscriptions[topic] = subscription

    def _subscribe(self, topic: str) -> Any:
        publishers = self.get_publishers_info_by_topic(topic)
        is_pose = topic.endswith('/tcp_pose')
        if not publishers and not is_pose:
            return None  # only subscribers so far: the next discovery comes back to it
        types = {info.topic_type for info in publishers}
        try:
            message_type = PoseStamped if is_pose else get_message(types.pop())
        except (ImportError, AttributeError, ValueError) as error:
            self.get_logger().warning(f'{topic}: not forwarded, its type cannot be loaded here ({error})')
            self._forwarded[topic] = cast(Any, None)
            return None
        qos = matching_qos([info.qos_profile for info in publishers], depth=10)
        latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL

        def on_message(data: bytes) -> None:
            if latched:  # as much of its history as the subscription itself took
                self._latched.setdefault(topic, collections.deque(maxlen=qos.depth)).append(data)
            channel = self._forwarded.get(topic)  # a pose subscribed for the frames may be served later
            if channel is not None and channel.has_sinks():
                channel.log(data, log_time=self._time_ns())
            if is_pose:
                self._on_pose(topic, data)

        return self.create_subscription(message_type, topic, on_message, qos, raw=True)

    # -- derived channels

    def _on_pose(self, topic: str, data: bytes) -> None:
        pose = cast(PoseStamped, deserialize_message(data, PoseStamped)).pose.position
        self.view.on_pose(topic.endswith('master_robot/tcp_pose'), (pose.x, pose.y, pose.z), self._time_ns())

    def _on_state(self, state: CellState) -> None:
        self.view.on_state(state, self._time_ns())

    def _on_record(self, record: HoleRecord) -> None:
        self.view.on_record(record, self._time_ns())

    def _refresh_scene(self) -> None:
        self.view.send_scene(self._time_ns())
        self.view.send_frames(self._time_ns())

    @staticmethod
    def _time_ns() -> int:
        return time.time_ns()

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    run_node(LiveViewNode, args)


if __name__ == '__main__':
    main()
