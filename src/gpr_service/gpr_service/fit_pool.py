"""Worker processes for the independent parts of a cold fit (no rclpy here).

A cold fit's calibration (gpr_service.model, stage C) fits the model again on each of its
cross-validation folds: five fits that need nothing of one another nor of the fit on the whole
dataset, some 60 % of a cold fit's time. Python threads do not run them side by side (a fit is
mostly Python-side work under the GIL: two threads took 1.63 s for what one took in 1.68), so
they go to processes. The node's own thread fits the whole dataset meanwhile and then takes back
the folds no worker has begun (model.py's ``_Folds``), so a worker that is slow to start, or one
fewer core, costs nothing but the parallelism.

Every result is the same wherever it is computed (same code, same seeds, a worker limits its
threads as the node does): a campaign's decisions do not depend on this.

A worker is started with ``spawn`` (a fresh interpreter: forking a process that runs DDS threads
is not safe) when the pool is first used, and lives as long as its node: it ignores SIGINT (the
node stops it) and ends itself within a second of its node's death (a SIGKILLed node's
``ProcessPoolExecutor`` worker otherwise lives on, as an orphan, for ever).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from concurrent.futures import ProcessPoolExecutor

from gpr_service.model import limit_threads

# How often a worker checks that its node is alive, s.
PARENT_CHECK_S = 0.5


def make_fit_pool(processes: int, threads: int) -> ProcessPoolExecutor | None:
    """A pool of ``processes`` workers (None for 0: everything in the node's own process)."""
    if processes <= 0:
        return None
    return ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context('spawn'),
                               initializer=_start_worker, initargs=(os.getpid(), threads))


def warm_up(pool: ProcessPoolExecutor) -> None:
    """Start the workers now (their imports take some 2 CPU s), not at the first cold fit."""
    pool.submit(os.getpid)


def _start_worker(parent_pid: int, threads: int) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    limit_threads(threads)
    threading.Thread(target=_end_with, args=(parent_pid,), name='parent-watch', daemon=True).start()


def _end_with(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(PARENT_CHECK_S)
    os._exit(0)
