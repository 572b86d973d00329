"""RosCellPort's reading of the drive's answers: which refusals a later attempt may pass.

A refusal before the tool moved is retryable (the interlocks judge from the robots' latest
status, which can trail them by a moment); a failure once the tool moved never is. The two
robots' moves run at once, and a move left running by the other's failure is canceled.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from cell_msgs.action import Countersink, MoveToHole

from cell_common.calls import PeerLostError
from orchestrator.errors import CutLostError, StepError
from orchestrator.orchestrator_node import RosCellPort
from orchestrator.procedure import Control

CODES = Countersink.Result


class _Calls:
    """The port's BlockingCalls, answering every goal with one result."""

    def __init__(self, result: Any) -> None:
        self.result = result

    def send_goal(self, *args: Any, **kwargs: Any) -> object:
        return object()

    def action_result(self, *args: Any, **kwargs: Any) -> Any:
        return self.result


def _cut(code: int) -> None:
    node = SimpleNamespace(get_parameter=lambda name: SimpleNamespace(value=5.0))
    result = Countersink.Result(success=code == CODES.OK, code=code, message='as the drive said')
    port = RosCellPort(node, _Calls(result), Control())  # type: ignore[arg-type]
    port.cut('p1h3c1', 1, 3, 1, 2.0)


@pytest.mark.parametrize('code', [CODES.NOT_CLAMPED, CODES.SLAVE_NOT_IN_CONTACT, CODES.PIVOT_NOT_IN_TOOL,
                                  CODES.ROBOTS_MOVING, CODES.CUT_RUNNING, CODES.WRONG_HOLE])
def test_a_refusal_before_the_tool_moved_is_retryable(code: int) -> None:
    with pytest.raises(StepError) as raised:
        _cut(code)
    assert raised.value.retryable and 'as the drive said' in raised.value.reason


@pytest.mark.parametrize('code', [CODES.FAULT, CODES.CANCELED, CODES.TARGET_OUT_OF_LIMITS])
def test_a_failure_of_the_cut_itself_is_not_retried(code: int) -> None:
    with pytest.raises(StepError) as raised:
        _cut(code)
    assert not raised.value.retryable


def test_a_cut_the_drive_started_before_is_a_lost_cut() -> None:
    with pytest.raises(CutLostError) as raised:
        _cut(CODES.ALREADY_CUT)
    assert not raised.value.retryable and 'ALREADY_CUT' in raised.value.reason


def test_a_cut_that_succeeded_raises_nothing() -> None:
    _cut(CODES.OK)


class _MoveCalls:
    """BlockingCalls for two robots' moves, logging the order of sends, waits and cancels."""

    def __init__(self, results: dict[str, Any]) -> None:
        self.results = results  # a Result or an exception, by robot
        self.log: list[tuple[str, str]] = []

    def send_goal(self, action_type: Any, name: str, *args: Any, **kwargs: Any) -> str:
        robot = name.split('/', maxsplit=1)[0]
        self.log.append(('send', robot))
        return robot

    def action_result(self, handle: str, *args: Any, **kwargs: Any) -> Any:
        self.log.append(('result', handle))
        outcome = self.results[handle]
        if isinstance(outcome, Exception):
            raise outcome
        return outcome

    def cancel_goal(self, handle: str, *args: Any) -> None:
        self.log.append(('cancel', handle))


def _move(calls: _MoveCalls) -> _MoveCalls:
    node = SimpleNamespace(get_parameter=lambda name: SimpleNamespace(value=5.0))
    RosCellPort(node, calls, Control()).move_to_hole(1, 3)  # type: ignore[arg-type]
    return calls


OK = MoveToHole.Result(success=True, code=MoveToHole.Result.OK)


def test_both_robots_are_sent_before_either_move_is_awaited() -> None:
    calls = _move(_MoveCalls({'slave_robot': OK, 'master_robot': OK}))
    assert calls.log == [('send', 'slave_robot'), ('send', 'master_robot'),
                         ('result', 'slave_robot'), ('result', 'master_robot')]


def test_a_lost_robot_cancels_the_other_move_and_is_retryable() -> None:
    calls = _MoveCalls({'slave_robot': PeerLostError('the slave left the graph'), 'master_robot': OK})
    with pytest.raises(StepError) as raised:
        _move(calls)
    assert raised.value.retryable
    # the master's goal is canceled, then its end awaited
    assert calls.log[2:] == [('result', 'slave_robot'), ('cancel', 'master_robot'), ('result', 'master_robot')]


def test_a_busy_robot_is_retryable_once_both_moves_ended() -> None:
    busy = MoveToHole.Result(success=False, code=MoveToHole.Result.BUSY, message='already moving')
    with pytest.raises(StepError) as raised:
        _move(_MoveCalls({'slave_robot': OK, 'master_robot': busy}))
    assert raised.value.retryable and 'BUSY' in raised.value.reason
