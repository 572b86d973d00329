"""Every interlock of the feed drive refuses with its own code and a message."""

from __future__ import annotations

import math

import pytest
from cell_msgs.action import Countersink
from cell_msgs.msg import RobotStatus

from cell_sim.interlocks import cut_interlock

CODES = Countersink.Result


def ready() -> tuple[RobotStatus, RobotStatus]:
    master = RobotStatus(robot='master', panel=2, hole=7, clamped=True, pivot=RobotStatus.PIVOT_TOOL)
    slave = RobotStatus(robot='slave', panel=2, hole=7, in_contact=True)
    return master, slave


def check(target: float = 2.0, cutting: bool = False, hole: int = 7, **changes: object) -> tuple[int, str] | None:
    master, slave = ready()
    for key, value in changes.items():
        owner, field = key.split('__')
        setattr(master if owner == 'master' else slave, field, value)
    return cut_interlock(target_mm=target, panel=2, hole=hole, limits_mm=(0.5, 4.0), cutting=cutting,
                         master=master, slave=slave)


def test_a_ready_cell_may_cut() -> None:
    assert check() is None


@pytest.mark.parametrize(('kwargs', 'code', 'words'), [
    ({'target': 4.5}, CODES.TARGET_OUT_OF_LIMITS, 'outside the soft limits'),
    ({'target': 0.1}, CODES.TARGET_OUT_OF_LIMITS, 'outside the soft limits'),
    ({'target': math.nan}, CODES.TARGET_OUT_OF_LIMITS, 'outside the soft limits'),
    ({'cutting': True}, CODES.CUT_RUNNING, 'already running'),
    ({'master__clamped': False}, CODES.NOT_CLAMPED, 'does not clamp'),
    ({'slave__in_contact': False}, CODES.SLAVE_NOT_IN_CONTACT, 'not in contact'),
    ({'master__pivot': RobotStatus.PIVOT_CAMERA}, CODES.PIVOT_NOT_IN_TOOL, 'TOOL'),
    ({'master__pivot': RobotStatus.PIVOT_MOVING}, CODES.PIVOT_NOT_IN_TOOL, 'TOOL'),
    ({'master__moving': True}, CODES.ROBOTS_MOVING, 'master robot is moving'),
    ({'slave__moving': True}, CODES.ROBOTS_MOVING, 'slave robot is moving'),
    ({'hole': 8}, CODES.WRONG_HOLE, 'the goal is for panel 2 hole 8'),
    ({'slave__hole': 9}, CODES.WRONG_HOLE, '2/9 (slave)'),
])
def test_each_interlock_has_its_code_and_message(kwargs: dict[str, object], code: int, words: str) -> None:
    refusal = check(**kwargs)  # type: ignore[arg-type]
    assert refusal is not None
    assert refusal[0] == code and words in refusal[1]


def test_unknown_robot_state_refuses() -> None:
    refusal = cut_interlock(target_mm=2.0, panel=2, hole=7, limits_mm=(0.5, 4.0), cutting=False,
                            master=None, slave=ready()[1])
    assert refusal is not None and 'no status from master_robot' in refusal[1]
