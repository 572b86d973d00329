"""A stop request that SIGINT and SIGTERM set, safe to set from a signal handler.

``stop_on_signals()`` for a command that runs until Ctrl-C or SIGTERM (``cell launch``, ``cell run``,
``cell bag record/play``); what it yields is a :class:`StopRequest`, as a ``threading.Event`` is.
"""

from __future__ import annotations

import contextlib
import signal
import time
from collections.abc import Iterator
from typing import Protocol

# The longest sleep of SignalStop.wait: how late a wait sees the stop, at worst, s.
WAIT_STEP_S = 0.05


class StopRequest(Protocol):
    """What a wait looks at to end early: a ``threading.Event`` or a :class:`SignalStop`."""

    def is_set(self) -> bool: ...

    def wait(self, timeout: float | None = None) -> bool: ...


class SignalStop:
    """A stop request that a signal handler may set: setting it takes no lock.

    A Python signal handler runs in the main thread between two bytecodes, which can be inside
    ``threading.Event.wait`` while that thread holds the Event's lock (Condition.wait calls Python
    methods with it held); ``Event.set()`` in the handler then waits on that lock forever. A
    ``cell launch`` that never stopped after SIGTERM in a CI run fits that. ``wait`` sleeps in
    steps of at most ``WAIT_STEP_S``.
    """

    def __init__(self) -> None:
        self._set = False

    def set(self) -> None:
        self._set = True

    def is_set(self) -> bool:
        return self._set

    def wait(self, timeout: float | None = None) -> bool:
        deadline = None if timeout is None else time.monotonic() + timeout
        while not self._set:
            left = WAIT_STEP_S if deadline is None else min(deadline - time.monotonic(), WAIT_STEP_S)
            if left <= 0.0:
                break
            time.sleep(left)
        return self._set


@contextlib.contextmanager
def stop_on_signals() -> Iterator[SignalStop]:
    """A :class:`SignalStop` that SIGINT and SIGTERM set while the block runs; the previous handlers after."""
    stop = SignalStop()
    previous = {signum: signal.signal(signum, lambda *_: stop.set()) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
