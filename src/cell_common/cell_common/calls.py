"""Blocking service and action calls for code that runs beside an executor, in another thread.

rclpy's futures complete in the executor's thread; a worker thread (a test, the orchestrator's
procedure) wants plain calls with a deadline instead. ``BlockingCalls`` gives those, for one node
whose executor spins elsewhere:

- every call is bounded and raises GraphTimeoutError naming what did not answer in time;
- an optional ``interrupted`` predicate is polled while waiting: when it turns true the call
  stops with CallInterruptedError (a running goal is canceled first);
- clients are kept per (type, name): a new client must first be discovered by its server, so on
  first use the call waits ``settle_s`` after "available" (the first reply can be lost otherwise);
- goals are sent from the executor's thread: rclpy's ActionClient registers a goal request only
  after sending it, so a response taken by the executor in between would be dropped; and the
  result of an accepted goal is asked for there too, as soon as the goal is accepted, not by one
  more trip to the executor from the caller's thread (two thread hand-overs per action, which on
  loaded cores cost a clamp or a pivot about a third of its wall time);
- a goal unanswered after ``goal_resend_s`` is sent again under the same goal id: a server that
  took the first one rejects the copy as a duplicate, and the goal is then found on the action's
  status topic and adopted (the response to a new client can be lost, like a service's); a goal
  whose request was lost is simply taken the second time, and never run twice;
- a call whose server dies while it waits ends at once with PeerLostError instead of running out
  its time: the server has left the graph (DDS missed its lease), or its action's status
  publisher is no longer the one that took the goal (a respawned server is a new process that
  knows nothing of the goal).
"""

from __future__ import annotations

import contextlib
import functools
import threading
import time
import uuid
import weakref
from collections.abc import Callable
from typing import Any

from action_msgs.msg import GoalStatusArray
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle
from rclpy.executors import Executor
from rclpy.node import Node
from unique_identifier_msgs.msg import UUID

from cell_common.errors import CellError, GraphTimeoutError

# Time for the far side of a new connection to discover us, s.
SETTLE_S = 0.5
POLL_PERIOD_S = 0.05
# Longest wait for the executor's thread to make a client, s.
CREATE_TIMEOUT_S = 10.0
# A goal with no response after this long is sent again (same goal id), s.
GOAL_RESEND_S = 5.0
# After a rejection: how long the goal's id is looked for on the status topic, s.
STATUS_WAIT_S = 2.0


class CallInterruptedError(CellError):
    """A call stopped because its ``interrupted`` predicate turned true."""


class PeerLostError(GraphTimeoutError):
    """The server of a call in flight died: the request or goal will never be answered."""


class _StatusKeepingClient(ActionClient):
    """An ActionClient that keeps the server's last status list, goals of other clients included."""

    latest_status: GoalStatusArray | None = None

    async def execute(self, taken_data: Any) -> None:
        if 'status' in taken_data:
            self.latest_status = taken_data['status']
        await super().execute(taken_data)

    def status_of(self, goal_id: bytes) -> Any:
        """The server's last GoalStatus of ``goal_id``, or None."""
        latest = self.latest_status
        for status in latest.status_list if latest is not None else ():
            if bytes(status.goal_info.goal_id.uuid) == goal_id:
                return status
        return None


