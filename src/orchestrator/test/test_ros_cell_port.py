"""RosCellPort's reading of the drive's answers: which refusals a later attempt may pass.

A refusal before the tool moved is retryable (the interlocks judge from the robots' latest
status, which can trail them by a moment); a failure once the tool moved never is.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from cell_msgs.action import Countersink

from orchestrator.errors import StepError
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


def test_a_cut_that_succeeded_raises_nothing() -> None:
    _cut(CODES.OK)
