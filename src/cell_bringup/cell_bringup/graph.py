"""A probe of the ROS graph: what nodes, topics, services and actions exist, with bounded waits.

The probe owns an rclpy context (its own domain if asked), one hidden node and
an executor thread, so it can be used beside other rclpy code and closed
without touching it. Every wait takes a timeout and raises GraphTimeoutError
naming what did not appear.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any, TypeVar

import rclpy
from rclpy.action import get_action_server_names_and_types_by_node
from rclpy.context import Context
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions

from cell_bringup.errors import GraphTimeoutError
from cell_common.calls import BlockingCalls
from cell_common.executors import single_threaded_executor
from cell_common.qos import LATCHED_QOS

POLL_PERIOD_S = 0.05
T = TypeVar('T')


@dataclasses.dataclass(frozen=True)
class NodeInterfaces:
    """What one node offers and uses, as names -> type names."""

    publishers: dict[str, list[str]]
    subscriptions: dict[str, list[str]]
    services: dict[str, list[str]]
    action_servers: dict[str, list[str]]


def split_name(full_name: str) -> tuple[str, str]:
    """``/cell/camera`` -> (``camera``, ``/cell``)."""
    namespace, _, name = full_name.rpartition('/')
    return name, namespace or '/'


class GraphProbe:
    """A hidden rclpy node that looks at the graph."""

    def __init__(self, *, domain_id: int | None = None, name: str = 'cell_graph_probe') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        # A leading underscore hides the node from `ros2 node list`.
        self.node = rclpy.create_node(
            f'_{name}_{os.getpid()}', context=self.context, start_parameter_services=False)
        self._executor = single_threaded_executor(self.context)
        self._executor.add_node(self.node)
        self.calls = BlockingCalls(self.node, self._executor)
        self.spin_errors: list[str] = []  # tracebacks of callbacks that raised (see _spin)
        self._thread = threading.Thread(target=self._spin, name='graph probe', daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        # An exception out of one callback must not end the thread: every later wait of the
        # probe would then time out, naming the wrong thing. It is kept in spin_errors instead.
        while self.context.ok():
            try:
                self._executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 - kept and reported, see above
                if not self.context.ok():
                    return
                self.spin_errors.append(traceback.format_exc())
                print(f'graph probe: a callback failed:\n{self.spin_errors[-1]}', file=sys.stderr)

    def close(self) -> None:
        """Destroy the node, shut the context down and join the executor thread."""
        if not self.context.ok():
            return
        self.calls.close()
        self._executor.remove_node(self.node)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)
        self._executor.shutdown(timeout_sec=1.0)
        self.context.destroy()  # its DDS participant leaves now, not whenever the context is collected

    def __enter__(self) -> GraphProbe:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- what is there now ---------------------------------------------------------------
    def node_names(self) -> set[str]:
        """Fully qualified names of the visible nodes (the probe's own excluded)."""
        own = self.node.get_fully_qualified_name()
        names = {
            ('' if namespace == '/' else namespace) + '/' + name
            for name, namespace in self.node.get_node_names_and_namespaces()
        }
        return names - {own}

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def services(self) -> dict[str, list[str]]:
        return dict(self.node.get_service_names_and_types())

    def node_interfaces(self, full_name: str) -> NodeInterfaces:
        """Publishers, subscriptions, services and action servers of one node."""
        name, namespace = split_name(full_name)
        return NodeInterfaces(
            publishers=dict(self.node.get_publisher_names_and_types_by_node(name, namespace)),
            subscriptions=dict(self.node.get_subscriber_names_and_types_by_node(name, namespace)),
            services=dict(self.node.get_service_names_and_types_by_node(name, namespace)),
            action_servers=dict(get_action_server_names_and_types_by_node(self.node, name, namespace)),
        )

    # --- bounded waits -------------------------------------------------------------------
    @staticmethod
    def wait_until(condition: Callable[[], T], timeout_s: float, what: str) -> T:
        """Poll ``condition`` until it returns something truthy; raise GraphTimeoutError(what)."""
        deadline = time.monotonic() + timeout_s
        while True:
            value = condition()
            if value:
                return value
            if time.monotonic() >= deadline:
                raise GraphTimeoutError(f'{what} within {timeout_s:g} s')
            time.sleep(POLL_PERIOD_S)

    def wait_for_nodes(self, full_names: set[str] | list[str], timeout_s: float = 20.0) -> None:
        wanted = set(full_names)
        try:
            self.wait_until(lambda: wanted <= self.node_names(), timeout_s, 'nodes did not appear')
        except GraphTimeoutError as error:
            missing = sorted(wanted - self.node_names())
            raise GraphTimeoutError(f'{error}: {missing}') from None

    def wait_for_nodes_gone(self, full_names: set[str] | list[str], timeout_s: float = 20.0) -> None:
        wanted = set(full_names)
        self.wait_until(lambda: not wanted & self.node_names(), timeout_s,
                        f'nodes {sorted(wanted)} did not leave the graph')

    def wait_for_topic(self, name: str, type_name: str | None = None, timeout_s: float = 20.0) -> None:
        def present() -> bool:
            types = self.topics().get(name)
            return types is not None and (type_name is None or type_name in types)
        self.wait_until(present, timeout_s, f'topic {name} ({type_name or "any type"}) did not appear')

    def wait_for_service(self, name: str, timeout_s: float = 20.0) -> None:
        self.wait_until(lambda: name in self.services(), timeout_s, f'service {name} did not appear')

    def wait_for_action(self, name: str, timeout_s: float = 20.0) -> None:
        self.wait_until(lambda: f'{name}/_action/send_goal' in self.services(), timeout_s,
                        f'action {name} did not appear')

    # --- calls (see cell_common.calls) ------------------------------------------------------
    def call(self, service_type: Any, name: str, request: Any, timeout_s: float = 10.0, *,
             resend_after_s: float | None = None) -> Any:
        """Call a service and return its response, waiting at most ``timeout_s`` in all (a query may be
        sent again after ``resend_after_s``: see BlockingCalls.call)."""
        return self.calls.call(service_type, name, request, timeout_s, resend_after_s=resend_after_s)

    def run_action(self, action_type: Any, name: str, goal: Any, timeout_s: float = 30.0,
                   feedback: list[Any] | None = None) -> Any:
        """Send a goal, wait for its result (at most ``timeout_s`` in all) and return the result.

        Feedback messages are appended to ``feedback`` when given. Raises
        GraphTimeoutError if the server is absent, rejects the goal, or does
        not finish in time (the goal is then canceled).
        """
        return self.calls.run_action(action_type, name, goal, timeout_s, feedback=feedback)

    def send_goal(self, action_type: Any, name: str, goal: Any, timeout_s: float = 30.0,
                  feedback: list[Any] | None = None) -> Any:
        """Send a goal and return its accepted goal handle (for ``action_result`` or ``cancel_goal``)."""
        return self.calls.send_goal(action_type, name, goal, timeout_s, feedback=feedback)

    def action_result(self, handle: Any, timeout_s: float = 30.0) -> Any:
        """The result of an accepted goal; cancels the goal if it does not finish in time."""
        return self.calls.action_result(handle, timeout_s)

    def cancel_goal(self, handle: Any, timeout_s: float = 10.0) -> Any:
        """Ask the server to cancel a goal; returns its CancelGoal response."""
        return self.calls.cancel_goal(handle, timeout_s)

    def latest(self, message_type: Any, topic: str, timeout_s: float = 10.0,
               qos: QoSProfile = LATCHED_QOS) -> Any:
        """The first message received on ``topic`` (by default latched QoS: the last one published)."""
        received: list[Any] = []
        done = threading.Event()

        def on_message(message: Any) -> None:
            if not received:
                received.append(message)
                done.set()

        # Made and destroyed in the executor's thread, as BlockingCalls makes its clients (rclpy#1589).
        subscription = self.calls.in_executor(
            lambda: self.node.create_subscription(message_type, topic, on_message, qos), time.monotonic() + 10.0)
        try:
            if not done.wait(timeout_s):
                raise GraphTimeoutError(f'no message on {topic} within {timeout_s:g} s')
            return received[0]
        finally:
            self.calls.in_executor(lambda: self.node.destroy_subscription(subscription), time.monotonic() + 10.0)
