"""The launcher's supervision, with fake nodes and a fake graph probe (no ROS graph)."""

from __future__ import annotations

import pathlib
import threading
import time

import pytest

from cell_bringup.config import GraphConfig, make_node_spec
from cell_bringup.errors import NodeNotReadyError, RequiredNodeExitedError
from cell_bringup.launcher import Launcher


class FakeProbe:
    """Sees the nodes of a launcher that are running and have said they are up, but the hidden ones."""

    def __init__(self) -> None:
        self.launcher: Launcher | None = None
        self.hidden: set[str] = set()

    def node_names(self) -> set[str]:
        assert self.launcher is not None
        return {p.name for p in self.launcher.processes
                if p.running and 'fake node up' in p.output()} - self.hidden


def graph(*nodes: dict[str, object], **settings: float) -> GraphConfig:
    specs = tuple(
        make_node_spec({'package': 'fake_pkg', 'executable': 'fake_node', **node}, namespace='/t')
        for node in nodes)
    return GraphConfig(nodes=specs, sigint_timeout_s=2.0, sigterm_timeout_s=2.0, **settings)


def launcher_with_probe(config: GraphConfig) -> tuple[Launcher, FakeProbe, list[str]]:
    log: list[str] = []
    launcher = Launcher(config, output=None, log=log.append)
    probe = FakeProbe()
    probe.launcher = launcher
    return launcher, probe, log


def test_start_ready_and_shutdown_in_reverse_order(fake_prefix: pathlib.Path) -> None:
    launcher, probe, _ = launcher_with_probe(graph({'name': 'a'}, {'name': 'b'}, {'name': 'c'}))
    with launcher:
        assert launcher.wait_ready(probe, 10.0) < 10.0
        pids = [p.pid for p in launcher.processes]
    assert [r.name for r in launcher.stop_results] == ['/t/c', '/t/b', '/t/a']
    assert [r.pid for r in launcher.stop_results] == pids[::-1]
    assert all(r.clean and r.signal == 'SIGINT' for r in launcher.stop_results)
    assert not any(p.running for p in launcher.processes)


def test_ready_timeout_names_the_missing_node(fake_prefix: pathlib.Path) -> None:
    launcher, probe, _ = launcher_with_probe(graph({'name': 'a'}, {'name': 'late'}))
    probe.hidden = {'/t/late'}
    with launcher, pytest.raises(NodeNotReadyError) as raised:
        launcher.wait_ready(probe, 0.5)
    message = str(raised.value)
    assert '/t/late' in message and '/t/a' not in message and 'within 0.5 s' in message


def test_node_that_exits_before_it_is_ready_fails_fast_with_its_output(fake_prefix: pathlib.Path) -> None:
    launcher, probe, _ = launcher_with_probe(
        graph({'name': 'dies', 'arguments': ['--exit-after', '0', '--code', '4']}))
    probe.hidden = {'/t/dies'}
    began = time.monotonic()
    with launcher, pytest.raises(NodeNotReadyError) as raised:
        launcher.wait_ready(probe, 30.0)
    assert time.monotonic() - began < 10.0
    assert 'exited with code 4' in str(raised.value)
    assert 'fake node exits with 4' in str(raised.value)


def test_required_node_exit_ends_the_launch_naming_it(fake_prefix: pathlib.Path) -> None:
    launcher, _, _ = launcher_with_probe(graph(
        {'name': 'keeper'},
        {'name': 'vital', 'required': True, 'arguments': ['--exit-after', '0.3', '--code', '2']}))
    expected = 'required node /t/vital exited with code 2'
    with launcher, pytest.raises(RequiredNodeExitedError, match=expected):
        launcher.run(threading.Event())
    assert not any(p.running for p in launcher.processes)


def test_respawn_restarts_with_doubling_back_off(fake_prefix: pathlib.Path) -> None:
    launcher, _, log = launcher_with_probe(graph(
        {'name': 'flaky', 'respawn': True, 'respawn_delay_s': 0.2,
         'arguments': ['--exit-after', '0.05', '--code', '1']}))
    stop = threading.Event()
    with launcher:
        runner = threading.Thread(target=launcher.run, args=(stop,))
        runner.start()
        process = launcher.process('/t/flaky')
        deadline = time.monotonic() + 20.0
        while process.starts < 4 and time.monotonic() < deadline:
            time.sleep(0.05)
        stop.set()
        runner.join(timeout=10.0)
    assert process.starts >= 4
    delays = [float(line.split('respawning in ')[1].split(' s')[0])
              for line in log if 'respawning in' in line]
    assert delays[:3] == [0.2, 0.4, 0.8]


def test_a_required_node_is_respawned_until_its_limit_then_ends_the_launch(fake_prefix: pathlib.Path) -> None:
    launcher, _, _ = launcher_with_probe(graph(
        {'name': 'keeper'},
        {'name': 'vital', 'required': True, 'respawn': True, 'respawn_delay_s': 0.05, 'respawn_limit': 2,
         'arguments': ['--exit-after', '0.1', '--code', '3']}))
    began = time.time()
    with launcher, pytest.raises(RequiredNodeExitedError) as raised:
        launcher.run(threading.Event())
    message = str(raised.value)
    assert '/t/vital exited 3 times within 60 s (respawn_limit 2)' in message and 'giving up' in message
    assert 'fake node exits with 3' in message  # its last output
    restarts = launcher.restarts
    assert [(r.name, r.exit_code) for r in restarts] == [('/t/vital', 3)] * 2
    assert all(began <= r.exited_at <= r.restarted_at and r.down_s >= 0.05 and r.pid  # type: ignore[operator]
               for r in restarts)
    assert launcher.process('/t/vital').starts == 3
    assert not any(p.running for p in launcher.processes)


def test_a_node_waiting_for_its_respawn_is_not_counted_unclean(fake_prefix: pathlib.Path) -> None:
    launcher, _, _ = launcher_with_probe(graph(
        {'name': 'keeper'},
        {'name': 'flaky', 'respawn': True, 'respawn_delay_s': 30.0, 'arguments': ['--exit-after', '0.1']}))
    with launcher:
        deadline = time.monotonic() + 10.0
        while not launcher.restarts and time.monotonic() < deadline:
            launcher.poll()
            time.sleep(0.05)
        assert launcher.restarts and launcher.restarts[0].restarted_at is None
    assert [r.name for r in launcher.stop_results] == ['/t/keeper']
    assert all(r.clean for r in launcher.stop_results)


def test_non_required_node_exit_is_reported_and_launch_ends_when_all_are_gone(
        fake_prefix: pathlib.Path) -> None:
    launcher, _, log = launcher_with_probe(graph({'name': 'once', 'arguments': ['--exit-after', '0.1']}))
    with launcher:
        finished = threading.Event()
        threading.Thread(target=lambda: (launcher.run(threading.Event()), finished.set())).start()
        assert finished.wait(10.0)
    assert any('/t/once exited with code 0' in line for line in log)
