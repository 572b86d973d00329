"""What the master and slave robots' nodes share: state streams, status, the move to a hole.

With ``state_file`` a robot keeps its status and TCP position in that file (JSON, replaced
atomically at every change), and a restarted controller starts from it: a real arm's absolute
encoders and the pressure foot do not forget where they are when the controller software dies.
A move the controller died in ends where it began (it is repeated by the orchestrator).
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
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
from cell_common.qos import LATCHED_QOS, RESULT_KEPT_S
from cell_sim.clock_holds import ClockHolds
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
        self.declare_parameter('state_file', '', descriptor(
            'File the robot keeps its status and position in, for a restarted controller (empty: none).',
            read_only=True))
        self.lock = threading.Lock()
        self.status = RobotStatus(robot=name, pivot=RobotStatus.PIVOT_TOOL)
        self.position_mm = tcp_position_mm(self.scenario.layout, None, slave=slave)
        configured = str(self.get_parameter('state_file').value)
        self._state_file = Path(configured) if configured else None
        self._restore_state()
        self.group = ReentrantCallbackGroup()
        self.clock_holds = ClockHolds(self)
        self._joint_states = self.create_publisher(JointState, '~/joint_states', 10)
        self._tcp_pose = self.create_publisher(PoseStamped, '~/tcp_pose', 10)
        self._status = self.create_publisher(RobotStatus, '~/status', LATCHED_QOS)
        self._move = ActionServer(
            self, MoveToHole, '~/move_to_hole', timed(self, self._execute_move), callback_group=self.group,
            cancel_callback=lambda _: CancelResponse.ACCEPT, result_timeout=RESULT_KEPT_S)
        self.create_timer(1.0 / float(self.get_parameter('state_rate_hz').value), self._publish_state)
        self.publish_status()

    def publish_status(self, **changes: Any) -> None:
        """Change the status fields given, keep them in the state file and publish them."""
        with self.lock:
            for key, value in changes.items():
                setattr(self.status, key, value)
            self._save_state()
            self.status.header.stamp = self.get_clock().now().to_msg()
            self._status.publish(self.status)

    def _status_fields(self) -> list[str]:
        # clamp_stamp (a time on the simulated clock) is not kept: the seating it dates is over.
        return [name for name in RobotStatus.get_fields_and_field_types()
                if name not in ('header', 'robot', 'clamp_stamp')]

    def _save_state(self) -> None:
        if self._state_file is None:
            return
        state = {name: getattr(self.status, name) for name in self._status_fields()}
        state['position_mm'] = list(self.position_mm)
        temporary = self._state_file.with_name(self._state_file.name + '.tmp')
        self._state_file.parent.mkdir(parents=True, exist_ok=True)
        temporary.write_text(json.dumps(state), encoding='utf-8')
        os.replace(temporary, self._state_file)

    def _restore_state(self) -> None:
        if self._state_file is None or not self._state_file.exists():
            return
        try:
            state = json.loads(self._state_file.read_text(encoding='utf-8'))
            x, y, z = (float(c) for c in state.pop('position_mm'))
            for name in self._status_fields():
                setattr(self.status, name, state[name])
        except (OSError, ValueError, KeyError, TypeError, AssertionError) as error:
            raise SystemExit(f'{self.get_name()}: cannot restore from {self._state_file}: {error}') from error
        self.status.moving = False  # the move it died in is over
        self.position_mm = (x, y, z)
        self.get_logger().info(f'restored from {self._state_file}: panel {self.status.panel} hole '
                               f'{self.status.hole}, clamped {self.status.clamped}')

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

        outcome = wait_sim(self, duration, goal_handle, on_step, holds=self.clock_holds)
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