class BlockingCalls:
    """Bounded blocking calls through ``node``, whose ``executor`` spins in another thread."""

    def __init__(self, node: Node, executor: Executor, *, settle_s: float = SETTLE_S,
                 goal_resend_s: float = GOAL_RESEND_S) -> None:
        self.node, self.executor, self.settle_s, self.goal_resend_s = node, executor, settle_s, goal_resend_s
        self._action_clients: dict[tuple[Any, str], _StatusKeepingClient] = {}
        self._service_clients: dict[tuple[Any, str], Any] = {}
        self._goal_servers: dict[int, tuple[tuple[Any, str], Callable[[], None]]] = {}  # by id(goal handle)
        self._results: dict[bytes, Any] = {}  # result futures asked for on acceptance, by goal id
        self._unsettled: set[tuple[Any, str]] = set()  # clients whose server was replaced
        self._lock = threading.Lock()

    def close(self) -> None:
        """Destroy the clients this object made."""
        with self._lock:
            for client in self._action_clients.values():
                client.destroy()
            for service_client in self._service_clients.values():
                self.node.destroy_client(service_client)
            self._action_clients.clear()
            self._service_clients.clear()

    def call(self, service_type: Any, name: str, request: Any, timeout_s: float = 10.0, *,
             interrupted: Callable[[], bool] | None = None, resend_after_s: float | None = None) -> Any:
        """Call a service and return its response, waiting at most ``timeout_s`` in all.

        With ``resend_after_s``, a request still unanswered after that long is sent again (only for
        requests that are safe to repeat, such as queries): a server may answer a new client before
        its response writer has matched the client's reader, and that answer is lost.
        """
        return self.send(service_type, name, request, timeout_s, interrupted=interrupted,
                         resend_after_s=resend_after_s)()

    def send(self, service_type: Any, name: str, request: Any, timeout_s: float = 10.0, *,
             interrupted: Callable[[], bool] | None = None,
             resend_after_s: float | None = None) -> Callable[[], Any]:
        """Send a request now; the returned ``wait()`` blocks until its response and returns it.

        For a caller with other work to do meanwhile: the request is on its way when this returns,
        and ``timeout_s`` bounds everything from now (the wait raises as ``call`` does).
        """
        key = (service_type, name)
        client, fresh = self._client(self._service_clients, key, lambda: self.node.create_client(service_type, name))
        deadline = time.monotonic() + timeout_s
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise GraphTimeoutError(f'service {name} is not available within {timeout_s:g} s')
        if fresh:
            time.sleep(self.settle_s)
        what = f'service {name} did not answer within {timeout_s:g} s'
        # The reply writer as DDS names it (rr/<service>Reply, Fast DDS and Cyclone DDS alike).
        alive = self._same_server(client.service_is_ready, 'rr' + self.node.resolve_service_name(name) + 'Reply',
                                  name, no_mangle=True)
        sent = (client.call_async(request), time.monotonic())

        def wait() -> Any:
            nonlocal sent
            while True:
                future, sent_at = sent
                attempt_end = deadline if resend_after_s is None else min(deadline, sent_at + resend_after_s)
                try:
                    return self.wait_future(future, attempt_end, what, interrupted, alive)
                except PeerLostError:
                    client.remove_pending_request(future)
                    self._unsettled.add(key)  # its successor must discover this client first
                    raise
                except GraphTimeoutError:
                    client.remove_pending_request(future)
                    if time.monotonic() >= deadline:
                        raise
                except CellError:
                    client.remove_pending_request(future)
                    raise
                sent = (client.call_async(request), time.monotonic())
        return wait

    def run_action(self, action_type: Any, name: str, goal: Any, timeout_s: float = 30.0, *,
                   feedback: list[Any] | None = None, interrupted: Callable[[], bool] | None = None) -> Any:
        """Send a goal, wait for its result (at most ``timeout_s`` in all) and return the result.

        Raises GraphTimeoutError if the server is absent, rejects the goal, or does not finish in
        time (the goal is then canceled).
        """
        deadline = time.monotonic() + timeout_s
        handle = self.send_goal(action_type, name, goal, timeout_s, feedback=feedback, interrupted=interrupted)
        return self.action_result(handle, max(deadline - time.monotonic(), 0.0), interrupted=interrupted)

    def send_goal(self, action_type: Any, name: str, goal: Any, timeout_s: float = 30.0, *,
                  feedback: list[Any] | None = None, interrupted: Callable[[], bool] | None = None) -> Any:
        """Send a goal and return its accepted goal handle (for ``action_result`` or ``cancel_goal``)."""
        key = (action_type, name)
        client, fresh = self._client(self._action_clients, key,
                                     lambda: _StatusKeepingClient(self.node, action_type, name))
        deadline = time.monotonic() + timeout_s
        if not client.wait_for_server(timeout_sec=timeout_s):
            raise GraphTimeoutError(f'action {name} is not available within {timeout_s:g} s')
        if fresh:
            time.sleep(self.settle_s)
        on_feedback = (lambda message: feedback.append(message.feedback)) if feedback is not None else None
        status_topic = self.node.resolve_topic_name(name) + '/_action/status'
        alive = self._same_server(client.server_is_ready, status_topic, name)
        goal_id = UUID(uuid=list(uuid.uuid4().bytes))
        what = f'action {name} did not answer the goal'
        sent: Any = None
        while True:
            sent = self.in_executor(functools.partial(self._send_goal_async, client, goal, on_feedback, goal_id, sent),
                                    deadline)
            try:
                handle = self.wait_future(sent, min(deadline, time.monotonic() + self.goal_resend_s), what,
                                          interrupted, alive)
                break
            except PeerLostError:
                self._unsettled.add(key)  # its successor must discover this client first
                raise
            except GraphTimeoutError:
                if time.monotonic() >= deadline:
                    raise
            self.node.get_logger().warning(f'action {name}: no response to goal {bytes(goal_id.uuid).hex()} '
                                           f'in {self.goal_resend_s:g} s: sending it again')
        if not handle.accepted:
            handle = self._adopt(client, goal_id, deadline)
            if handle is None:
                raise GraphTimeoutError(f'action {name} rejected the goal')
        self._goal_servers[id(handle)] = (key, self._same_server(client.server_is_ready, status_topic, name))
        return handle

    def _adopt(self, client: _StatusKeepingClient, goal_id: UUID, deadline: float) -> Any:
        """The handle of a goal the server took though its response was lost, or None if it did not.

        A copy of a goal the server holds is rejected as a duplicate; the goal is then on the
        action's status topic (published on acceptance, latched), and a handle made for its id asks
        for its result like any other.
        """
        key = bytes(goal_id.uuid)
        end = min(deadline, time.monotonic() + STATUS_WAIT_S)
        while (status := client.status_of(key)) is None and time.monotonic() < end:
            time.sleep(POLL_PERIOD_S)
        if status is None:
            return None

        def adopt() -> ClientGoalHandle:
            response = client._action_type.Impl.SendGoalService.Response(accepted=True,
                                                                         stamp=status.goal_info.stamp)
            handle = ClientGoalHandle(client, goal_id, response)
            client._goal_handles[key] = weakref.ref(handle)  # rclpy's own registry: status updates
            return handle
        self.node.get_logger().warning(f'goal {key.hex()}: its response was lost; found on the status topic')
        return self.in_executor(adopt, deadline)

    def _send_goal_async(self, client: ActionClient, goal: Any, on_feedback: Callable[[Any], None] | None,
                         goal_id: UUID, previous: Any = None) -> Any:
        """In the executor's thread: send the goal, and ask for its result once it is accepted.

        ``previous``, an unanswered request of the same goal, is dropped first (a late answer to it
        is then ignored, and rclpy never sees the goal accepted twice), unless its answer just came.
        """
        if previous is not None:
            if previous.done():
                return previous
            client._remove_pending_goal_request(previous)
        sent = client.send_goal_async(goal, feedback_callback=on_feedback, goal_uuid=goal_id)

        def ask_result(future: Any) -> None:  # run by the executor before the caller learns of it
            handle = future.result() if future.exception() is None else None
            if handle is not None and handle.accepted:
                with self._lock:
                    self._results[bytes(handle.goal_id.uuid)] = handle.get_result_async()

        sent.add_done_callback(ask_result)
        return sent

    def make_clients(self, services: list[tuple[Any, str]], actions: list[tuple[Any, str]], timeout_s: float) -> None:
        """Make the clients of these services and actions now, and let discovery match them together.

        Each client's first call otherwise waits for its own server and then ``settle_s``, one
        after the other (a campaign's nine servers: 5.7 s of its start). Here every server is
        waited for at once, within ``timeout_s``, and settled once; the calls then find settled
        clients. A server not there in time is left to the call's own wait.
        """
        def service_client(key: tuple[Any, str]) -> Any:
            return self._client(self._service_clients, key, lambda: self.node.create_client(*key))[0]

        def action_client(key: tuple[Any, str]) -> Any:
            return self._client(self._action_clients, key, lambda: _StatusKeepingClient(self.node, *key))[0]

        ready: dict[tuple[Any, str], Callable[[], bool]] = {}
        for key in services:
            ready[key] = service_client(key).service_is_ready
        for key in actions:
            ready[key] = action_client(key).server_is_ready
        deadline = time.monotonic() + timeout_s
        while not all(is_ready() for is_ready in ready.values()) and time.monotonic() < deadline:
            time.sleep(POLL_PERIOD_S)
        time.sleep(self.settle_s)
        with self._lock:  # not there yet: its first call waits and settles on its own
            self._unsettled.update(key for key, is_ready in ready.items() if not is_ready())

    def wait_for_action_server(self, action_type: Any, name: str, timeout_s: float) -> bool:
        """Wait (bounded) until an action's server is in the graph; False if it is not in time."""
        key = (action_type, name)
        client, _ = self._client(self._action_clients, key, lambda: _StatusKeepingClient(self.node, action_type, name),
                                 settle=False)
        return bool(client.wait_for_server(timeout_sec=timeout_s))

    def _client(self, clients: dict[tuple[Any, str], Any], key: tuple[Any, str], make: Callable[[], Any], *,
                settle: bool = True) -> tuple[Any, bool]:
        """The client of ``key`` (made in the executor's thread if new), and whether it is fresh.

        rclpy's executor can fail in its wait on an entity made in another thread meanwhile
        (rclpy#1589, #1455), so clients are made in a task of the executor (with a
        SingleThreadedExecutor, as the orchestrator and the graph probe spin, the thread that
        waits); outside the lock, which the executor's callbacks take too.
        """
        with self._lock:
            client = clients.get(key)
        if client is None:
            made = self.in_executor(make, time.monotonic() + CREATE_TIMEOUT_S)
            with self._lock:
                client = clients.setdefault(key, made)
            if client is not made:  # another thread made one first
                self.in_executor(lambda: self._destroy(made), time.monotonic() + CREATE_TIMEOUT_S)
            fresh = True
        else:
            fresh = False
        with self._lock:
            fresh = fresh or key in self._unsettled
            if settle:
                self._unsettled.discard(key)
        return client, fresh

    def _destroy(self, client: Any) -> None:
        if isinstance(client, ActionClient):
            client.destroy()
        else:
            self.node.destroy_client(client)

    def _same_server(self, ready: Callable[[], bool], topic: str, name: str, *,
                     no_mangle: bool = False) -> Callable[[], None]:
        """A check raising PeerLostError once the server of ``name`` is gone or replaced.

        A server is known by the writers of one of its topics (``topic``: an action's status, a
        service's replies); a respawned server has new ones even while DDS still lists the dead.
        """
        def writers() -> frozenset[bytes]:
            infos = self.node.get_publishers_info_by_topic(topic, no_mangle=no_mangle)
            return frozenset(bytes(info.endpoint_gid) for info in infos)

        first = writers()

        def check() -> None:
            if not ready() or (first and writers() != first):
                raise PeerLostError(f'the server of {name} died during the call (it left the graph or was '
                                    'restarted)')
        return check

    def action_result(self, handle: Any, timeout_s: float = 30.0, *,
                      interrupted: Callable[[], bool] | None = None) -> Any:
        """The result of an accepted goal; cancels the goal if it does not finish in time."""
        deadline = time.monotonic() + timeout_s
        key, alive = self._goal_servers.pop(id(handle), (None, None))
        asked = self._take_result(handle)
        try:
            # Not yet asked (its acceptance still in the executor's queue): there, after it, once.
            result = asked if asked is not None else self.in_executor(
                lambda: self._take_result(handle) or handle.get_result_async(), deadline)
            return self.wait_future(result, deadline, f'the action did not finish within {timeout_s:g} s',
                                    interrupted, alive).result
        except PeerLostError:
            if key is not None:
                self._unsettled.add(key)  # its successor must discover this client first
            raise  # nobody is left to cancel the goal
        except CellError:
            with contextlib.suppress(CellError):  # an executor that is gone took the goal's client with it
                self.in_executor(handle.cancel_goal_async, time.monotonic() + 2.0)
            raise

    def _take_result(self, handle: Any) -> Any:
        with self._lock:
            return self._results.pop(bytes(handle.goal_id.uuid), None)

    def cancel_goal(self, handle: Any, timeout_s: float = 10.0) -> Any:
        """Ask the server to cancel a goal; returns its CancelGoal response."""
        self._take_result(handle)  # the caller will not ask for the result now
        deadline = time.monotonic() + timeout_s
        future = self.in_executor(handle.cancel_goal_async, deadline)
        return self.wait_future(future, deadline, 'the action did not answer the cancel request')

    def in_executor(self, function: Callable[[], Any], deadline: float) -> Any:
        """Run ``function`` in the executor's thread and return what it returns."""
        task = self.executor.create_task(function)
        return self.wait_future(task, deadline, "the node's executor did not run a task")

    @staticmethod
    def wait_future(future: Any, deadline: float, what: str,
                    interrupted: Callable[[], bool] | None = None, alive: Callable[[], None] | None = None) -> Any:
        """The future's result; ``alive`` (polled) raises PeerLostError once nobody can answer it."""
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        polled = interrupted is not None or alive is not None
        while True:
            remaining = deadline - time.monotonic()
            if done.wait(max(min(remaining, POLL_PERIOD_S if polled else remaining), 0.0)):
                return future.result()
            if interrupted is not None and interrupted():
                raise CallInterruptedError(f'interrupted: {what.split(" did not", 1)[0]}')
            if alive is not None:
                alive()
            if time.monotonic() >= deadline:
                raise GraphTimeoutError(what)
