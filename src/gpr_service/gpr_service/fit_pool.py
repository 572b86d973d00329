"""Worker processes for the independent parts of a cold fit (no rclpy here).

A cold fit's calibration (gpr_service.model, stage C) fits the model again on each of its
cross-validation folds: five fits that need nothing of one another nor of the fit on the whole
dataset, some 60 % of a cold fit's time. Python threads do not run them side by side (a fit is
mostly Python-side work under the GIL: two threads took 1.63 s for what one took in 1.68), so
they go to processes. The node's own thread fits the whole dataset meanwhile and then takes back
the folds still waiting for a worker (model.py's ``_Folds``), so a worker that is slow to start, or
one fewer core, costs nothing but the parallelism; a worker that dies, only time (the pool starts
again at the next cold fit and says so).

Every result is the same wherever it is computed (same code, same seeds, a worker limits its
threads as the node does): a campaign's decisions do not depend on this.

A worker is started with ``spawn`` (a fresh interpreter: forking a process that runs DDS threads
is not safe) when the pool is first used, and lives as long as its node: it ignores SIGINT (the
node stops it) and ends itself within ``PARENT_CHECK_S`` of its node's death (a SIGKILLed node's
``ProcessPoolExecutor`` worker otherwise lives on, as an orphan, for ever), without the
interpreter's teardown.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from gpr_service.model import limit_threads

# How often a worker checks that its node is alive, s.
PARENT_CHECK_S = 0.1


class FitPool(Executor):
    """A ``ProcessPoolExecutor`` of spawned workers that starts again when a worker died: the first
    submit after that gets a new pool (``on_restart`` is told), the fits that were under way fall
    back to the node's own process (model.py)."""

    def __init__(self, processes: int, threads: int, on_restart: Callable[[str], None] | None = None) -> None:
        self._processes, self._threads, self._on_restart = processes, threads, on_restart
        self._pool = self._make()
        self.restarts = 0

    def _make(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(self._processes, mp_context=multiprocessing.get_context('spawn'),
                                   initializer=_start_worker, initargs=(os.getpid(), self._threads))

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        try:
            return self._pool.submit(fn, *args, **kwargs)
        except BrokenProcessPool as error:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool, self.restarts = self._make(), self.restarts + 1
            if self._on_restart is not None:
                self._on_restart(f'a fit worker died ({error}): new workers started')
            return self._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._pool.shutdown(wait=wait, cancel_futures=cancel_futures)


def make_fit_pool(processes: int, threads: int, on_restart: Callable[[str], None] | None = None) -> FitPool | None:
    """A pool of ``processes`` workers (None for 0: everything in the node's own process)."""
    if processes <= 0:
        return None
    return FitPool(processes, threads, on_restart)


def warm_up(pool: Executor) -> None:
    """Start the workers now (their imports take some 2 CPU s), not at the first cold fit."""
    pool.submit(os.getpid)


def _start_worker(parent_pid: int, threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_threads(threads)
    # A worker has nothing to finalise, and tearing torch down took 0.8 s, during which the node's
    # launcher waited for the output pipe the worker shares with it: the first atexit step ends it.
    atexit.register(os._exit, 0)
    threading.Thread(target=_end_with, args=(parent_pid,), name='parent-watch', daemon=True).start()


def _end_with(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_CHECK_S)
    os._exit(0)
