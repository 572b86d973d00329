"""run_node: a signal at any moment of a node's life ends it cleanly; real errors still raise."""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Iterator

import pytest
import rclpy
from cell_msgs.action import Countersink
from rclpy.action import ActionServer
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from cell_common.node_main import run_node, threaded_executor


@pytest.fixture(autouse=True)
def _restore_sigint() -> Iterator[None]:
    """run_node ignores SIGINT from its cleanup on (its process ends there); pytest's must not."""
    previous = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, previous)


def test_an_interrupt_during_construction_ends_cleanly() -> None:
    built: list[Node] = []

    def make() -> Node:
        built.append(Node('half_built'))
        raise KeyboardInterrupt  # SIGINT while the constructor still declares its interfaces

    run_node(make, [])
    assert built and not rclpy.ok()


def test_a_shutdown_during_construction_ends_cleanly_whatever_rcl_raises() -> None:
    """SIGTERM shuts the context down; the next entity fails (an ActionServer with ValueError, CI)."""
    def make() -> Node:
        node = Node('half_built_action')
        rclpy.shutdown()  # what rclpy's SIGTERM handler does, between two entities
        ActionServer(node, Countersink, 'countersink', lambda goal: Countersink.Result())
        return node

    run_node(make, [])
    assert not rclpy.ok()


def test_an_error_of_a_constructor_in_a_live_context_is_raised() -> None:
    def make() -> Node:
        Node('misconfigured')
        raise ValueError('a bad parameter')

    with pytest.raises(ValueError, match='a bad parameter'):
        run_node(make, [])
    assert not rclpy.ok()


def test_an_interrupt_while_spinning_ends_cleanly() -> None:
    class Interrupted(Node):
        def __init__(self) -> None:
            super().__init__('interrupted')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            raise KeyboardInterrupt

    run_node(Interrupted, [])
    assert not rclpy.ok()


def test_the_cleanup_after_an_interrupt_waits_for_the_signal_threads_shutdown() -> None:
    """On SIGINT Python's KeyboardInterrupt can come before rclpy's signal thread has triggered the
    executors' guard conditions and shut the context down: the executor is destroyed only after."""
    context_ok_at_shutdown: list[bool] = []

    class Recording(SingleThreadedExecutor):
        def shutdown(self, timeout_sec: float | None = None) -> bool:
            context_ok_at_shutdown.append(rclpy.ok())
            return super().shutdown(timeout_sec)

    class Interrupted(Node):
        def __init__(self) -> None:
            super().__init__('interrupted_early')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            threading.Timer(0.3, rclpy.try_shutdown).start()  # the signal thread's shutdown, late
            raise KeyboardInterrupt

    began = time.monotonic()
    run_node(Interrupted, [], Recording)
    assert context_ok_at_shutdown == [False] and time.monotonic() - began < 5.0


def test_a_runtime_error_of_a_live_node_is_raised() -> None:
    class Broken(Node):
        def __init__(self) -> None:
            super().__init__('broken')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            raise RuntimeError('a real bug')

    with pytest.raises(RuntimeError, match='a real bug'):
        run_node(Broken, [])
    assert not rclpy.ok()


def test_a_take_failing_just_before_the_shutdown_ends_cleanly() -> None:
    """A take's RuntimeError may come before rclpy's signal handling shut the context down (CI, daq exit 1)."""
    class RacedTake(Node):
        def __init__(self) -> None:
            super().__init__('raced_take')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            threading.Timer(0.2, rclpy.try_shutdown).start()  # the shutdown, a moment late
            raise RuntimeError('Unable to convert call argument')

    run_node(RacedTake, [])
    assert not rclpy.ok()


def test_an_interrupt_arriving_during_cleanup_is_absorbed() -> None:
    """The KeyboardInterrupt of the SIGINT that ended the spin may land in the cleanup (CI, gpr exit -2)."""
    shutdowns: list[int] = []

    class LateInterrupt(SingleThreadedExecutor):
        def shutdown(self, timeout_sec: float | None = None) -> bool:
            shutdowns.append(1)
            if len(shutdowns) == 1:
                raise KeyboardInterrupt
            return super().shutdown(timeout_sec)

    class Stops(Node):
        def __init__(self) -> None:
            super().__init__('stops')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            raise KeyboardInterrupt

    run_node(Stops, [], LateInterrupt)
    assert len(shutdowns) == 2 and not rclpy.ok()
    assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN


def test_the_threaded_executor_still_runs_callbacks_side_by_side() -> None:
    """threaded_executor's hand-over wait keeps a blocked callback from holding up the others."""
    rclpy.init()
    try:
        node = Node('side_by_side')
        group = ReentrantCallbackGroup()
        other_ran = threading.Event()
        started: list[bool] = []
        waited: list[bool] = []

        def blocking() -> None:
            if not started:  # once: later ticks return at once and keep the second worker free
                started.append(True)
                waited.append(other_ran.wait(timeout=5.0))  # only another worker can set it

        node.create_timer(0.01, blocking, callback_group=group)
        node.create_timer(0.05, other_ran.set, callback_group=group)
        executor = threaded_executor(num_threads=2)
        executor.add_node(node)
        deadline = time.monotonic() + 5.0
        while not waited and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        executor.shutdown()
        node.destroy_node()
        assert waited == [True]
    finally:
        rclpy.try_shutdown()


FAULTS_OF_FRESH_ARRAYS = """
import resource, sys
from cell_common.node_main import keep_freed_memory
if sys.argv[1] == 'keep':
    assert keep_freed_memory()
def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    arrays = [b'\\x01' * (10 << 20) for _ in range(3)]  # 30 MB, every page written, as a render's
    after = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    del arrays
    return after - before
faults(); faults()
print(faults())
"""


def test_freed_memory_is_kept_so_new_arrays_do_not_fault_their_pages_in() -> None:
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    def faults(mode: str) -> int:
        done = subprocess.run([sys.executable, '-c', FAULTS_OF_FRESH_ARRAYS, mode], capture_output=True, text=True,
                              check=True, timeout=60)
        return int(done.stdout.split()[-1])

    # 7680 pages: glibc's default gives them back when freed and faults them in again.
    assert faults('default') > 1000
    assert faults('keep') < 100


EXITS_AT_ONCE = """
import atexit, sys
import rclpy
from rclpy.node import Node
from cell_common.node_main import run_node
class Stops(Node):
    def __init__(self):
        super().__init__('exits_at_once')
        self.create_timer(0.01, rclpy.shutdown)  # as a shutdown by signal: the spin ends
atexit.register(print, 'the interpreter finalised')
print('spun', end='')  # buffered: exit_now flushes it
run_node(Stops, [], exit_at_once=sys.argv[1] == 'yes')
"""


@pytest.mark.parametrize('at_once', [True, False])
def test_a_node_that_exits_at_once_skips_the_finalisation_and_loses_no_output(at_once: bool) -> None:
    import subprocess  # noqa: PLC0415
    import sys  # noqa: PLC0415

    done = subprocess.run([sys.executable, '-c', EXITS_AT_ONCE, 'yes' if at_once else 'no'], capture_output=True,
                          text=True, check=False, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('spun')
    assert ('the interpreter finalised' in done.stdout) is not at_once
