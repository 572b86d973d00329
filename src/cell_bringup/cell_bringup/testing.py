"""The graph test harness: isolated ROS domains, nodes started by spec, teardown by pid.

Used by the pytest fixtures of ``tests/conftest.py``; usable from any test:

    with reserve_domain_id() as domain_id, GraphProbe(domain_id=domain_id) as probe:
        harness = GraphHarness(probe)
        camera = harness.start_node('cell_sim', 'camera', namespace='/cell')
        ...
        problems = harness.close()      # every process ended, by pid

Each test takes a ROS_DOMAIN_ID that nothing else on the machine holds (an
advisory lock file per id) and keeps discovery on localhost, so neither
parallel test runs nor the test before see each other's nodes.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pathlib
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from typing import IO, Any

from cell_bringup.ament import find_executable
from cell_bringup.config import GraphConfig, load_config, make_node_spec
from cell_bringup.graph import GraphProbe
from cell_bringup.launcher import Launcher
from cell_bringup.process import NodeProcess, StopResult, child_environment

# Domain ids 1..100 stay clear of the ports of other domains on Linux
# (the ROS 2 docs: 0-101 are safe; 0 is everyone's default).
FIRST_DOMAIN_ID, LAST_DOMAIN_ID = 1, 100
LOCK_DIR = pathlib.Path(tempfile.gettempdir()) / 'cell-ros-domains'
_reservations = 0


@contextlib.contextmanager
def reserve_domain_id(lock_dir: pathlib.Path = LOCK_DIR) -> Iterator[int]:
    """Hold a ROS_DOMAIN_ID no other holder on this machine has, for the ``with`` block.

    Also sets ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in
    os.environ, so that every process started meanwhile joins the same
    isolated graph; both are restored afterwards.
    """
    global _reservations  # noqa: PLW0603 - a process-wide count, see below
    lock_dir.mkdir(parents=True, exist_ok=True)
    count = LAST_DOMAIN_ID - FIRST_DOMAIN_ID + 1
    # Each reservation starts one id further on, so the next test does not take the domain the
    # last one just left, whose killed nodes the DDS still lists until their leases run out.
    start = (os.getpid() + _reservations) % count
    _reservations += 1
    held: IO[str] | None = None
    domain_id = -1
    for offset in range(count):
        candidate = FIRST_DOMAIN_ID + (start + offset) % count
        handle = open(lock_dir / f'domain-{candidate}.lock', 'a+')  # noqa: SIM115 - held open
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        held, domain_id = handle, candidate
        break
    if held is None:
        raise RuntimeError(f'every ROS domain id {FIRST_DOMAIN_ID}..{LAST_DOMAIN_ID} is held '
                           f'by another test session (locks in {lock_dir})')
    saved = {key: os.environ.get(key) for key in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    try:
        yield domain_id
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
        fcntl.flock(held, fcntl.LOCK_UN)
        held.close()


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing listens on now (for a live view of a test's own)."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return int(probe.getsockname()[1])


def _describe(result: StopResult, output: str) -> str:
    how = 'needed SIGKILL' if result.signal == 'SIGKILL' else f'exit code {result.returncode}'
    tail = '\n    '.join(output.splitlines()[-30:])
    return f'{result.name} (pid {result.pid}) did not end cleanly ({how}); its output:\n    {tail}'


class GraphHarness:
    """Starts nodes and graphs for a test and ends every one of them by pid."""

    def __init__(self, probe: GraphProbe, *, workdir: pathlib.Path | None = None) -> None:
        self.probe = probe
        self._workdir = workdir or pathlib.Path(tempfile.mkdtemp(prefix='cell-graph-test-'))
        self._processes: list[NodeProcess] = []
        self._stopped: set[int] = set()
        self._launchers: list[Launcher] = []
        self._problems: list[str] = []

    def start_node(self, package: str, executable: str, *, wait: bool = True, timeout_s: float = 30.0,
                   namespace: str = '/', **entry: Any) -> NodeProcess:
        """Start one node (keys as in a config's ``nodes`` entries); wait until it is in the graph."""
        spec = make_node_spec({'package': package, 'executable': executable, **entry}, namespace=namespace)
        process = NodeProcess(spec, parameter_dir=self._workdir)
        process.start()
        self._processes.append(process)
        if wait:
            self.probe.wait_for_nodes({spec.full_name}, timeout_s)
        return process

    def stop(self, process: NodeProcess, *, sigint_timeout_s: float = 5.0) -> StopResult:
        """Stop one node now (SIGINT, then SIGTERM, then SIGKILL) and return how it ended."""
        self._stopped.add(id(process))
        return process.stop(sigint_timeout_s=sigint_timeout_s, sigterm_timeout_s=5.0)

    def kill(self, process: NodeProcess, *, timeout_s: float = 10.0) -> None:
        """SIGKILL one node (a test of a crash) and wait until it is gone; its end is not a problem."""
        self._stopped.add(id(process))
        process.send_signal(signal.SIGKILL)
        if process.wait(timeout_s) is None:
            raise RuntimeError(f'{process.name} (pid {process.pid}) outlived SIGKILL by {timeout_s:g} s')

    def launch(self, config: str | pathlib.Path | GraphConfig, *, wait: bool = True,
               timeout_s: float | None = None) -> Launcher:
        """Start a whole graph config through the launcher; wait until all its nodes are up."""
        graph = config if isinstance(config, GraphConfig) else load_config(config)
        lines: list[str] = []
        launcher = Launcher(graph, output=lines.append, log=lines.append)
        self._launchers.append(launcher)
        launcher.start()
        if wait:
            launcher.wait_ready(self.probe, timeout_s)
        return launcher

    def close(self) -> list[str]:
        """End every process and graph still running; return what did not end cleanly."""
        for launcher in self._launchers:
            if launcher.stop_results:
                continue  # the test shut it down itself and judged the results
            outputs = {p.name: p.output() for p in launcher.processes}
            for result in launcher.shutdown():
                if not result.clean:
                    self._problems.append(_describe(result, outputs[result.name]))
        for process in self._processes:
            if id(process) in self._stopped or process.starts == 0:
                continue
            result = process.stop()
            if not result.clean:
                self._problems.append(_describe(result, process.output()))
        return self._problems


# A stand-in for a node process, for tests of the launcher's process handling:
# it is not a ROS node, and behaves as its arguments (before --ros-args) say.
FAKE_NODE_SCRIPT = '''\
import signal, sys, time
args = sys.argv[1:sys.argv.index('--ros-args')] if '--ros-args' in sys.argv else sys.argv[1:]
if '--ignore-sigint' in args:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
else:
    signal.signal(signal.SIGINT, lambda *_: sys.exit(0))
if '--ignore-sigterm' in args:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
print('fake node up, ros args:', sys.argv[len(args) + 1:], flush=True)
deadline = time.monotonic() + (float(args[args.index('--exit-after') + 1]) if '--exit-after' in args else 1e9)
code = int(args[args.index('--code') + 1]) if '--code' in args else 0
while time.monotonic() < deadline:
    time.sleep(0.02)
print('fake node exits with', code, flush=True)
sys.exit(code)
'''


def make_fake_package(prefix: pathlib.Path, package: str = 'fake_pkg',
                      executables: tuple[str, ...] = ('fake_node',)) -> pathlib.Path:
    """Install a package of fake node executables into ``prefix``, laid out as colcon does.

    Add ``prefix`` to AMENT_PREFIX_PATH for the ament index to find it.
    """
    marker = prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text('')
    (prefix / 'share' / package).mkdir(parents=True, exist_ok=True)
    lib = prefix / 'lib' / package
    lib.mkdir(parents=True, exist_ok=True)
    for name in executables:
        path = lib / name
        path.write_text(f'#!{sys.executable}\n{FAKE_NODE_SCRIPT}')
        path.chmod(0o755)
    return prefix


class CellCommand:
    """A `cell ...` subprocess (``cell bag play ...``), ended by pid whatever happens: ``close()`` in a finally."""

    def __init__(self, *arguments: str) -> None:
        self.process = subprocess.Popen(  # noqa: S603 - our own installed executable
            [str(find_executable('cell_campaign', 'cell')), *arguments],
            env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def finish(self, timeout_s: float) -> tuple[int, str]:
        """Wait (bounded) for the command to end by itself; its exit code and output."""
        out, err = self.process.communicate(timeout=timeout_s)
        return self.process.returncode, out + err

    def interrupt(self, timeout_s: float = 30.0, signum: int = signal.SIGINT) -> tuple[int, str]:
        if self.process.poll() is None:
            self.process.send_signal(signum)
        out, err = self.process.communicate(timeout=timeout_s)
        return self.process.returncode, out + err

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()
