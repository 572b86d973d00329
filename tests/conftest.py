"""Fixtures of the graph tests: an isolated ROS domain, a probe and a harness per test."""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator

import pytest

from cell_bringup.graph import GraphProbe
from cell_bringup.testing import GraphHarness, reserve_domain_id


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption('--screenshot-dir', default='', help="where the browser test saves the report's screenshot "
                                                          "(default: the test's tmp folder)")


@pytest.fixture(scope='session', autouse=True)
def ros_session(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """The session's own ROS_HOME (logs, default model files), so that nothing leaks into ~/.ros,
    and a domain of its own for whatever runs outside a test's ``ros_domain``."""
    saved = os.environ.get('ROS_HOME')
    os.environ['ROS_HOME'] = str(tmp_path_factory.mktemp('ros_home'))
    try:
        with reserve_domain_id():
            yield
    finally:
        if saved is None:
            os.environ.pop('ROS_HOME', None)
        else:
            os.environ['ROS_HOME'] = saved


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """This test's ROS_DOMAIN_ID (held against every other holder), discovery on localhost: no
    node, lingering lease or broken participant of an earlier test reaches it."""
    with reserve_domain_id() as domain_id:
        yield domain_id


@pytest.fixture
def probe(ros_domain: int) -> Iterator[GraphProbe]:
    """A hidden rclpy node looking at this test's graph."""
    with GraphProbe(domain_id=ros_domain, name='cell_graph_test') as graph_probe:
        yield graph_probe
    if graph_probe.spin_errors:
        warnings.warn(f'the graph probe caught {len(graph_probe.spin_errors)} callback error(s); the last:\n'
                      f'{graph_probe.spin_errors[-1]}', stacklevel=1)


@pytest.fixture
def graph(probe: GraphProbe, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GraphHarness]:
    """Starts nodes and graphs for one test; at teardown ends every one of them by pid
    and fails the test, with the process output, if one crashed or did not stop cleanly."""
    harness = GraphHarness(probe, workdir=tmp_path_factory.mktemp('graph'))
    yield harness
    problems = harness.close()
    if problems:
        pytest.fail('\n\n'.join(problems), pytrace=False)
