"""One node process: its command line, a clean environment, prefixed output, a bounded stop."""

from __future__ import annotations

import collections
import ctypes
import dataclasses
import os
import pathlib
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterable, Mapping

import yaml
from ament_index_python.packages import get_package_share_directory

from cell_bringup.config import NodeSpec

OutputSink = Callable[[str], None]

# The ROS wheels' bootstrap hook (ENVIRONMENT.md, trap 2): a child that
# inherits this guard skips setting up its library path. Children start
# without it and bootstrap themselves.
BOOTSTRAP_GUARD = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'
FASTDDS_PROFILE_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'
# The launcher's pid, for a node to notice that it was orphaned (read by cell_common.node_main).
PARENT_PID_VARIABLE = 'CELL_LAUNCHER_PID'
OUTPUT_LINES_KEPT = 400
PR_SET_PDEATHSIG = 1
_libc = ctypes.CDLL(None, use_errno=True)


def child_environment(extra: Iterable[tuple[str, str]] | Mapping[str, str] = ()) -> dict[str, str]:
    """The environment of a node process: ours, minus the bootstrap guard, unbuffered output."""
    env = dict(os.environ)
    env.pop(BOOTSTRAP_GUARD, None)
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_LOGGING_BUFFERED_STREAM'] = '0'
    env.setdefault('RCUTILS_COLORIZED_OUTPUT', '0')
    profile = fastdds_profile()
    if profile is not None:
        env.setdefault(FASTDDS_PROFILE_VARIABLE, str(profile))
    env.update(dict(extra))
    return env


def fastdds_profile() -> pathlib.Path | None:
    """The cell's Fast DDS profile (large shared-memory segments for images), if installed."""
    try:
        share = pathlib.Path(get_package_share_directory('cell_bringup'))
    except (LookupError, ValueError):
        return None
    profile = share / 'config' / 'fastdds.xml'
    return profile if profile.is_file() else None


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM if the launching process dies, even by SIGKILL."""
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def write_inline_parameters(
        parameters: Mapping[str, object], directory: pathlib.Path, stem: str, node: str = '/**') -> pathlib.Path:
    """Write inline parameters as a ROS 2 parameter file for ``node`` (a fully qualified name).

    The entry is keyed by the node's own name rather than ``/**``: rcl ranks an exact node name
    above the wildcard whatever the order of the files, so a wildcard entry would lose to a
    parameter file given earlier (cell_params.yaml names every node).
    """
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f'{stem}.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': dict(parameters)}}))
    return path


def node_command(spec: NodeSpec, parameter_dir: pathlib.Path) -> list[str]:
    """The command line that runs ``spec``, as ``ros2 run`` + ``--ros-args`` would."""
    command = [str(spec.executable_path), *spec.arguments, '--ros-args',
               '-r', f'__node:={spec.name}', '-r', f'__ns:={spec.namespace}']
    for index, entry in enumerate(spec.parameters):
        if isinstance(entry, pathlib.Path):
            path = entry
        else:
            stem = spec.full_name.strip('/').replace('/', '__') + f'__{index}'
            path = write_inline_parameters(entry, parameter_dir, stem, node=spec.full_name)
        command += ['--params-file', str(path)]
    for source, target in spec.remappings:
        command += ['-r', f'{source}:={target}']
    return command


@dataclasses.dataclass(frozen=True)
class StopResult:
    """How a process ended when it was stopped."""

    name: str
    pid: int
    returncode: int | None
    # The last signal it needed: 'SIGINT', 'SIGTERM', 'SIGKILL', or '' if it had already exited.
    signal: str
    seconds: float

    @property
    def clean(self) -> bool:
        """Stopped by SIGINT or SIGTERM (or had exited) with exit code 0."""
        return self.returncode == 0 and self.signal != 'SIGKILL'


class NodeProcess:
    """A running node: started from a NodeSpec, its output prefixed and kept, stopped by pid."""

    def __init__(self, spec: NodeSpec, *, parameter_dir: pathlib.Path,
                 output: OutputSink | None = None) -> None:
        self.spec = spec
        self._parameter_dir = parameter_dir
        self._output = output
        self._lines: collections.deque[str] = collections.deque(maxlen=OUTPUT_LINES_KEPT)
        self._popen: subprocess.Popen[bytes] | None = None
        self._pump: threading.Thread | None = None
        self.started_at = 0.0
        self.starts = 0

    @property
    def name(self) -> str:
        return self.spec.full_name

    @property
    def pid(self) -> int:
        if self._popen is None:
            raise RuntimeError(f'{self.name} has not been started')
        return self._popen.pid

    def start(self) -> None:
        """Start (or restart) the process."""
        if self._popen is not None and self._popen.poll() is None:
            raise RuntimeError(f'{self.name} is already running (pid {self._popen.pid})')
        self._join_pump()
        command = node_command(self.spec, self._parameter_dir)
        self._popen = subprocess.Popen(  # noqa: S603 - the command comes from a validated spec
            command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            env=child_environment({**dict(self.spec.env), PARENT_PID_VARIABLE: str(os.getpid())}),
            start_new_session=True,
            preexec_fn=_die_with_parent)  # noqa: PLW1509 - only a prctl call before exec
        self.started_at = time.monotonic()
        self.starts += 1
        self._pump = threading.Thread(
            target=self._pump_output, args=(self._popen,), name=f'output {self.name}', daemon=True)
        self._pump.start()

    def _pump_output(self, popen: subprocess.Popen[bytes]) -> None:
        assert popen.stdout is not None
        for raw in popen.stdout:
            line = raw.decode(errors='replace').rstrip('\n')
            self._lines.append(line)
            if self._output is not None:
                self._output(f'[{self.spec.name}] {line}')
        popen.stdout.close()

    def _join_pump(self) -> None:
        if self._pump is not None:
            self._pump.join(timeout=2.0)
            self._pump = None

    def poll(self) -> int | None:
        """The exit code if the process has ended, else None."""
        return None if self._popen is None else self._popen.poll()

    @property
    def running(self) -> bool:
        return self._popen is not None and self._popen.poll() is None

    def output(self) -> str:
        """The last lines the process printed (stdout and stderr)."""
        return '\n'.join(self._lines)

    def wait(self, timeout_s: float) -> int | None:
        """Wait at most ``timeout_s`` for the process to end; its exit code, or None if it runs on."""
        if self._popen is None:
            raise RuntimeError(f'{self.name} has not been started')
        try:
            return self._popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def send_signal(self, signum: int) -> None:
        """Send a signal to the process, by its pid."""
        if self.running:
            os.kill(self.pid, signum)

    def stop(self, *, sigint_timeout_s: float = 5.0, sigterm_timeout_s: float = 5.0) -> StopResult:
        """SIGINT, wait; SIGTERM, wait; SIGKILL. Returns how it ended."""
        if self._popen is None:
            raise RuntimeError(f'{self.name} has not been started')
        began = time.monotonic()
        used = ''
        for signum, timeout in ((signal.SIGINT, sigint_timeout_s), (signal.SIGTERM, sigterm_timeout_s),
                                (signal.SIGKILL, 10.0)):
            if self._popen.poll() is not None:
                break
            used = signal.Signals(signum).name
            os.kill(self._popen.pid, signum)
            try:
                self._popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self._join_pump()
        return StopResult(self.name, self._popen.pid, self._popen.poll(), used, time.monotonic() - began)
