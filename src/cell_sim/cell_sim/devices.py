"""What the simulated devices' nodes share: joint names, QoS, placeholder goals."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.action.server import ServerGoalHandle
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

JOINT_NAMES = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')

# State topics are latched: a late subscriber gets the last value.
LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def not_simulated_yet(action_type: Any, device: str) -> Callable[[ServerGoalHandle], Any]:
    """An execute callback that aborts every goal with ``FAULT`` and says why.

    Stands in for a device motion that the process model (issue #3) has not
    simulated yet, so that a client gets an explicit answer, never a hang.
    """

    def execute(goal_handle: ServerGoalHandle) -> Any:
        goal_handle.abort()
        result = action_type.Result()
        result.success = False
        result.code = action_type.Result.FAULT
        result.message = f'{device}: {action_type.__name__} is not simulated yet (issue #3)'
        return result

    return execute
