"""What the master and slave robots' nodes share: state streams, status, the move to a hole."""

from __future__ import annotations

import threading
from typing import Any

from cell_msgs.action import Clamp, MoveToHole, SetPivot
from cell_msgs.msg import RobotStatus
from geometry_msgs.msg import PoseStamped
from rclpy.action import ActionServer, CancelResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS
from cell_sim.devices import JOINT_NAMES, WaitOutcome, declare_scenario, timed, wait_sim
from cell_sim.kinematics import distance_mm, interpolate, joint_angles_rad, tcp_position_mm
from cell_sim.process_model import ProcessModel


def seconds_parameter(parameter: Any) -> float:
    return float(parameter.value)


class RobotBase(Node):
    """A robot's state streams and its move to a hole: what master and slave share."""

    def __init__(self, name: str, *, slave: bool) -> None:
        super().__init__(name)
        self.scenario = declare_scenario(self)
        self.model = ProcessModel(self.scenario)
        self._slave = slave
        self.declare_parameter(
            'state_rate_hz', 50.0,
            descriptor('Rate of the joint-state and TCP-pose streams, Hz (simulated time).', (0.1, 500.0),
                       read_only=True))
        self.declare_parameter(
            'speed_mm_per_s', 250.0,
            descriptor('TCP speed of a move between holes, mm/s.', (10.0, 2000.0)))
        self.declare_parameter(
            'settle_time_s', 0.8,
            descriptor('Settling time added to every move, s.', (0.0, 10.0)))
        self.lock = threading.Lock()
        self.status = RobotStatus(robot=name, pivot=RobotStatus.PIVOT_TOOL)
        self.position_mm = tcp_position_mm(self.scenario.layout, None, slave=slave)
        self.group = ReentrantCallbackGroup()
        self._joint_states = self.create_publisher(JointState, '~/joint_states', 10)
        self._tcp_pose = self.create_publisher(PoseStamped, '~/tcp_pose', 10)
        self._status = self.create_publisher(RobotStatus, '~/status', LATCHED_QOS)
        self._move = ActionServer(
            self, MoveToHole, '~/move_to_hole', timed(self, self._execute_move), callback_group=self.group,
            cancel_callback=lambda _: CancelResponse.ACCEPT)
        self.create_timer(1.0 / float(self.get_parameter('state_rate_hz').value), self._publish_state)
        self.publish_status()

    def publish_status(self, **changes: Any) -> None:
        """Change the status fields given and publish it."""
        with self.lock:
            for key, value in changes.items():
                setattr(self.status, key, value)
            self.status.header.stamp = self.get_clock().now().to_msg()
            self._status.publish(self.status)

    def _publish_state(self) -> None:
        stamp = self.get_clock().now().to_msg()
        position = self.position_mm
        joints = JointState(name=list(JOINT_NAMES), position=joint_angles_rad(position))
        joints.header.stamp = stamp
        self._joint_states.publish(joints)
        pose = PoseStamped()
        pose.header.stamp = stamp
        pose.header.frame_id = 'cell'
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (c / 1000.0 for c in position)
        pose.pose.orientation.w = 1.0
        self._tcp_pose.publish(pose)

    def refuse_move(self, goal: MoveToHole.Goal) -> tuple[int, str] | None:
        """An interlock that forbids this move (code, message), or None."""
        del goal
        return None

    def _execute_move(self, goal_handle: ServerGoalHandle) -> MoveToHole.Result:
        goal = goal_handle.request
        try:
            site = self.model.site(goal.panel, goal.hole)
        except ValueError as error:
            return self.end_goal(goal_handle, MoveToHole.Result.INVALID_HOLE, str(error))
        refusal = self.refuse_move(goal)
        if refusal is None and self.status.moving:
            refusal = (MoveToHole.Result.BUSY, f'{self.get_name()} is already moving')
        if refusal is not None:
            return self.end_goal(goal_handle, *refusal)
        start, end = self.position_mm, tcp_position_mm(self.scenario.layout, site, slave=self._slave)
        travel_s = distance_mm(start, end) / float(self.get_parameter('speed_mm_per_s').value)
        duration = travel_s + seconds_parameter(self.get_parameter('settle_time_s'))
        self.publish_status(moving=True, panel=0, hole=0, in_contact=False)

        def on_step(elapsed_s: float) -> None:
            fraction = min(elapsed_s / duration, 1.0) if duration > 0 else 1.0
            self.position_mm = interpolate(start, end, fraction)
            feedback = MoveToHole.Feedback(progress=fraction, phase='approach')
            goal_handle.publish_feedback(feedback)

        outcome = wait_sim(self, duration, goal_handle, on_step)
        if outcome == WaitOutcome.DONE:
            outcome = self.finish_move(goal, goal_handle)
        self.publish_status(moving=False)
        if outcome != WaitOutcome.DONE:
            return self.end_goal(goal_handle, MoveToHole.Result.CANCELED, f'move {outcome}', canceled=True)
        self.position_mm = end
        self.publish_status(panel=goal.panel, hole=goal.hole)
        result = self.end_goal(goal_handle, MoveToHole.Result.OK, f'at panel {goal.panel} hole {goal.hole}')
        result.final_pose.header.frame_id = 'cell'
        result.final_pose.pose.position.x, result.final_pose.pose.position.y, result.final_pose.pose.position.z = (
            c / 1000.0 for c in end)
        result.final_pose.pose.orientation.w = 1.0
        return result

    def finish_move(self, goal: MoveToHole.Goal, goal_handle: ServerGoalHandle) -> WaitOutcome:
        """What follows the motion (alignment, contact); returns the wait's outcome."""
        del goal, goal_handle
        return WaitOutcome.DONE

    @staticmethod
    def end_goal(goal_handle: ServerGoalHandle, code: int, message: str, *, canceled: bool = False) -> Any:
        action = _action_of(goal_handle)
        outcome = action.Result(success=code == 0, code=code, message=message)
        if code == 0:
            goal_handle.succeed()
        elif canceled and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return outcome


def _action_of(goal_handle: ServerGoalHandle) -> Any:
    """The action type of a goal handle (MoveToHole, Clamp or SetPivot)."""
    for action in (MoveToHole, Clamp, SetPivot):
        if isinstance(goal_handle.request, action.Goal):
            return action
    raise TypeError(f'unexpected goal {goal_handle.request!r}')


