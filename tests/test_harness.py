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
