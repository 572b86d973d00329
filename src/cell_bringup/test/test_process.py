"""Node processes: command line, environment, output, and the bounded stop (with fake nodes)."""

from __future__ import annotations

import os
import pathlib
import signal
import time

import pytest

from cell_bringup import process
from cell_bringup.config import NodeSpec, make_node_spec
from cell_bringup.process import BOOTSTRAP_GUARD, NodeProcess, child_environment, node_command


def fake_spec(*arguments: str, name: str = 'fake_node', **entry: object) -> NodeSpec:
    return make_node_spec({'package': 'fake_pkg', 'executable': 'fake_node', 'name': name,
                           'arguments': list(arguments), **entry}, namespace='/test')


def test_command_line_is_ros2_run_with_ros_args(fake_prefix: pathlib.Path, tmp_path: pathlib.Path) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text('fake_node:\n  ros__parameters: {a: 1}\n')
    spec = fake_spec('--flag', parameters=[str(params), {'b': 2}], remappings={'in': 'out'})
    command = node_command(spec, tmp_path / 'inline')
    inline = tmp_path / 'inline' / 'test__fake_node__1.yaml'
    assert command == [
        str(fake_prefix / 'lib/fake_pkg/fake_node'), '--flag', '--ros-args',
        '-r', '__node:=fake_node', '-r', '__ns:=/test',
        '--params-file', str(params), '--params-file', str(inline), '-r', 'in:=out']
    assert inline.is_file()


def test_child_environment_drops_the_bootstrap_guard(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(BOOTSTRAP_GUARD, '1')
    monkeypatch.setenv('LD_LIBRARY_PATH', '/some/lib')
    env = child_environment({'EXTRA': 'x'})
    assert BOOTSTRAP_GUARD not in env
    assert env['LD_LIBRARY_PATH'] == '/some/lib'
    assert env['PYTHONUNBUFFERED'] == '1' and env['EXTRA'] == 'x'
    assert os.environ[BOOTSTRAP_GUARD] == '1'  # ours is untouched


@pytest.mark.parametrize(('arguments', 'signal_needed', 'clean'), [
    ((), 'SIGINT', True),
    (('--ignore-sigint',), 'SIGTERM', False),
    (('--ignore-sigint', '--ignore-sigterm'), 'SIGKILL', False),
])
def test_stop_escalates_sigint_sigterm_sigkill(
        fake_prefix: pathlib.Path, tmp_path: pathlib.Path,
        arguments: tuple[str, ...], signal_needed: str, clean: bool) -> None:
    lines: list[str] = []
    process = NodeProcess(fake_spec(*arguments), parameter_dir=tmp_path, output=lines.append)
    process.start()
    try:
        _wait_for_output(process, 'fake node up')
        result = process.stop(sigint_timeout_s=0.3, sigterm_timeout_s=0.3)
    finally:
        if process.running:
            os.kill(process.pid, signal.SIGKILL)
    assert result.signal == signal_needed
    assert result.clean is clean
    expected_code = {'SIGINT': 0, 'SIGTERM': -signal.SIGTERM, 'SIGKILL': -signal.SIGKILL}[signal_needed]
    assert result.returncode == expected_code
    assert not process.running
    # Output is kept and forwarded with the node's name as prefix.
    assert lines[0].startswith('[fake_node] fake node up, ros args: [')
    assert 'fake node up' in process.output()


def test_exit_code_and_output_of_a_node_that_ends_itself(
        fake_prefix: pathlib.Path, tmp_path: pathlib.Path) -> None:
    process = NodeProcess(fake_spec('--exit-after', '0.1', '--code', '3'), parameter_dir=tmp_path)
    process.start()
    assert _wait_exit(process) == 3
    assert 'fake node exits with 3' in process.output()
    after = process.stop()
    assert after.signal == '' and after.returncode == 3 and not after.clean


def _wait_for_output(process: NodeProcess, text: str, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while text not in process.output():
        assert time.monotonic() < deadline, f'no {text!r} in the output of {process.name}'
        time.sleep(0.02)


def _wait_exit(process: NodeProcess, timeout_s: float = 10.0) -> int | None:
    deadline = time.monotonic() + timeout_s
    while process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    return process.poll()


def test_the_launcher_tells_its_nodes_its_pid_under_the_name_they_read() -> None:
    from cell_common import node_main  # noqa: PLC0415 (rclpy)
    assert process.PARENT_PID_VARIABLE == node_main.PARENT_PID_VARIABLE
