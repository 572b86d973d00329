"""slave_robot: the KR180 holding the anvil behind the panel.

Interfaces (relative to the node's namespace), all timing in simulated time:

- ``~/joint_states`` (sensor_msgs/JointState) and ``~/tcp_pose``
  (geometry_msgs/PoseStamped), streamed at ``state_rate_hz``;
- ``~/status`` (cell_msgs/RobotStatus, latched): moving, hole, contact;
- action ``~/move_to_hole`` (MoveToHole): a timed move behind the hole; with
  ``contact`` it then advances slowly until the anvil touches the panel.
  Refused while the master clamps the panel.
"""

from __future__ import annotations

from cell_msgs.action import MoveToHole
from cell_msgs.msg import RobotStatus
from rclpy.action.server import ServerGoalHandle

from cell_common.node_main import run_node, threaded_executor
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS
from cell_sim.devices import WaitOutcome, wait_sim
from cell_sim.robot_node import RobotBase, seconds_parameter


class SlaveRobot(RobotBase):
    """The slave robot's controller as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('slave_robot', slave=True)
        self.declare_parameter(
            'contact_time_s', 0.7,
            descriptor('Time of the slow advance until the anvil touches the panel, s.', (0.0, 20.0)))
        self._master_status: RobotStatus | None = None
        self.create_subscription(RobotStatus, 'master_robot/status', self._on_master, LATCHED_QOS)

    def _on_master(self, status: RobotStatus) -> None:
        self._master_status = status

    def refuse_move(self, goal: MoveToHole.Goal) -> tuple[int, str] | None:
        master = self._master_status
        if master is not None and master.clamped:
            return MoveToHole.Result.CLAMPED, 'the master clamps the panel: the anvil must stay'
        return None

    def finish_move(self, goal: MoveToHole.Goal, goal_handle: ServerGoalHandle) -> WaitOutcome:
        if not goal.contact:
            return WaitOutcome.DONE
        goal_handle.publish_feedback(MoveToHole.Feedback(progress=1.0, phase='contact'))
        outcome = wait_sim(self, seconds_parameter(self.get_parameter('contact_time_s')), goal_handle,
                           holds=self.clock_holds)
        if outcome == WaitOutcome.DONE:
            self.publish_status(in_contact=True)
        return outcome


def main(args: list[str] | None = None) -> None:
    run_node(SlaveRobot, args, threaded_executor, exit_at_once=True)
