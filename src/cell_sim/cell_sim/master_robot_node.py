"""master_robot: the KR360 with the spindle end-effector, pressure foot and camera pivot.

Interfaces (relative to the node's namespace), all timing in simulated time:

- ``~/joint_states`` (sensor_msgs/JointState) and ``~/tcp_pose``
  (geometry_msgs/PoseStamped), streamed at ``state_rate_hz``;
- ``~/status`` (cell_msgs/RobotStatus, latched): moving, hole, clamp, pivot;
- action ``~/move_to_hole`` (MoveToHole): a timed move, then the vision
  alignment on the hole; refused while clamped or with the pivot not in TOOL;
- action ``~/clamp`` (Clamp): the pressure foot seats and reaches its force
  (needs the slave in contact, the pivot in TOOL, no motion), or releases
  (refused while a cut runs);
- action ``~/set_pivot`` (SetPivot): TOOL <-> CAMERA, only unclamped.
- subscriptions ``slave_robot/status`` and ``spindle_drive/status`` for those
  interlocks.

The inspection overhead of the paper (7-8 s: release, pivot, capture, pivot
back) is ``pivot_time_s`` twice plus the camera's capture and the clamp.
Every action has feedback and honours cancel.
"""

from __future__ import annotations

import dataclasses
import math

from cell_msgs.action import Clamp, MoveToHole, SetPivot
from cell_msgs.msg import RobotStatus
from rclpy.action import ActionServer, CancelResponse
from rclpy.action.server import ServerGoalHandle

from cell_common.node_main import run_node, threaded_executor
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS, RESULT_KEPT_S
from cell_sim.devices import WaitOutcome, timed, wait_sim
from cell_sim.robot_node import RobotBase, seconds_parameter
from cell_sim.scenario import Process

# What the pressure foot's cylinder can press, N (the scenario's bounds of its clamp force).
FOOT_FORCE_RANGE_N: tuple[float, float] = next(
    f.metadata['range'] for f in dataclasses.fields(Process) if f.name == 'clamp_force_newton')


