"""The feed drive's interlocks, as a pure function of what the drive knows.

Each refusal has its own code of cell_msgs/action/Countersink and a message;
a target out of the soft limits is refused, never clamped silently.
"""

from __future__ import annotations

import math

from cell_msgs.action import Countersink
from cell_msgs.msg import RobotStatus


def cut_interlock(*, target_mm: float, panel: int, hole: int, limits_mm: tuple[float, float], cutting: bool,
                  master: RobotStatus | None, slave: RobotStatus | None) -> tuple[int, str] | None:
    """Why a cut to ``target_mm`` at (panel, hole) must not start, or None when it may.

    >>> master = RobotStatus(panel=1, hole=3, clamped=True, pivot=RobotStatus.PIVOT_TOOL)
    >>> slave = RobotStatus(panel=1, hole=3, in_contact=True)
    >>> cut_interlock(target_mm=2.0, panel=1, hole=3, limits_mm=(0.5, 4.0), cutting=False,
    ...               master=master, slave=slave) is None
    True
    >>> cut_interlock(target_mm=9.0, panel=1, hole=3, limits_mm=(0.5, 4.0), cutting=False,
    ...               master=master, slave=slave)[0] == Countersink.Result.TARGET_OUT_OF_LIMITS
    True
    """
    codes = Countersink.Result
    low, high = limits_mm
    if cutting:
        return codes.CUT_RUNNING, 'a cut is already running'
    if not (math.isfinite(target_mm) and low <= target_mm <= high):
        return codes.TARGET_OUT_OF_LIMITS, (
            f'target {target_mm:.3f} mm is outside the soft limits [{low:g}, {high:g}] mm')
    if master is None or slave is None:
        missing = 'master_robot' if master is None else 'slave_robot'
        return codes.ROBOTS_MOVING, f'no status from {missing}: the robots are not known to be still'
    if master.moving or slave.moving:
        return codes.ROBOTS_MOVING, f'the {"master" if master.moving else "slave"} robot is moving'
    if not master.clamped:
        return codes.NOT_CLAMPED, 'the pressure foot does not clamp the panel'
    if not slave.in_contact:
        return codes.SLAVE_NOT_IN_CONTACT, 'the slave anvil is not in contact'
    if master.pivot != RobotStatus.PIVOT_TOOL:
        return codes.PIVOT_NOT_IN_TOOL, 'the pivot is not in TOOL position'
    if (panel, hole) != (master.panel, master.hole) or (panel, hole) != (slave.panel, slave.hole):
        return codes.WRONG_HOLE, (f'the goal is for panel {panel} hole {hole} but the robots are at '
                             f'{master.panel}/{master.hole} (master) and {slave.panel}/{slave.hole} (slave)')
    return None
