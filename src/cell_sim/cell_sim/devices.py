"""What the simulated devices' nodes share: QoS, the scenario, waits in simulated time."""

from __future__ import annotations

import enum
import time
from collections.abc import Callable
from typing import Any

from rclpy.action.server import ServerGoalHandle
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from cell_common.parameters import descriptor
from cell_sim.scenario import Scenario, load_scenario

JOINT_NAMES = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')

# The truth of the holes: latched, and deep enough that a late camera or
# evaluator gets a whole panel's worth.
TRUTH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=500,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# How finely an action's wait is cut to look at a cancel request, s (simulated).
WAIT_STEP_S = 0.05


def declare_scenario(node: Node) -> Scenario:
    """Declare ``scenario_file`` and ``seed`` and load the scenario they name."""
    node.declare_parameter(
        'scenario_file', '',
        descriptor('Scenario YAML merged over the shipped default (empty: the default).', read_only=True))
    node.declare_parameter(
        'seed', -1,
        descriptor("Seed of the campaign's random draws (-1: the scenario's).", (-1, 2**31 - 1), read_only=True))
    seed = int(node.get_parameter('seed').value)
    overrides = {'seed': seed} if seed >= 0 else None
    return load_scenario(str(node.get_parameter('scenario_file').value) or None, overrides=overrides)


def timed(node: Node, execute: Callable[[ServerGoalHandle], Any]) -> Callable[[ServerGoalHandle], Any]:
    """Wrap an action's execute callback so that its result carries ``duration_s`` (simulated)."""

    def run(goal_handle: ServerGoalHandle) -> Any:
        began = node.get_clock().now()
        result = execute(goal_handle)
        result.duration_s = (node.get_clock().now() - began).nanoseconds / 1e9
        return result

    return run


class WaitOutcome(enum.StrEnum):
    """How :func:`wait_sim` ended (a string: messages name it as is)."""

    DONE = 'done'
    CANCELED = 'canceled'
    SHUTDOWN = 'shutdown'


def wait_sim(node: Node, seconds: float, goal_handle: ServerGoalHandle | None = None,
             on_step: Callable[[float], None] | None = None) -> WaitOutcome:
    """Wait ``seconds`` of simulated time; DONE, CANCELED (the goal) or SHUTDOWN (the node).

    ``on_step(elapsed_s)`` is called at every step (for feedback).
    """
    clock = node.get_clock()
    start = clock.now()
    end = start + Duration(seconds=seconds)
    while True:
        now = clock.now()
        if on_step is not None:
            on_step((now - start).nanoseconds / 1e9)
        if now >= end:
            return WaitOutcome.DONE
        if goal_handle is not None and goal_handle.is_cancel_requested:
            return WaitOutcome.CANCELED
        if not node.context.ok():
            return WaitOutcome.SHUTDOWN
        step = min((end - now).nanoseconds / 1e9, WAIT_STEP_S)
        if not clock.sleep_for(Duration(seconds=step)):
            return WaitOutcome.SHUTDOWN
        time.sleep(0)  # let other threads run between steps
