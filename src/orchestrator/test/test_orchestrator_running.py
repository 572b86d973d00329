"""The orchestrator's "is a campaign running?": a campaign whose final state is out is over.

The procedure publishes DONE, ABORTED or FAULT a few lines before its worker thread returns; a
start request that follows the final state at once (a loaded host, seen in CI) must be accepted.
"""

from __future__ import annotations

import threading
import time
from types import SimpleNamespace

from orchestrator.orchestrator_node import Orchestrator
from orchestrator.procedure import RunOutcome


def _worker(procedure: SimpleNamespace, finish: threading.Event, tail_s: float) -> threading.Thread:
    def run() -> None:
        finish.wait(10.0)
        procedure.outcome = RunOutcome.DONE  # the final state is out ...
        time.sleep(tail_s)  # ... and the worker still logs its timings
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_a_campaign_in_its_last_lines_is_not_running() -> None:
    procedure = SimpleNamespace(outcome=RunOutcome.IDLE)
    finish = threading.Event()
    node = SimpleNamespace(_procedure=procedure, _worker=_worker(procedure, finish, 0.3))
    assert Orchestrator._running(node)  # type: ignore[arg-type]
    finish.set()
    while procedure.outcome is RunOutcome.IDLE:
        time.sleep(0.01)
    assert not Orchestrator._running(node)  # type: ignore[arg-type]


def test_a_campaign_still_cutting_is_running_at_once() -> None:
    procedure = SimpleNamespace(outcome=RunOutcome.IDLE)
    finish = threading.Event()
    node = SimpleNamespace(_procedure=procedure, _worker=_worker(procedure, finish, 0.0))
    began = time.monotonic()
    assert Orchestrator._running(node)  # type: ignore[arg-type]
    assert time.monotonic() - began < 0.5
    finish.set()
    node._worker.join(5.0)
    assert not Orchestrator._running(node)  # type: ignore[arg-type]
