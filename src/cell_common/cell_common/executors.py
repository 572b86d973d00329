"""rclpy's executors with a cheaper wait: the same callbacks, in the same order, for less CPU.

rclpy's ``Executor._wait_for_ready_callbacks`` (Jazzy, 7.1) rebuilds its wait set at every
wake-up in Python: it filters every entity of every node through its callback group, enters
each handle through a ``contextlib.ExitStack``, asks every waitable for its entity count, adds
each to a new wait set, and afterwards walks every entity again, reading each handle's pointer,
to find the one or two that are ready. A profile of a one-panel campaign at ``--rtf max``
(py-spy, samples holding the GIL, every node) put 55 % of the cell's Python time there: a node
wakes some hundred times a hole (its messages, /clock, its action and service traffic) and has
20 to 80 entities, half of them QoS event handlers that fire only on a QoS mismatch.

:class:`FastWaitMixin` overrides that one method and keeps its contract: tasks in progress
first; an entity whose callback group cannot run it now, or whose callback is already taken,
stays out of the wait set; ready entities yield handlers node by node in rclpy's order
(waitables, timers, subscriptions, guard conditions, clients, services); a guard condition
triggered but not yet handled is triggered again; a timeout raises ``TimeoutException``.
What changes:

- each node's entities, with their handles' pointers, are listed once and listed again only
  when the node's entity lists change (rclpy wakes the executor when they do);
- a callback group's state is read once per wake-up, not once per entity;
- handles are entered and exited in a plain loop (an entered handle cannot be destroyed while
  the wait uses it, as with rclpy's ExitStack); after the wait only kinds with a ready entity
  are walked;
- QoS event handlers (``rclpy.event_handler.EventHandler``: incompatible QoS or type, the
  only events the cell registers) are in the wait set at most every ``EVENTS_EVERY_S`` of wall
  time, and a wait without them ends by then: such a warning comes up to a second late.

:class:`FastSingleThreadedExecutor` also leaves out the two wake-ups of rclpy's handler (see
its doc). Anything the fast path does not know (a callback group type of its own, a waitable
other than an event handler) goes through rclpy's own calls. rclpy is pinned
(requirements.txt) and the private attributes used here are that version's; every node, the
recorder and the graph probe spin these executors, so the whole test suite runs on them, and
``tests/test_executors_graph.py`` holds them to rclpy's order. ``CELL_EXECUTOR=rclpy`` in the
environment gives rclpy's own executors instead (``bench/campaign_bench.py`` runs both).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Generator
from typing import Any

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.event_handler import EventHandler
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (
    ConditionReachedException,
    ExternalShutdownException,
    MultiThreadedExecutor,
    ShutdownException,
    SingleThreadedExecutor,
    TimeoutException,
    TimeoutObject,
    timeout_sec_to_nsec,
)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.task import Task
from rclpy.timer import Timer

# Set to "rclpy" (in the environment of `cell run`, `cell launch` or a node) for rclpy's own executors.
EXECUTOR_VARIABLE = 'CELL_EXECUTOR'
# How often, at most, a wait includes the nodes' QoS event handlers, s (wall time).
EVENTS_EVERY_S = 1.0


class _NodeEntities:
    """A node's entities as the wait needs them, listed again when the node's lists change."""

    __slots__ = ('clients', 'events', 'guards', 'key', 'services', 'subscriptions', 'timers', 'waitables')

    def __init__(self, node: Node, key: tuple[int, ...]) -> None:
        self.key = key
        # (entity, its handle, the handle's pointer); a pointer stays the handle's until it is destroyed
        self.timers = [(e, e.handle, e.handle.pointer) for e in node._timers]
        self.subscriptions = [(e, e.handle, e.handle.pointer) for e in node._subscriptions]
        self.clients = [(e, e.handle, e.handle.pointer) for e in node._clients]
        self.services = [(e, e.handle, e.handle.pointer) for e in node._services]
        self.guards = list(node._guards)
        waitables = list(node.waitables)
        # An event handler's rcl event, private to it: (handler, event handle).
        self.events = [(w, w._EventHandler__event) for w in waitables if type(w) is EventHandler]  # type: ignore[attr-defined]
        self.waitables = [w for w in waitables if type(w) is not EventHandler]


def _runnable(entity: Any, groups: dict[int, bool]) -> bool:
    """rclpy's ``Executor.can_execute``, with each mutually exclusive group's state read once."""
    if entity._executor_event:
        return False
    group = entity.callback_group
    kind = type(group)
    if kind is ReentrantCallbackGroup:
        return True
    if kind is MutuallyExclusiveCallbackGroup:
        free = groups.get(id(group))
        if free is None:
            free = groups[id(group)] = group._active_entity is None
        return free
    return bool(group.can_execute(entity))


def _entities_key(node: Node) -> tuple[int, ...]:
    return (*map(id, node._timers), -1, *map(id, node._subscriptions), -1, *map(id, node._clients), -1,
            *map(id, node._services), -1, *map(id, node._guards), -1, *map(id, node.waitables))


class FastWaitMixin:
    """``_wait_for_ready_callbacks`` of rclpy's Executor, with the bookkeeping made cheap (see module)."""

    _node_entities: dict[int, _NodeEntities]
    _events_due: float

    def _entities_of(self, node: Node) -> _NodeEntities:
        cache = self.__dict__.setdefault('_node_entities', {})
        key = _entities_key(node)
        entry = cache.get(id(node))
        if entry is None or entry.key != key:
            entry = cache[id(node)] = _NodeEntities(node, key)
        return entry

    def _wait_for_ready_callbacks(  # noqa: PLR0912, PLR0915 - rclpy's one method, kept whole
        self,
        timeout_sec: float | TimeoutObject | None = None,
        nodes: list[Node] | None = None,
        condition: Callable[[], bool] = lambda: False,
    ) -> Generator[tuple[Any, Any, Node], None, None]:
        executor: Any = self
        timeout_timer = None
        timeout_nsec = timeout_sec_to_nsec(
            timeout_sec.timeout if isinstance(timeout_sec, TimeoutObject) else timeout_sec)
        if timeout_nsec > 0:
            timeout_timer = Timer(None, None, timeout_nsec, executor._clock, context=executor._context)  # type: ignore[arg-type]

        yielded_work = False
        while not yielded_work and not executor._is_shutdown and not condition():
            nodes_to_use = nodes if nodes is not None else executor.get_nodes()

            # Tasks in progress first, as rclpy does.
            with executor._tasks_lock:
                tasks = list(executor._tasks)
            if tasks:
                for task, entity, node in reversed(tasks):
                    if (not task.executing() and not task.done() and
                            (node is None or node in nodes_to_use)):
                        yielded_work = True
                        yield task, entity, node
                with executor._tasks_lock:
                    executor._tasks = [t for t in executor._tasks if not t[0].done() and not t[0].cancelled()]

            groups: dict[int, bool] = {}  # callback group -> free, read once per wake-up
            listed = [(node, self._entities_of(node)) for node in nodes_to_use]
            cache = self.__dict__.get('_node_entities', {})
            if len(cache) > len(listed):  # a node was removed: drop what it held
                kept = {id(node) for node in nodes_to_use}
                self._node_entities = {k: v for k, v in cache.items() if k in kept}
            # QoS events (see the module doc) at most every EVENTS_EVERY_S; a wait without them
            # ends by then, so that an idle node still looks at them.
            now = time.monotonic()
            with_events = timeout_nsec == 0 or now >= self.__dict__.get('_events_due', 0.0)
            if with_events:
                self._events_due = now + EVENTS_EVERY_S
                wait_nsec = timeout_nsec
            else:
                left_nsec = max(int((self._events_due - now) * 1e9), 0)
                wait_nsec = left_nsec if timeout_nsec < 0 else min(timeout_nsec, left_nsec)
            entered: list[Any] = []
            try:
                subscriptions: list[Any] = []
                timers: list[Any] = []
                clients: list[Any] = []
                services: list[Any] = []
                guards: list[Any] = []
                events: list[Any] = []
                waitables: list[Any] = []
                extra = None
                for _, entry in listed:
                    for group_list, out in ((entry.subscriptions, subscriptions), (entry.timers, timers),
                                            (entry.clients, clients), (entry.services, services)):
                        for entity, handle, _pointer in group_list:
                            if _runnable(entity, groups):
                                try:
                                    handle.__enter__()
                                except InvalidHandle:
                                    continue
                                entered.append(handle)
                                out.append(handle)
                    for gc in entry.guards:
                        if _runnable(gc, groups):
                            if gc._executor_triggered:
                                gc.trigger()  # triggered but not handled: wake again for it
                            guards.append(gc)
                    for handler, event in (entry.events if with_events else ()):
                        if _runnable(handler, groups):
                            try:
                                event.__enter__()
                            except InvalidHandle:
                                continue
                            entered.append(event)
                            events.append((handler, event))
                    for waitable in entry.waitables:
                        if _runnable(waitable, groups):
                            try:
                                waitable.__enter__()
                            except InvalidHandle:
                                continue
                            entered.append(waitable)
                            waitables.append(waitable)
                            count = waitable.get_num_entities()
                            extra = count if extra is None else extra + count
                if timeout_timer is not None:
                    timeout_timer.handle.__enter__()
                    entered.append(timeout_timer.handle)
                    timers.append(timeout_timer.handle)
                guard_handles = []
                for gc in (*guards, executor._guard, executor._sigint_gc):
                    try:
                        gc.handle.__enter__()
                    except InvalidHandle:
                        continue
                    entered.append(gc.handle)
                    guard_handles.append(gc.handle)
                executor._context.handle.__enter__()
                entered.append(executor._context.handle)

                wait_set = _rclpy.WaitSet(
                    len(subscriptions) + (extra.num_subscriptions if extra else 0),
                    len(guard_handles) + (extra.num_guard_conditions if extra else 0),
                    len(timers) + (extra.num_timers if extra else 0),
                    len(clients) + (extra.num_clients if extra else 0),
                    len(services) + (extra.num_services if extra else 0),
                    len(events) + (extra.num_events if extra else 0),
                    executor._context.handle)
                wait_set.clear_entities()
                for handle in subscriptions:
                    wait_set.add_subscription(handle)
                for handle in clients:
                    wait_set.add_client(handle)
                for handle in services:
                    wait_set.add_service(handle)
                for handle in timers:
                    wait_set.add_timer(handle)
                for handle in guard_handles:
                    wait_set.add_guard_condition(handle)
                for handler, event in events:
                    handler._event_index = wait_set.add_event(event)
                for waitable in waitables:
                    waitable.add_to_wait_set(wait_set)

                wait_set.wait(wait_nsec)
                if executor._is_shutdown:
                    raise ShutdownException()
                if not executor._context.ok():
                    raise ExternalShutdownException()

                subs_ready = set(wait_set.get_ready_entities('subscription'))
                guards_ready = set(wait_set.get_ready_entities('guard_condition'))
                timers_ready = set(wait_set.get_ready_entities('timer'))
                clients_ready = set(wait_set.get_ready_entities('client'))
                services_ready = set(wait_set.get_ready_entities('service'))

                # Guards are auto-taken: mark them before yielding.
                if guards_ready:
                    for gc in guards:
                        if gc.handle.pointer in guards_ready:
                            gc._executor_triggered = True

                # Waitables while the wait set lives, in the node's order, as rclpy does.
                ready_waitables = {id(w) for w in waitables if w.is_ready(wait_set)}
                for handler, _event in events:
                    if wait_set.is_ready('event', handler._event_index):
                        handler._ready_to_take_data = True
                    if handler._ready_to_take_data:
                        ready_waitables.add(id(handler))
                if ready_waitables:
                    for node, _entry in listed:
                        for wt in node.waitables:
                            if id(wt) in ready_waitables and wt.callback_group.can_execute(wt):
                                yielded_work = True
                                yield executor._make_handler(wt, node, executor._take_waitable), wt, node
            finally:
                for handle in reversed(entered):
                    handle.__exit__(None, None, None)

            # Ready entities, node by node in rclpy's order.
            for node, entry in listed:
                if timers_ready:
                    for tmr, handle, pointer in entry.timers:
                        if (pointer in timers_ready and handle.is_timer_ready() and
                                tmr.callback_group.can_execute(tmr)):
                            yielded_work = True
                            yield executor._make_handler(tmr, node, executor._take_timer), tmr, node
                if subs_ready:
                    for sub, _handle, pointer in entry.subscriptions:
                        if pointer in subs_ready and sub.callback_group.can_execute(sub):
                            yielded_work = True
                            yield executor._make_handler(sub, node, executor._take_subscription), sub, node
                for gc in entry.guards:
                    if gc._executor_triggered and gc.callback_group.can_execute(gc):
                        yielded_work = True
                        yield executor._make_handler(gc, node, executor._take_guard_condition), gc, node
                if clients_ready:
                    for client, _handle, pointer in entry.clients:
                        if pointer in clients_ready and client.callback_group.can_execute(client):
                            yielded_work = True
                            yield executor._make_handler(client, node, executor._take_client), client, node
                if services_ready:
                    for srv, _handle, pointer in entry.services:
                        if pointer in services_ready and srv.callback_group.can_execute(srv):
                            yielded_work = True
                            yield executor._make_handler(srv, node, executor._take_service), srv, node

            if timeout_nsec == 0 or (timeout_timer is not None and
                                     timeout_timer.handle.pointer in timers_ready):
                raise TimeoutException()
        if executor._is_shutdown:
            raise ShutdownException()
        if condition():
            raise ConditionReachedException()