class MasterRobot(RobotBase):
    """The master robot's controller as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('master_robot', slave=False)
        self.declare_parameter(
            'pivot_time_s', 3.2,
            descriptor('Time to swing the pivot between TOOL and CAMERA, s.', (0.1, 20.0)))
        self.declare_parameter(
            'align_time_s', 0.6,
            descriptor('Vision alignment on the hole after a move, s.', (0.0, 10.0)))
        self.declare_parameter(
            'release_time_s', 0.3,
            descriptor('Time to retract the pressure foot, s.', (0.0, 10.0)))
        self._slave_status: RobotStatus | None = None
        self._spindle_status: RobotStatus | None = None
        self.create_subscription(RobotStatus, 'slave_robot/status', self._on_slave, LATCHED_QOS)
        self.create_subscription(RobotStatus, 'spindle_drive/status', self._on_spindle, LATCHED_QOS)
        self._clamp = ActionServer(
            self, Clamp, '~/clamp', timed(self, self._execute_clamp), callback_group=self.group,
            cancel_callback=lambda _: CancelResponse.ACCEPT, result_timeout=RESULT_KEPT_S)
        self._pivot = ActionServer(
            self, SetPivot, '~/set_pivot', timed(self, self._execute_pivot), callback_group=self.group,
            cancel_callback=lambda _: CancelResponse.ACCEPT, result_timeout=RESULT_KEPT_S)

    def _on_slave(self, status: RobotStatus) -> None:
        self._slave_status = status

    def _on_spindle(self, status: RobotStatus) -> None:
        self._spindle_status = status

    def refuse_move(self, goal: MoveToHole.Goal) -> tuple[int, str] | None:
        if self.status.clamped:
            return MoveToHole.Result.CLAMPED, 'the pressure foot clamps the panel: release it first'
        if self.status.pivot != RobotStatus.PIVOT_TOOL:
            return MoveToHole.Result.FAULT, 'the pivot is not in TOOL position'
        return None

    def finish_move(self, goal: MoveToHole.Goal, goal_handle: ServerGoalHandle) -> WaitOutcome:
        goal_handle.publish_feedback(MoveToHole.Feedback(progress=1.0, phase='align'))
        return wait_sim(self, seconds_parameter(self.get_parameter('align_time_s')), goal_handle,
                        holds=self.clock_holds)

    def _execute_clamp(self, goal_handle: ServerGoalHandle) -> Clamp.Result:
        goal = goal_handle.request
        codes = Clamp.Result
        if self.status.moving:
            return self.end_goal(goal_handle, codes.BUSY, 'the robot is moving')
        if goal.clamp:
            force = goal.force_newton or self.scenario.process.clamp_force_newton
            low, high = FOOT_FORCE_RANGE_N
            if not (math.isfinite(force) and low <= force <= high):
                return self.end_goal(goal_handle, codes.FORCE_NOT_REACHED,
                                     f'clamp force {force!r} N is outside the foot\'s {low:g}-{high:g} N')
            return self._clamp_panel(goal_handle, force)
        spindle = self._spindle_status
        if spindle is not None and spindle.cutting:
            return self.end_goal(goal_handle, codes.CUT_RUNNING, 'a cut is running: the foot stays clamped')
        if not self.status.clamped:
            return self.end_goal(goal_handle, codes.OK, 'already released')
        outcome = wait_sim(self, seconds_parameter(self.get_parameter('release_time_s')), goal_handle,
                           holds=self.clock_holds)
        if outcome != WaitOutcome.DONE:
            return self.end_goal(goal_handle, codes.CANCELED, f'release {outcome}', canceled=True)
        self.publish_status(clamped=False, clamp_force_newton=0.0)
        return self.end_goal(goal_handle, codes.OK, 'released')

    def _clamp_panel(self, goal_handle: ServerGoalHandle, force: float) -> Clamp.Result:
        codes = Clamp.Result
        slave = self._slave_status
        if self.status.hole == 0:
            return self.end_goal(goal_handle, codes.FAULT, 'the master is not at a hole')
        if slave is None or not slave.in_contact or (slave.panel, slave.hole) != (self.status.panel, self.status.hole):
            return self.end_goal(goal_handle, codes.SLAVE_NOT_IN_CONTACT,
                             'the slave is not in contact behind this hole')
        if self.status.pivot != RobotStatus.PIVOT_TOOL:
            return self.end_goal(goal_handle, codes.PIVOT_NOT_IN_TOOL, 'the pivot is not in TOOL position')
        if self.status.clamped:
            return self.end_goal(goal_handle, codes.OK, 'already clamped')
        seat_s = self.scenario.process.clamp_time_s
        self.publish_status(clamp_stamp=self.get_clock().now().to_msg())

        def on_step(elapsed_s: float) -> None:
            fraction = min(elapsed_s / seat_s, 1.0)
            goal_handle.publish_feedback(Clamp.Feedback(
                force_newton=force * fraction,
                foot_position_mm=-self.scenario.process.foot_travel_mm * (1.0 - fraction)))

        outcome = wait_sim(self, seat_s, goal_handle, on_step, holds=self.clock_holds)
        if outcome != WaitOutcome.DONE:
            return self.end_goal(goal_handle, codes.CANCELED, f'clamp {outcome}', canceled=True)
        self.publish_status(clamped=True, clamp_force_newton=force)
        result = self.end_goal(goal_handle, codes.OK, f'clamped at {force:.0f} N')
        result.force_newton = force
        return result

    def _execute_pivot(self, goal_handle: ServerGoalHandle) -> SetPivot.Result:
        position = goal_handle.request.position
        codes = SetPivot.Result
        if position not in (SetPivot.Goal.TOOL, SetPivot.Goal.CAMERA):
            return self.end_goal(goal_handle, codes.INVALID_POSITION, f'no pivot position {position}')
        if self.status.clamped:
            return self.end_goal(goal_handle, codes.CLAMPED, 'the pressure foot clamps the panel')
        spindle = self._spindle_status
        if spindle is not None and spindle.cutting:
            return self.end_goal(goal_handle, codes.CUT_RUNNING, 'a cut is running')
        target = RobotStatus.PIVOT_TOOL if position == SetPivot.Goal.TOOL else RobotStatus.PIVOT_CAMERA
        if self.status.pivot == target:
            result = self.end_goal(goal_handle, codes.OK, 'already there')
            result.position = position
            return result
        self.publish_status(pivot=RobotStatus.PIVOT_MOVING, moving=True)
        duration = seconds_parameter(self.get_parameter('pivot_time_s'))
        outcome = wait_sim(self, duration, goal_handle, lambda elapsed: goal_handle.publish_feedback(
            SetPivot.Feedback(progress=min(elapsed / duration, 1.0))), holds=self.clock_holds)
        if outcome != WaitOutcome.DONE:
            # A stopped pivot swings back to where it came from (TOOL is the safe side).
            self.publish_status(pivot=RobotStatus.PIVOT_TOOL, moving=False)
            return self.end_goal(goal_handle, codes.CANCELED, f'pivot {outcome}', canceled=True)
        self.publish_status(pivot=target, moving=False)
        result = self.end_goal(goal_handle, codes.OK, 'in CAMERA position' if target else 'in TOOL position')
        result.position = position
        return result


def main(args: list[str] | None = None) -> None:
    run_node(MasterRobot, args, threaded_executor, exit_at_once=True)
