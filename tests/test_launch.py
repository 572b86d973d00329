"""The launcher and `cell launch` on real nodes: bring-up, readiness, respawn, required nodes,
shutdown on signals, and clear errors for bad configs."""

from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import textwrap
import time
from collections.abc import Iterator

import pytest
from cell_msgs.srv import GprInfo
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from cell_bringup.ament import find_executable
from cell_bringup.config import load_config
from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.process import child_environment
from cell_bringup.testing import GraphHarness, make_fake_package

CELL_CONFIG = 'package://cell_bringup/config/cell.yaml'
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


def write_config(directory: pathlib.Path, text: str) -> pathlib.Path:
    path = directory / 'graph.yaml'
    path.write_text(textwrap.dedent(text))
    return path


def child_pids(pid: int) -> set[int]:
    """The direct children of a process, from /proc."""
    children: set[int] = set()
    for task in pathlib.Path(f'/proc/{pid}/task').iterdir():
        children |= {int(c) for c in (task / 'children').read_text().split()}
    return children


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie (ended, not yet reaped) counts as gone.
    return 'State:\tZ' not in pathlib.Path(f'/proc/{pid}/status').read_text()


class CellCli:
    """`cell launch ...` as a subprocess, ended by pid whatever happens."""

    def __init__(self, *arguments: str, env: dict[str, str] | None = None) -> None:
        cell = find_executable('cell_campaign', 'cell')
        self.process = subprocess.Popen(
            [str(cell), *arguments], env=env or child_environment(),
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def finish(self, timeout_s: float = 60.0) -> tuple[int, str, str]:
        out, err = self.process.communicate(timeout=timeout_s)
        return self.process.returncode, out, err

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()


@pytest.fixture
def cli() -> Iterator[list[CellCli]]:
    started: list[CellCli] = []
    yield started
    for command in started:
        command.close()


@pytest.fixture
def fake_env(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    """Package fake_pkg (non-ROS fake nodes) in the ament index, for us and our children."""
    prefix = make_fake_package(tmp_path / 'prefix')
    monkeypatch.setenv('AMENT_PREFIX_PATH', f'{prefix}{os.pathsep}{os.environ["AMENT_PREFIX_PATH"]}')
    return child_environment()


def test_default_config_brings_the_whole_cell_up_and_down(graph: GraphHarness, ros_domain: int) -> None:
    launcher = graph.launch(CELL_CONFIG)
    names = {p.name for p in launcher.processes}
    assert len(names) == 10 and names <= graph.probe.node_names()
    # The graph runs on sim_clock's time.
    first = graph.probe.latest(Clock, '/clock', timeout_s=10.0, qos=CLOCK_QOS)
    time.sleep(0.3)
    second = graph.probe.latest(Clock, '/clock', timeout_s=10.0, qos=CLOCK_QOS)
    assert (second.clock.sec, second.clock.nanosec) > (first.clock.sec, first.clock.nanosec)
    order = [p.name for p in launcher.processes]
    results = launcher.shutdown()
    assert [r.name for r in results] == order[::-1]
    assert all(r.clean for r in results), [(r.name, r.returncode, r.signal) for r in results]
    assert_left_the_graph(ros_domain, names)


def test_cell_launch_check_brings_the_default_graph_up_and_down(cli: list[CellCli], ros_domain: int) -> None:
    cli.append(CellCli('launch', CELL_CONFIG, '--check'))
    code, out, err = cli[-1].finish(timeout_s=120.0)
    assert code == 0, out + err
    assert_left_the_graph(ros_domain, {spec.full_name for spec in load_config(CELL_CONFIG).nodes})


def assert_left_the_graph(domain_id: int, names: set[str]) -> None:
    """The nodes are gone from the graph as a newcomer sees it.

    A long-lived participant's graph cache can keep a node that has left for good (the "ghost
    node" of ``ros2 node list`` with the daemon: a late discovery-info sample re-adds it after
    the participant was removed, as we believe); seen here: one node still listed by the
    session's probe over two minutes after its process had ended cleanly. A fresh participant,
    like ``ros2 node list --no-daemon``, only hears from the living.
    """
    with GraphProbe(domain_id=domain_id, name='cell_graph_newcomer') as fresh:
        time.sleep(3.0)  # a full SPDP announcement period: every living participant has answered
        try:
            fresh.wait_until(lambda: not names & fresh.node_names(), 30.0, 'the nodes left the graph')
        except GraphTimeoutError:
            raise AssertionError(f'nodes {sorted(names & fresh.node_names())} stayed in the graph') from None


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_cell_launch_stops_every_node_on_a_signal(
        cli: list[CellCli], probe: GraphProbe, ros_domain: int, tmp_path: pathlib.Path, signum: int) -> None:
    namespace = f'/sig_{signal.Signals(signum).name.lower()}'  # the graph may still list an earlier run's nodes
    config = write_config(tmp_path, f'''
        namespace: {namespace}
        nodes:
          - {{package: cell_sim, executable: sim_clock}}
          - {{package: gpr_service, executable: gpr}}
    ''')
    cli.append(CellCli('launch', str(config)))
    probe.wait_for_nodes({f'{namespace}/sim_clock', f'{namespace}/gpr'}, 30.0)
    children = child_pids(cli[-1].process.pid)
    assert len(children) == 2
    cli[-1].process.send_signal(signum)
    code, out, err = cli[-1].finish(timeout_s=30.0)
    assert code == 0, out + err
    assert not any(pid_alive(pid) for pid in children)
    assert_left_the_graph(ros_domain, {f'{namespace}/sim_clock', f'{namespace}/gpr'})


def test_nodes_end_when_the_launcher_is_killed(
        cli: list[CellCli], probe: GraphProbe, tmp_path: pathlib.Path) -> None:
    config = write_config(tmp_path, 'namespace: /orphan\nnodes: [{package: gpr_service, executable: gpr}]')
    cli.append(CellCli('launch', str(config)))
    probe.wait_for_nodes({'/orphan/gpr'}, 30.0)
    children = child_pids(cli[-1].process.pid)
    cli[-1].process.kill()
    cli[-1].finish()
    probe.wait_until(lambda: not any(pid_alive(pid) for pid in children), 15.0,
                     'the nodes of a killed launcher did not end')


def test_respawn_restarts_a_crashed_node(graph: GraphHarness, tmp_path: pathlib.Path) -> None:
    config = write_config(tmp_path, '''
        namespace: /respawn
        nodes:
          - {package: gpr_service, executable: gpr, respawn: true, respawn_delay_s: 0.2}
    ''')
    launcher = graph.launch(config)
    process = launcher.process('/respawn/gpr')
    first_pid = process.pid
    os.kill(first_pid, signal.SIGKILL)
    deadline = time.monotonic() + 30.0
    while process.starts < 2 and time.monotonic() < deadline:
        launcher.poll()
        time.sleep(0.05)
    assert process.starts == 2 and process.pid != first_pid
    # The new process is a working node again: its service answers. (The graph
    # may still list the killed predecessor until its DDS lease runs out, so
    # visibility alone proves nothing here.)
    # A request matched only to the dead server is lost, so ask again until the new one answers.
    def answered() -> bool:
        try:
            return graph.probe.call(GprInfo, '/respawn/gpr/info', GprInfo.Request(), timeout_s=2.0).success
        except GraphTimeoutError:
            return False
    graph.probe.wait_until(answered, 40.0, 'the respawned gpr did not answer')
    assert process.running


def test_required_node_exit_ends_cell_launch_naming_it(
        cli: list[CellCli], probe: GraphProbe, tmp_path: pathlib.Path) -> None:
    config = write_config(tmp_path, '''
        namespace: /req
        nodes:
          - {package: cell_sim, executable: sim_clock, required: true}
          - {package: gpr_service, executable: gpr}
    ''')
    cli.append(CellCli('launch', str(config)))
    probe.wait_for_nodes({'/req/sim_clock', '/req/gpr'}, 30.0)
    launched = load_config(config)
    children = child_pids(cli[-1].process.pid)
    # The required node is the first child started.
    sim_clock_pid = min(children)
    assert launched.nodes[0].required
    os.kill(sim_clock_pid, signal.SIGKILL)
    code, _, err = cli[-1].finish(timeout_s=30.0)
    assert code == 1
    assert 'required node /req/sim_clock exited' in err
    assert not any(pid_alive(pid) for pid in children)


def test_ready_timeout_names_the_node_that_did_not_come_up(
        cli: list[CellCli], tmp_path: pathlib.Path, fake_env: dict[str, str]) -> None:
    config = write_config(tmp_path, '''
        namespace: /slow
        ready_timeout_s: 10
        nodes:
          - {package: cell_sim, executable: sim_clock}
          - {package: fake_pkg, executable: fake_node, name: never_in_graph}
    ''')
    # 10 s: on a loaded 2-core machine sim_clock once took over 2 s to appear, and was named too.
    cli.append(CellCli('launch', str(config), env=fake_env))
    code, _, err = cli[-1].finish(timeout_s=60.0)
    assert code == 3
    assert '/slow/never_in_graph' in err and '/slow/sim_clock ' not in err


def test_shutdown_escalates_for_a_node_that_ignores_sigint(
        graph: GraphHarness, tmp_path: pathlib.Path, fake_env: dict[str, str]) -> None:
    config = write_config(tmp_path, '''
        namespace: /stubborn
        sigint_timeout_s: 0.5
        sigterm_timeout_s: 0.5
        nodes:
          - {package: cell_sim, executable: sim_clock}
          - {package: fake_pkg, executable: fake_node, name: deaf, ready: false,
             arguments: [--ignore-sigint, --ignore-sigterm]}
    ''')
    launcher = graph.launch(config)
    results = {r.name: r for r in launcher.shutdown()}
    assert results['/stubborn/deaf'].signal == 'SIGKILL' and not results['/stubborn/deaf'].clean
    assert results['/stubborn/sim_clock'].clean and results['/stubborn/sim_clock'].signal == 'SIGINT'


@pytest.mark.parametrize(('text', 'expected'), [
    ('nodes: [{package: no_such_package, executable: x}]', "package 'no_such_package' not found"),
    ('nodes: [{package: cell_sim, executable: no_such_node}]', "no executable 'no_such_node'"),
    ('nodes: [{package: cell_sim, executable: daq, parameters: [absent.yaml]}]', 'absent.yaml'),
    ('nodes: [{package: cell_sim, executable: daq}\n', 'not valid YAML at line'),
])
def test_bad_config_gives_a_clear_error_and_exit_2(
        cli: list[CellCli], tmp_path: pathlib.Path, text: str, expected: str) -> None:
    config = write_config(tmp_path, text)
    cli.append(CellCli('launch', str(config)))
    code, _, err = cli[-1].finish(timeout_s=30.0)
    assert code == 2
    assert expected in err and str(config) in err
    assert 'Traceback' not in err


def test_missing_config_file_is_named(cli: list[CellCli], tmp_path: pathlib.Path) -> None:
    cli.append(CellCli('launch', str(tmp_path / 'nowhere.yaml')))
    code, _, err = cli[-1].finish(timeout_s=30.0)
    assert code == 2 and 'nowhere.yaml' in err and 'does not exist' in err


def test_a_nodes_inline_parameters_win_over_a_shared_file_that_names_it(
        graph: GraphHarness, probe: GraphProbe, tmp_path: pathlib.Path) -> None:
    from rcl_interfaces.srv import GetParameters  # noqa: PLC0415

    (tmp_path / 'shared.yaml').write_text('/prec/sim_clock:\n  ros__parameters:\n    publish_rate_hz: 10.0\n')
    config = write_config(tmp_path, '''
        namespace: /prec
        parameters: [shared.yaml]
        nodes:
          - {package: cell_sim, executable: sim_clock, parameters: [{publish_rate_hz: 20.0}]}
    ''')
    graph.launch(config)
    # A query: asked again if the first answer was lost while the new client was being discovered
    # (2 of 4 full runs lost it, never one alone).
    response = probe.call(GetParameters, '/prec/sim_clock/get_parameters',
                          GetParameters.Request(names=['publish_rate_hz']), timeout_s=20.0, resend_after_s=3.0)
    assert response.values[0].double_value == 20.0
