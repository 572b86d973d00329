"""cell_common.executors: the cheaper wait delivers what rclpy's executors do, in the same order."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import pytest
import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import String
from std_srvs.srv import Trigger

from cell_common.executors import (
    EXECUTOR_VARIABLE,
    FastMultiThreadedExecutor,
    FastSingleThreadedExecutor,
    multi_threaded_executor,
    single_threaded_executor,
)
from cell_common.node_main import threaded_executor


@pytest.fixture
def context(ros_domain: int) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    yield context
    rclpy.try_shutdown(context=context)


def _wait_until(done: Callable[[], bool], executor: Executor, timeout_s: float = 10.0) -> None:
    give_up = time.monotonic() + timeout_s
    while not done():
        assert time.monotonic() < give_up, 'timed out'
        executor.spin_once(timeout_sec=0.05)


def _callback_order(context: Context, make_executor: Callable[..., Executor]) -> list[str]:
    """Messages on three topics, a service request and a guard condition, all ready before the
    executor first waits: the order in which their callbacks run."""
    node = Node('order', context=context, start_parameter_services=False)
    caller = Node('order_caller', context=context, start_parameter_services=False)  # not spun
    executor = make_executor(context=context)
    executor.add_node(node)
    order: list[str] = []
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for name in ('a', 'b', 'c'):
        node.create_subscription(String, f'order_{name}', lambda msg, n=name: order.append(f'{n}:{msg.data}'), qos)
    node.create_service(Trigger, 'order_srv', lambda _req, resp: (order.append('service'), resp)[1])
    client = caller.create_client(Trigger, 'order_srv')
    guard = node.create_guard_condition(lambda: order.append('guard'))
    publishers = {name: node.create_publisher(String, f'order_{name}', qos) for name in ('c', 'a', 'b')}
    try:
        _wait_until(lambda: all(p.get_subscription_count() for p in publishers.values())
                    and client.service_is_ready(), executor)
        for i in range(3):
            for publisher in publishers.values():
                publisher.publish(String(data=str(i)))
        client.call_async(Trigger.Request())
        guard.trigger()
        time.sleep(0.5)  # everything delivered to the node's queues before the first wait
        _wait_until(lambda: len(order) == 11, executor)
        return order
    finally:
        executor.shutdown()
        node.destroy_node()
        caller.destroy_node()


def test_ready_callbacks_run_in_the_order_rclpy_runs_them(context: Context) -> None:
    ours = _callback_order(context, FastSingleThreadedExecutor)
    theirs = _callback_order(context, SingleThreadedExecutor)
    assert sorted(ours) == sorted(theirs)
    assert ours == theirs


def test_entities_made_and_destroyed_while_spinning(context: Context) -> None:
    node = Node('changing', context=context, start_parameter_services=False)
    executor = FastSingleThreadedExecutor(context=context)
    executor.add_node(node)
    got: dict[str, list[str]] = {'first': [], 'second': []}
    first = node.create_subscription(String, 'changing', lambda m: got['first'].append(m.data), 10)
    publisher = node.create_publisher(String, 'changing', 10)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        give_up = time.monotonic() + 10.0
        while publisher.get_subscription_count() < 1 and time.monotonic() < give_up:
            time.sleep(0.01)
        publisher.publish(String(data='1'))
        # A subscription made while the executor waits: it wakes and waits on it too.
        node.create_subscription(String, 'changing', lambda m: got['second'].append(m.data), 10)
        while publisher.get_subscription_count() < 2 and time.monotonic() < give_up:
            time.sleep(0.01)
        publisher.publish(String(data='2'))
        while len(got['second']) < 1 and time.monotonic() < give_up:
            time.sleep(0.01)
        node.destroy_subscription(first)
        publisher.publish(String(data='3'))
        while len(got['second']) < 2 and time.monotonic() < give_up:
            time.sleep(0.01)
        time.sleep(0.2)
    finally:
        executor.shutdown()
        spinner.join(timeout=5.0)
        node.destroy_node()
    assert not spinner.is_alive()
    assert got == {'first': ['1', '2'], 'second': ['2', '3']}


@pytest.mark.parametrize('group_type', [MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup])
def test_callback_groups_keep_their_meaning_with_threads(context: Context, group_type: type) -> None:
    node = Node('groups', context=context, start_parameter_services=False)
    executor = threaded_executor(num_threads=4, context=context)
    assert isinstance(executor, FastMultiThreadedExecutor) and isinstance(executor, MultiThreadedExecutor)
    executor.add_node(node)
    group = group_type()
    lock = threading.Lock()
    running, most, calls = [0], [0], [0]

    def busy() -> None:
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
            calls[0] += 1
        time.sleep(0.03)
        with lock:
            running[0] -= 1

    for _ in range(3):
        node.create_timer(0.01, busy, callback_group=group)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    time.sleep(1.0)
    executor.shutdown()
    spinner.join(timeout=5.0)
    node.destroy_node()
    assert calls[0] > 10
    if group_type is MutuallyExclusiveCallbackGroup:
        assert most[0] == 1
    else:
        assert most[0] >= 3


def test_qos_events_still_reach_their_callback(context: Context) -> None:
    node = Node('events', context=context, start_parameter_services=False)
    executor = FastSingleThreadedExecutor(context=context)
    executor.add_node(node)
    events: list[object] = []
    node.create_subscription(
        String, 'events', lambda _m: None, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
        event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    node.create_publisher(String, 'events', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        _wait_until(lambda: bool(events), executor)
    finally:
        executor.shutdown()
        node.destroy_node()
    assert events[0].total_count >= 1  # type: ignore[attr-defined]


def test_a_timeout_with_nothing_ready(context: Context) -> None:
    node = Node('idle', context=context, start_parameter_services=False)
    executor = FastSingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        started = time.monotonic()
        executor.spin_once(timeout_sec=0.2)
        waited = time.monotonic() - started
        future = rclpy.task.Future()
        node.create_timer(0.1, lambda: future.set_result('timer'))
        executor.spin_until_future_complete(future, timeout_sec=5.0)
    finally:
        executor.shutdown()
        node.destroy_node()
    assert 0.19 <= waited < 1.0
    assert future.result() == 'timer'


def test_cell_executor_chooses_rclpy_s_own(context: Context, monkeypatch: pytest.MonkeyPatch) -> None:
    assert type(single_threaded_executor(context)) is FastSingleThreadedExecutor
    monkeypatch.setenv(EXECUTOR_VARIABLE, 'rclpy')
    assert type(single_threaded_executor(context)) is SingleThreadedExecutor
    assert type(multi_threaded_executor(2, context)) is MultiThreadedExecutor
    monkeypatch.setenv(EXECUTOR_VARIABLE, 'events')
    with pytest.raises(ValueError, match=r'CELL_EXECUTOR=.events.: give "fast"'):
        single_threaded_executor(context)


def test_nodes_added_and_removed(context: Context) -> None:
    executor = FastSingleThreadedExecutor(context=context)
    node = Node('coming_and_going', context=context, start_parameter_services=False)
    try:
        executor.spin_once(timeout_sec=0.05)  # no node at all
        ticks: list[int] = []
        node.create_timer(0.01, lambda: ticks.append(1))
        executor.add_node(node)
        _wait_until(lambda: len(ticks) >= 3, executor)
        executor.remove_node(node)
        executor.spin_once(timeout_sec=0.05)
        assert executor._node_entities == {}  # what the removed node held is let go
        seen = len(ticks)
        executor.spin_once(timeout_sec=0.1)
        assert len(ticks) == seen
    finally:
        executor.shutdown()
        node.destroy_node()
