"""cell_common.calls.BlockingCalls: many new clients discover their servers together; a request sent
now is answered later; a goal whose request or response is lost is sent again and run once."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
from cell_msgs.action import Clamp
from rclpy.action import ActionServer, GoalResponse
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

import cell_common.calls
from cell_bringup.graph import GraphProbe
from cell_common.errors import GraphTimeoutError
from cell_common.executors import single_threaded_executor

SERVICES = ('calls_a', 'calls_b', 'calls_c')
SLOW_S = 1.0  # how long calls_slow takes to answer, s


@pytest.fixture
def servers(ros_domain: int) -> Iterator[list[str]]:
    """Trigger services in a process-local node of the test's domain, answering 'name'."""
    context = Context()
    rclpy.init(context=context, domain_id=ros_domain, signal_handler_options=SignalHandlerOptions.NO)
    node = Node('calls_servers', context=context, start_parameter_services=False)
    for name in SERVICES:
        node.create_service(Trigger, name, lambda _req, resp, n=name: (setattr(resp, 'message', n), resp)[1])

    def slow(_request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        time.sleep(SLOW_S)
        response.message = 'slow'
        return response
    node.create_service(Trigger, 'calls_slow', slow)
    executor = single_threaded_executor(context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    yield list(SERVICES)
    executor.shutdown()
    spinner.join(timeout=5.0)
    node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_clients_made_together_settle_once_and_answer(probe: GraphProbe, servers: list[str]) -> None:
    calls = probe.calls
    began = time.monotonic()
    calls.make_clients([(Trigger, name) for name in [*servers, 'calls_absent']], [], timeout_s=2.0)
    together = time.monotonic() - began
    # Every server waited for at once: the absent one's 2 s and one settle, not a settle each.
    assert together < 2.0 + calls.settle_s + 1.0, together
    for name in servers:
        began = time.monotonic()
        assert calls.call(Trigger, name, Trigger.Request(), timeout_s=5.0).message == name
        assert time.monotonic() - began < calls.settle_s, 'a settled client slept again'
    # The one not there is left unsettled: its first call waits for it and settles then.
    assert (Trigger, 'calls_absent') in calls._unsettled


def test_a_sent_request_goes_out_at_once_and_is_answered_when_waited_for(probe: GraphProbe,
                                                                        servers: list[str]) -> None:
    calls = probe.calls
    calls.call(Trigger, 'calls_slow', Trigger.Request(), timeout_s=10.0)  # a settled client
    began = time.monotonic()
    wait = calls.send(Trigger, 'calls_slow', Trigger.Request(), timeout_s=10.0)
    sent_s = time.monotonic() - began
    assert sent_s < SLOW_S / 2, f'send waited {sent_s:.2f} s for the answer'
    time.sleep(SLOW_S)  # other work meanwhile: the server answers during it
    assert wait().message == 'slow'
    assert time.monotonic() - began < 2 * SLOW_S, 'the request went out only at the wait'


class _Clamps:
    """Clamp action servers in a process-local node: 'calls_clamp' runs every goal it accepts (and
    counts them), 'calls_refuse' rejects every goal; ``drop_goal_requests`` loses requests."""

    def __init__(self, domain_id: int) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node('calls_clamps', context=self.context, start_parameter_services=False)
        self.goals_seen = self.goals_run = self.drop_goal_requests = 0
        self.server = ActionServer(self.node, Clamp, 'calls_clamp', self._run, goal_callback=self._goal)
        self.refusing = ActionServer(self.node, Clamp, 'calls_refuse', self._run,
                                     goal_callback=lambda _goal: GoalResponse.REJECT)
        execute = self.server.execute

        async def lossy(taken_data: dict) -> None:  # DDS losing a request: the server never sees it
            if 'goal' in taken_data and self.drop_goal_requests:
                self.drop_goal_requests -= 1
                del taken_data['goal']
            await execute(taken_data)
        self.server.execute = lossy  # type: ignore[method-assign]
        self.executor = single_threaded_executor(self.context)
        self.executor.add_node(self.node)
        self.spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self.spinner.start()

    def _goal(self, _goal: Clamp.Goal) -> GoalResponse:
        self.goals_seen += 1
        return GoalResponse.ACCEPT

    def _run(self, handle: object) -> Clamp.Result:
        self.goals_run += 1
        handle.succeed()  # type: ignore[attr-defined]
        return Clamp.Result(success=True, message=f'clamp {self.goals_run}')

    def close(self) -> None:
        self.executor.shutdown()
        self.spinner.join(timeout=5.0)
        self.server.destroy()
        self.refusing.destroy()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def clamps(ros_domain: int) -> Iterator[_Clamps]:
    servers = _Clamps(ros_domain)
    yield servers
    servers.close()


def _lose_goal_responses(probe: GraphProbe, name: str, count: int) -> None:
    """The probe's client of ``name`` loses its next ``count`` goal responses (as DDS can, to a new client)."""
    calls = probe.calls
    client = calls._client(calls._action_clients, (Clamp, name),
                           lambda: cell_common.calls._StatusKeepingClient(probe.node, Clamp, name))[0]
    execute = client.execute
    left = [count]

    async def lossy(taken_data: dict) -> None:
        if 'goal' in taken_data and left[0]:
            left[0] -= 1
            del taken_data['goal']
        await execute(taken_data)
    client.execute = lossy  # type: ignore[method-assign]


def test_a_goal_whose_response_is_lost_is_found_on_the_status_topic_and_run_once(
        probe: GraphProbe, clamps: _Clamps) -> None:
    probe.calls.goal_resend_s = 0.5
    _lose_goal_responses(probe, 'calls_clamp', 1)
    began = time.monotonic()
    result = probe.run_action(Clamp, 'calls_clamp', Clamp.Goal(clamp=True), timeout_s=10.0)
    assert result.success and result.message == 'clamp 1'
    assert clamps.goals_run == 1 and clamps.goals_seen == 1  # the copy was rejected as a duplicate
    assert time.monotonic() - began < 5.0


def test_a_goal_whose_request_is_lost_is_sent_again_and_run_once(probe: GraphProbe, clamps: _Clamps) -> None:
    probe.calls.goal_resend_s = 0.5
    clamps.drop_goal_requests = 2
    result = probe.run_action(Clamp, 'calls_clamp', Clamp.Goal(clamp=True), timeout_s=10.0)
    assert result.success and clamps.goals_run == 1 and clamps.goals_seen == 1


def test_a_rejected_goal_is_rejected_not_adopted(probe: GraphProbe, clamps: _Clamps) -> None:
    began = time.monotonic()
    with pytest.raises(GraphTimeoutError, match='rejected the goal'):
        probe.run_action(Clamp, 'calls_refuse', Clamp.Goal(clamp=True), timeout_s=10.0)
    assert time.monotonic() - began < 10.0
    assert clamps.goals_run == 0
