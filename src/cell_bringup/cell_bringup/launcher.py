"""The launcher: a whole graph of node processes, supervised.

- every node of the config runs as its own process (``process.NodeProcess``);
- readiness is judged from the ROS graph: each node (``ready: true``) must be
  visible within ``ready_timeout_s``, else ``NodeNotReadyError`` names it;
- a ``respawn`` node is restarted with a doubling back-off, reset once it has
  run for ``STABLE_RUN_S``; after ``respawn_limit`` restarts within
  ``RESPAWN_WINDOW_S`` the launcher gives up on it. Every restart is kept in
  ``restarts`` (which node, when, its exit code, how long it was down);
- a ``required`` node that exits for good (at once, or given up on) ends the
  launch (``RequiredNodeExitedError``, naming it);
- shutdown stops the nodes in reverse order: SIGINT, SIGTERM, SIGKILL after
  the config's bounded waits.

The launcher knows the graph only through a probe with ``node_names()`` (see
``graph.GraphProbe``), so it is tested without a ROS graph too.
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Protocol

from cell_bringup.config import GraphConfig, NodeSpec
from cell_bringup.errors import NodeNotReadyError, RequiredNodeExitedError
from cell_bringup.process import NodeProcess, OutputSink, StopResult
from cell_common.stop import StopRequest

MAX_RESPAWN_DELAY_S = 30.0
STABLE_RUN_S = 10.0
RESPAWN_WINDOW_S = 60.0
POLL_PERIOD_S = 0.05


class NodeNamesProbe(Protocol):
    """What the launcher needs to know of the ROS graph."""

    def node_names(self) -> set[str]:
        """Fully qualified names of the nodes visible now."""
        ...


@dataclasses.dataclass
class Restart:
    """One restart of a node: when it exited (wall clock, s since the epoch) and came back."""

    name: str
    exit_code: int
    exited_at: float
    restarted_at: float | None = None  # None while it waits for its back-off
    pid: int | None = None  # of the new process

    @property
    def down_s(self) -> float | None:
        return None if self.restarted_at is None else self.restarted_at - self.exited_at


@dataclasses.dataclass
class _Supervised:
    process: NodeProcess
    failures: int = 0
    respawn_at: float | None = None
    finished: bool = False
    exits: list[float] = dataclasses.field(default_factory=list)  # monotonic times of its recent exits


def _print(line: str) -> None:
    print(line, flush=True)


class Launcher:
    """Starts, watches and stops the nodes of one graph config."""

    def __init__(self, config: GraphConfig, *, output: OutputSink | None = _print,
                 log: Callable[[str], None] = _print) -> None:
        self.config = config
        self._log = log
        self._parameter_dir = Path(tempfile.mkdtemp(prefix='cell-launch-'))
        self._nodes = [
            _Supervised(NodeProcess(spec, parameter_dir=self._parameter_dir, output=output))
            for spec in config.nodes
        ]
        self._lock = threading.Lock()
        self._shutting_down = False
        self.stop_results: list[StopResult] = []
        self.restarts: list[Restart] = []

    @property
    def processes(self) -> list[NodeProcess]:
        return [node.process for node in self._nodes]

    def process(self, full_name: str) -> NodeProcess:
        """The process of the node with this fully qualified name."""
        for node in self._nodes:
            if node.process.name == full_name:
                return node.process
        raise KeyError(f'no node {full_name!r} in this launch')

    def start(self) -> None:
        """Start every node, in config order."""
        for node in self._nodes:
            node.process.start()
            self._log(f'[cell launch] started {node.process.name} (pid {node.process.pid})')

    def wait_ready(self, probe: NodeNamesProbe, timeout_s: float | None = None,
                   stop: StopRequest | None = None) -> float:
        """Wait until every ``ready`` node is visible in the graph; return the seconds it took.

        Returns early, without an error, once ``stop`` is set.

        Raises NodeNotReadyError naming the nodes that did not appear (and the
        ones that exited meanwhile, with their last output), and
        RequiredNodeExitedError if a required node exits while waiting.
        """
        timeout_s = self.config.ready_timeout_s if timeout_s is None else timeout_s
        began = time.monotonic()
        expected = {node.process.name for node in self._nodes if node.process.spec.ready}
        while True:
            self.poll()
            missing = expected - probe.node_names()
            if not missing:
                return time.monotonic() - began
            if stop is not None and stop.is_set():
                return time.monotonic() - began  # interrupted: the caller shuts down
            gone = any(node.finished for node in self._nodes if node.process.name in missing)
            if gone or time.monotonic() - began > timeout_s:
                break
            time.sleep(POLL_PERIOD_S * 2)
        details = []
        for name in sorted(missing):
            process = self.process(name)
            code = process.poll()
            if code is None:
                details.append(f'{name} (running, pid {process.pid}, not visible in the graph)')
            else:
                tail = '\n    '.join(process.output().splitlines()[-15:])
                details.append(f'{name} (exited with code {code}); its last output:\n    {tail}')
        raise NodeNotReadyError(
            f'{len(missing)} node(s) did not come up within {timeout_s:g} s: ' + '; '.join(details))

    def poll(self) -> bool:
        """Handle nodes that exited: respawn them or fail on a required one.

        Returns True while at least one node is running or due to respawn.
        """
        now = time.monotonic()
        alive = False
        with self._lock:
            if self._shutting_down:
                return False
            for node in self._nodes:
                process, spec = node.process, node.process.spec
                if node.respawn_at is not None:
                    if now >= node.respawn_at:
                        node.respawn_at = None
                        process.start()
                        restart = next(r for r in reversed(self.restarts) if r.name == process.name)
                        restart.restarted_at, restart.pid = time.time(), process.pid
                        self._log(f'[cell launch] respawned {process.name} (pid {process.pid})')
                    alive = True
                    continue
                if node.finished:
                    continue
                code = process.poll()
                if code is None:
                    alive = True
                    continue
                self._on_exit(node, spec, code, now)
                alive = alive or node.respawn_at is not None
        return alive

    def _on_exit(self, node: _Supervised, spec: NodeSpec, code: int, now: float) -> None:
        process = node.process
        node.exits = [t for t in node.exits if now - t < RESPAWN_WINDOW_S] + [now]
        given_up = spec.respawn and len(node.exits) > spec.respawn_limit
        if spec.required and (given_up or not spec.respawn):
            node.finished = True
            why = (f'exited {len(node.exits)} times within {RESPAWN_WINDOW_S:g} s (respawn_limit '
                   f'{spec.respawn_limit}), the last time with code {code}; giving up' if given_up
                   else f'exited with code {code}')
            raise RequiredNodeExitedError(
                f'required node {process.name} {why}; its last output:\n'
                + '\n'.join(process.output().splitlines()[-15:]))
        if spec.respawn and not given_up:
            self.restarts.append(Restart(process.name, code, time.time()))
            ran_s = now - process.started_at
            node.failures = 0 if ran_s >= STABLE_RUN_S else node.failures + 1
            delay_s = min(spec.respawn_delay_s * 2 ** max(node.failures - 1, 0), MAX_RESPAWN_DELAY_S)
            node.respawn_at = now + delay_s
            self._log(f'[cell launch] {process.name} exited with code {code} after {ran_s:.1f} s; '
                      f'respawning in {delay_s:.1f} s')
            return
        node.finished = True
        self._log(f'[cell launch] {process.name} exited with code {code}'
                  + (f', {len(node.exits)} times within {RESPAWN_WINDOW_S:g} s: giving up' if given_up else ''))

    def run(self, stop: StopRequest) -> None:
        """Supervise until ``stop`` is set or every node has ended for good."""
        while not stop.is_set() and self.poll():
            stop.wait(POLL_PERIOD_S)

    def shutdown(self) -> list[StopResult]:
        """Stop every node in reverse order (SIGINT, SIGTERM, SIGKILL after bounded waits)."""
        with self._lock:
            if self._shutting_down:
                return self.stop_results
            self._shutting_down = True
        results = []
        for node in reversed(self._nodes):
            if node.process.starts == 0 or node.respawn_at is not None:
                continue  # never started, or dead and waiting for its respawn: nothing to stop
            result = node.process.stop(
                sigint_timeout_s=self.config.sigint_timeout_s,
                sigterm_timeout_s=self.config.sigterm_timeout_s)
            how = f'after {result.signal}' if result.signal else 'had already exited'
            self._log(f'[cell launch] stopped {result.name}: exit code {result.returncode}, '
                      f'{how}, {result.seconds:.2f} s')
            results.append(result)
        shutil.rmtree(self._parameter_dir, ignore_errors=True)
        self.stop_results = results
        return results

    def __enter__(self) -> Launcher:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.shutdown()
