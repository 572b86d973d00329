"""What the simulated devices' nodes share: QoS, the scenario, waits in simulated time."""

from __future__ import annotations

import enum
import threading
from collections.abc import Callable
from typing import Any

from rclpy.action.server import ServerGoalHandle
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from cell_common.parameters import descriptor
from cell_sim.clock_holds import ClockHolds
from cell_sim.scenario import Scenario, load_scenario

JOINT_NAMES = ('a1', 'a2', 'a3', 'a4', 'a5', 'a6')

# The truth of the holes: latched, and deep enough that a late camera or
# evaluator gets a whole panel's worth.
TRUTH_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=500,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
# How often a wait reports its progress (on_step), s (simulated).
WAIT_STEP = Duration(seconds=0.05)
# How often a wait looks at the time and at a cancel request when the clock does not move, s (wall).
WAIT_POLL_S = 0.05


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
             on_step: Callable[[float], None] | None = None, *, holds: ClockHolds | None = None) -> WaitOutcome:
    """Wait ``seconds`` of simulated time; DONE, CANCELED (the goal) or SHUTDOWN (the node).

    ``on_step(elapsed_s)`` is called at every step (for feedback). With ``holds`` the wait holds the
    clock at its end (at ``--rtf max`` the clock then goes straight there; cell_sim.clock_holds).
    """
    clock = node.get_clock()
    start = clock.now()
    end = start + Duration(seconds=seconds)
    if holds is None:
        return _wait_until(node, start, end, goal_handle, on_step)
    with holds.holding('wait', end):
        return _wait_until(node, start, end, goal_handle, on_step)


def _wait_until(node: Node, start: Time, end: Time, goal_handle: ServerGoalHandle | None,
                on_step: Callable[[float], None] | None) -> WaitOutcome:
    # Woken by every change of the clock, through a jump callback registered before the first
    # reading. rclpy's sleep_until registers its own only after the caller has read the time: a clock
    # that reaches `end` in between, and is held there by this very wait (--rtf max), never wakes it.
    clock = node.get_clock()
    changed = threading.Event()
    threshold = JumpThreshold(min_forward=Duration(nanoseconds=1), min_backward=None, on_clock_change=True)
    stepped: Time | None = None
    with clock.create_jump_callback(threshold, post_callback=lambda _jump: changed.set()):
        while True:
            changed.clear()
            now = clock.now()
            if on_step is not None and (stepped is None or now >= end or now - stepped >= WAIT_STEP):
                stepped = now
                on_step((now - start).nanoseconds / 1e9)
            if now >= end:
                return WaitOutcome.DONE
            if goal_handle is not None and goal_handle.is_cancel_requested:
                return WaitOutcome.CANCELED
            if not node.context.ok():
                return WaitOutcome.SHUTDOWN
            # Bounded, for a clock that does not jump (system time) and to see a cancel request.
            changed.wait(min(WAIT_POLL_S, (end - now).nanoseconds / 1e9))
