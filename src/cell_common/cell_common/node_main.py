"""The main of every node of the cell: spin until SIGINT/SIGTERM or shutdown, then end cleanly.

A signal may land at any moment, and each of these ends with exit code 0:

- while the node is still being constructed (it is already visible in the graph then, so a
  launcher or a test may well stop it there): construction is abandoned. After SIGTERM rclpy
  shuts the context down and the next entity the constructor makes fails with whatever rcl
  says (an ActionServer half made raised ValueError in CI), so any error of the constructor
  once the context is shut down is that shutdown;
- while spinning: the usual KeyboardInterrupt or ExternalShutdownException;
- while the executor takes a message: rclpy then raises RuntimeError from the take
  (ros/joint_state_publisher#117); once the context is shut down it is the shutdown, not an
  error, and any other RuntimeError is raised. The take can fail a moment before rclpy's signal
  handling shuts the context down (a DAQ in CI did, so exiting 1), so the context gets
  ``SHUTDOWN_RACE_S`` to follow before the error counts as one;
- while cleaning up: rclpy's SIGINT handler shuts the context down at once (the spin ends with
  ExternalShutdownException) and then hands the signal on to Python, whose KeyboardInterrupt can
  arrive a moment later, inside the cleanup. So SIGINT is ignored once cleanup begins, and an
  interrupted cleanup step is finished;
- before rclpy's signal thread is done: on SIGINT Python's KeyboardInterrupt can come first, while
  rclpy's own thread is still triggering the executors' signal guard conditions and then shutting
  the context down (rclpy 7.1 does both without a lock against their destruction). A cleanup
  that destroys the executor under it can free a guard condition the thread is still
  triggering: the likely cause of an orchestrator's death in CI ("malloc_consolidate():
  unaligned fastbin chunk detected", SIGABRT 0.08 s after SIGINT; not reproduced in 200 local
  SIGINTs). So after a KeyboardInterrupt the cleanup first waits (up to ``SHUTDOWN_RACE_S``)
  for that thread's shutdown, which comes after its triggers;
- while a callback sleeps on the ROS clock (an action waiting out simulated time, the clock gone
  with its own node): rclpy's signal handler shuts the rcl context down without running the
  Python context's on-shutdown callbacks (``try_shutdown`` skips them once the context is not
  ok), so nothing would wake that sleep and ``executor.shutdown`` would wait for it forever (a
  master_robot in a move outlived its killed launcher so). The cleanup runs them first.

A node started by the cell's launcher gets SIGTERM from the kernel when the launcher dies (even
by SIGKILL); should it still be alive ``ORPHAN_GRACE_S`` later (seen once: a spindle_drive that
went on spinning), it ends itself with ``os._exit``, so that no node outlives its launcher.

With ``exit_at_once`` (every node of the cell) the process ends by ``os._exit`` once cleaned up,
without the interpreter's teardown of its modules (:func:`exit_now`).

:func:`keep_freed_memory` makes a node keep the memory it frees (the camera calls it: it makes
and drops arrays of megabytes for every image).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, NoReturn

import rclpy
from rclpy.action import ActionClient, ActionServer
from rclpy.context import Context
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.task import Task

from cell_common.executors import multi_threaded_executor, single_threaded_executor

# The launcher's pid in a node it started (set by cell_bringup.process, which names it alike).
PARENT_PID_VARIABLE = 'CELL_LAUNCHER_PID'
# How long an orphaned node may take to end cleanly before it ends itself, s.
ORPHAN_GRACE_S = 10.0
EXIT_ORPHANED = 70
# How long a RuntimeError from a take, or a KeyboardInterrupt, waits for the shutdown of its signal, s.
SHUTDOWN_RACE_S = 1.0

# How long the executor's thread waits for a worker to start the callback it was handed, s.
HAND_OVER_S = 0.002


class _HandOverPool:
    """The thread pool of a MultiThreadedExecutor, made to wait until a worker starts each callback.

    rclpy's MultiThreadedExecutor (Jazzy) submits a ready callback to its pool and goes straight back
    to its loop, where the callback, not yet started, is found ready again and again until a worker
    gets the GIL to start it (ros2/rclpy#1223, #1452). With /clock at 100 Hz an idle node burnt
    20-80 % of a core that way; waiting here, sleeping, until the callback has started (or
    ``HAND_OVER_S`` passed, when every worker is busy) costs what a single-threaded executor does.
    """

    def __init__(self, pool: ThreadPoolExecutor) -> None:
        self._pool = pool

    def submit(self, handler: Task, *args: Any, **kwargs: Any) -> Future[Any]:
        future = self._pool.submit(handler, *args, **kwargs)
        give_up = time.monotonic() + HAND_OVER_S
        while not (handler.executing() or handler.done()) and time.monotonic() < give_up:
            time.sleep(0.0001)
        return future


def threaded_executor(num_threads: int | None = None, context: Context | None = None) -> MultiThreadedExecutor:
    """A MultiThreadedExecutor without its busy loop (see _HandOverPool), with the cheaper wait."""
    executor = multi_threaded_executor(num_threads, context)
    executor._executor = _HandOverPool(executor._executor)  # type: ignore[assignment]
    return executor


# glibc's mallopt parameters (malloc.h).
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3


def keep_freed_memory() -> bool:
    """Make glibc's malloc keep freed memory in the process instead of giving it back at once.

    By default an array of megabytes comes from its own mmap and goes back to the kernel when
    freed (or the heap top is trimmed), so the next one of the same size page-faults all of its
    pages in again: a rendered image makes a dozen such arrays, and a fifth of its time went to
    those faults (57 ms a render, 45 with this). Arrays up to 32 MB (glibc's largest mmap
    threshold) now come from the heap, which grows 64 MB at a time and is trimmed only past 1 GB
    free; a process keeps its peak heap. One panel at --rtf max: the camera 11.9 -> 8.9 CPU s,
    the campaign 50.6 -> 45.7 s. Only the camera calls it: set in every node, a gpr node once
    died of SIGSEGV on SIGINT in a clean-clone CI run (not reproduced; not known to be the cause).
    False where the C library is not glibc (nothing changed).
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's own C library, already loaded
    except (OSError, AttributeError):
        return False
    return all(mallopt(option, value) for option, value in (
        (_M_MMAP_THRESHOLD, 32 << 20), (_M_TRIM_THRESHOLD, 1 << 30), (_M_TOP_PAD, 64 << 20)))


def run_node(make_node: Callable[[], Node], args: list[str] | None = None,
             make_executor: Callable[[], Executor] = single_threaded_executor, *,
             exit_at_once: bool = False) -> None:
    """``rclpy.init``, build the node, spin it with a new executor, and always clean up.

    ``exit_at_once``: once cleaned up, end the process without the interpreter's finalisation
    (:func:`exit_now`), for a node that keeps nothing for its exit.
    """
    _watch_launcher()
    rclpy.init(args=args)
    node: Node | None = None
    executor: Executor | None = None
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except KeyboardInterrupt:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second SIGINT must not end this wait
        _shut_down_within(SHUTDOWN_RACE_S)  # rclpy's signal thread first (see the module doc)
    except ExternalShutdownException:
        pass
    except Exception as error:
        # Any error of a constructor may be the shutdown's; afterwards only a take's RuntimeError.
        constructing = node is None
        if not ((constructing or isinstance(error, RuntimeError)) and _shut_down_within(SHUTDOWN_RACE_S)):
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # also drops a KeyboardInterrupt still pending
        _clean_up(executor, node)
    if exit_at_once:
        exit_now()


def exit_now(code: int = 0) -> NoReturn:
    """End the process now: stdout and stderr flushed, no atexit handlers, no module teardown.

    A normal exit tears every module down: 0.15-0.25 s for a node of the cell, 0.8 s for the gpr's
    torch and GPyTorch (and as long again for its fit worker, whose output pipe the launcher waits
    on), and a campaign stops its nodes one by one. Only for a node that keeps nothing for its exit:
    the cell's nodes write what must outlive them as it happens (the journals fsync'ed, the clock's
    time file by pwrite, the robots' state by rename, the gpr's models at every Train).
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(code)


def _shut_down_within(timeout_s: float) -> bool:
    """Whether the default context is, or within ``timeout_s`` becomes, shut down."""
    give_up = time.monotonic() + timeout_s
    while rclpy.ok():
        if time.monotonic() >= give_up:
            return False
        time.sleep(0.01)
    return True


def _watch_launcher() -> None:
    """If the cell's launcher started this node, end it once orphaned and not gone after the grace."""
    launcher = os.environ.get(PARENT_PID_VARIABLE, '')
    if not launcher.isdigit() or os.getppid() != int(launcher):
        return

    def watch() -> None:
        while os.getppid() == int(launcher):
            time.sleep(1.0)
        time.sleep(ORPHAN_GRACE_S)
        os._exit(EXIT_ORPHANED)

    threading.Thread(target=watch, name='orphan_watch', daemon=True).start()


def _wake_sleepers() -> None:
    """Run the default context's on-shutdown callbacks if its rcl context was shut down without them."""
    context = rclpy.get_default_context()
    if not context.ok():
        context._call_on_shutdown_callbacks()  # private: rclpy has no public way (see the module doc)


def _destroy_context() -> None:
    """Finalise the default context now, not at the interpreter's exit (which may never collect it):
    its DDS participant then says goodbye, and the other processes drop this node at once instead of
    at the end of its lease (20 s; a test saw a SIGTERMed node listed 10 s after its exit)."""
    context = rclpy.get_default_context()
    if context.handle is not None and not context.ok():
        context.destroy()


def _destroy_actions(node: Node) -> None:
    """Destroy the node's action servers and clients, which rclpy's ``destroy_node`` leaves to the
    garbage collector: they hold the node's handle, and with it the DDS participant, whose goodbye
    (``_destroy_context``) then waited for the interpreter's teardown. A node ended by
    :func:`exit_now` without them stayed listed in the graph until its lease ran out."""
    for waitable in list(node.waitables):
        if isinstance(waitable, (ActionServer, ActionClient)):
            waitable.destroy()


def _clean_up(executor: Executor | None, node: Node | None) -> None:
    """Shut down executor, node and context; each step is idempotent, so an interrupted one is redone."""
    for step in (_wake_sleepers, executor.shutdown if executor is not None else None,
                 (lambda: _destroy_actions(node)) if node is not None else None,
                 node.destroy_node if node is not None else None,
                 rclpy.try_shutdown, _destroy_context):
        while step is not None:
            try:
                step()
                break
            except KeyboardInterrupt:
                continue