class FastSingleThreadedExecutor(FastWaitMixin, SingleThreadedExecutor):
    """rclpy's SingleThreadedExecutor with the cheaper wait, and without the handlers' own wake-ups.

    rclpy's handler triggers the executor's guard condition after it takes its entity's data and
    again when the callback ends, so that a wait already in progress in another thread adds the
    entity (or its callback group) back. With one thread the handler runs before the next wait
    is built, which sees both changes anyway; the triggers only made that next wait return at
    once with nothing to do and be built again: two wait sets per callback instead of one. This
    ``_make_handler`` is rclpy's (7.1) with those two triggers left out; ``wake``,
    ``create_task`` and everything else still trigger the guard.
    """

    def _make_handler(self, entity: Any, node: Node, take_from_wait_list: Callable[[Any], Any]) -> Task:
        entity._executor_event = True  # not added back to the wait list until taken

        async def handler(entity: Any, is_shutdown: bool, work_tracker: Any) -> None:
            if is_shutdown or not entity.callback_group.beginning_execution(entity):
                entity._executor_event = False
                return
            with work_tracker:
                call_coroutine = take_from_wait_list(entity)
                entity._executor_event = False
                try:
                    if call_coroutine is not None:
                        await call_coroutine()
                finally:
                    entity.callback_group.ending_execution(entity)

        task = Task(handler, (entity, self._is_shutdown, self._work_tracker), executor=self)
        with self._tasks_lock:
            self._tasks.append((task, entity, node))
        return task


class FastMultiThreadedExecutor(FastWaitMixin, MultiThreadedExecutor):
    """rclpy's MultiThreadedExecutor with the cheaper wait (module doc)."""





def single_threaded_executor(context: Context | None = None) -> SingleThreadedExecutor:
    """The cell's single-threaded executor: ours, or rclpy's own with ``CELL_EXECUTOR=rclpy``."""
    return (SingleThreadedExecutor if _rclpy_chosen() else FastSingleThreadedExecutor)(context=context)


def multi_threaded_executor(num_threads: int | None = None,
                            context: Context | None = None) -> MultiThreadedExecutor:
    """The cell's multi-threaded executor: ours, or rclpy's own with ``CELL_EXECUTOR=rclpy``."""
    kind = MultiThreadedExecutor if _rclpy_chosen() else FastMultiThreadedExecutor
    return kind(num_threads=num_threads, context=context)


def _rclpy_chosen() -> bool:
    choice = os.environ.get(EXECUTOR_VARIABLE, 'fast')
    if choice not in ('fast', 'rclpy'):
        raise ValueError(f'{EXECUTOR_VARIABLE}={choice!r}: give "fast" (the default) or "rclpy"')
    return choice == 'rclpy'
