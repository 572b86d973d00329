"""The stop request that signals set (cell_common.stop)."""

from __future__ import annotations

import os
import signal
import threading
import time

import pytest

from cell_common.stop import SignalStop, stop_on_signals


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_sets_the_stop_and_the_old_handler_comes_back(signum: int) -> None:
    before = signal.getsignal(signum)
    with stop_on_signals() as stop:
        assert not stop.wait(0.01)
        began = time.monotonic()
        threading.Timer(0.1, os.kill, (os.getpid(), signum)).start()
        assert stop.wait(10.0)  # the handler ran in this thread, inside the wait
        assert time.monotonic() - began < 5.0
    assert signal.getsignal(signum) is before


def test_a_wait_without_timeout_ends_when_another_thread_sets_the_stop() -> None:
    stop = SignalStop()
    waited = threading.Thread(target=stop.wait)
    waited.start()
    stop.set()
    waited.join(timeout=5.0)
    assert not waited.is_alive() and stop.is_set()
