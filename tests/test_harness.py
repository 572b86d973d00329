"""The graph test harness itself: isolated domains, bounded waits, and crash reports."""

from __future__ import annotations

import os
import signal

import pytest
from cell_msgs.msg import RobotStatus

from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.testing import GraphHarness, reserve_domain_id


def test_parallel_sessions_get_different_domains(ros_domain: int) -> None:
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain)
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    with reserve_domain_id() as second, reserve_domain_id() as third:
        assert len({ros_domain, second, third}) == 3
        assert os.environ['ROS_DOMAIN_ID'] == str(third)
    assert os.environ['ROS_DOMAIN_ID'] == str(ros_domain)  # restored


def test_nodes_in_another_domain_are_not_seen(graph: GraphHarness, ros_domain: int) -> None:
    graph.start_node('gpr_service', 'gpr', namespace='/mine')
    with (reserve_domain_id() as other, GraphProbe(domain_id=other, name='other_domain') as outsider,
          pytest.raises(GraphTimeoutError)):
        outsider.wait_for_nodes({'/mine/gpr'}, timeout_s=2.0)
    assert '/mine/gpr' in graph.probe.node_names()


def test_waits_for_topics_services_and_actions(graph: GraphHarness) -> None:
    graph.start_node('cell_sim', 'master_robot', namespace='/w')
    graph.start_node('gpr_service', 'gpr', namespace='/w')
    graph.probe.wait_for_topic('/w/master_robot/status', 'cell_msgs/msg/RobotStatus', timeout_s=10.0)
    graph.probe.wait_for_service('/w/gpr/train', timeout_s=10.0)
    graph.probe.wait_for_action('/w/master_robot/clamp', timeout_s=10.0)
    for wait in (lambda: graph.probe.wait_for_topic('/w/absent', timeout_s=0.3),
                 lambda: graph.probe.wait_for_service('/w/absent', timeout_s=0.3),
                 lambda: graph.probe.wait_for_action('/w/absent', timeout_s=0.3),
                 lambda: graph.probe.latest(RobotStatus, '/w/absent', timeout_s=0.3)):
        with pytest.raises(GraphTimeoutError, match='/w/absent'):
            wait()


def test_a_crashed_node_is_reported_with_its_output(probe: GraphProbe) -> None:
    harness = GraphHarness(probe)
    process = harness.start_node('gpr_service', 'gpr', namespace='/crash')
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout_s=10.0)
    problems = harness.close()
    assert len(problems) == 1
    assert '/crash/gpr' in problems[0] and f'exit code {-signal.SIGKILL}' in problems[0]
    assert not process.running


def test_a_query_is_sent_again_when_its_answer_does_not_come(probe: GraphProbe, ros_domain: int) -> None:
    import threading  # noqa: PLC0415
    import time  # noqa: PLC0415

    import rclpy  # noqa: PLC0415
    from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: PLC0415
    from rclpy.executors import MultiThreadedExecutor  # noqa: PLC0415
    from std_srvs.srv import Trigger  # noqa: PLC0415

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    node = rclpy.create_node('slow_first_answer', context=context)
    started: list[int] = []
    finished: list[int] = []
    release = threading.Event()  # holds the first request of each round, as good as lost for the caller

    def answer(_: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        started.append(len(started) + 1)
        number = started[-1]
        if number in (1, 3):
            release.wait(6.0)
        response.success, response.message = True, f'answer {number}'
        finished.append(number)
        return response

    node.create_service(Trigger, '/slow/query', answer, callback_group=ReentrantCallbackGroup())
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        began = time.monotonic()
        response = probe.call(Trigger, '/slow/query', Trigger.Request(), timeout_s=10.0, resend_after_s=1.0)
        assert response.message == 'answer 2' and time.monotonic() - began < 5.0
        release.set()
        probe.wait_until(lambda: len(finished) == 2, 5.0, 'the held answer')
        release.clear()
        with pytest.raises(GraphTimeoutError, match='did not answer within 2 s'):
            probe.call(Trigger, '/slow/query', Trigger.Request(), timeout_s=2.0)  # no resend: waits, then says so
    finally:
        release.set()
        probe.wait_until(lambda: len(finished) == len(started), 5.0, 'every answer')
        executor.shutdown()
        spinner.join(timeout=10.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
