"""cell_common.calls.BlockingCalls: many new clients discover their servers together; a request sent
now is answered later."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from cell_bringup.graph import GraphProbe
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
