"""master_robot: the KR360 with the spindle end-effector, pressure foot and camera pivot.

Interfaces (relative to the node's namespace):

- ``~/joint_states`` (sensor_msgs/JointState) and ``~/tcp_pose``
  (geometry_msgs/PoseStamped), streamed at ``state_rate_hz``;
- ``~/status`` (cell_msgs/RobotStatus, latched): moving, hole, clamp, pivot;
- actions ``~/move_to_hole`` (MoveToHole), ``~/clamp`` (Clamp) and
  ``~/set_pivot`` (SetPivot).

The motions themselves come with the process model (issue #3); until then a
goal is accepted and ends with ``FAULT`` and a message saying so.
"""

from __future__ import annotations

import rclpy
from cell_msgs.action import Clamp, MoveToHole, SetPivot
from cell_msgs.msg import RobotStatus
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

from cell_sim.devices import JOINT_NAMES, LATCHED_QOS, not_simulated_yet


class MasterRobot(Node):
    """The master robot's controller as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('master_robot')
        self.declare_parameter(
            'state_rate_hz', 50.0,
            ParameterDescriptor(
                description='Rate of the joint-state and TCP-pose streams, Hz (simulated time).',
                read_only=True,
                floating_point_range=[FloatingPointRange(from_value=1.0, to_value=500.0)]))
        self.declare_parameter(
            'clamp_force_newton', 500.0,
            ParameterDescriptor(
                description='Default pressure-foot clamping force, N.',
                floating_point_range=[FloatingPointRange(from_value=50.0, to_value=1500.0)]))
        self.declare_parameter(
            'pivot_time_s', 2.0,
            ParameterDescriptor(
                description='Time to swing the pivot between TOOL and CAMERA, s.',
                floating_point_range=[FloatingPointRange(from_value=0.1, to_value=20.0)]))

        self._joint_states = self.create_publisher(JointState, '~/joint_states', 10)
        self._tcp_pose = self.create_publisher(PoseStamped, '~/tcp_pose', 10)
        self._status = self.create_publisher(RobotStatus, '~/status', LATCHED_QOS)
        self._move = ActionServer(
            self, MoveToHole, '~/move_to_hole', not_simulated_yet(MoveToHole, self.get_name()))
        self._clamp = ActionServer(self, Clamp, '~/clamp', not_simulated_yet(Clamp, self.get_name()))
        self._pivot = ActionServer(
            self, SetPivot, '~/set_pivot', not_simulated_yet(SetPivot, self.get_name()))
        period_s = 1.0 / float(self.get_parameter('state_rate_hz').value)
        self._timer = self.create_timer(period_s, self._publish_state)
        self._publish_status()

    def _publish_status(self) -> None:
        status = RobotStatus(robot='master', pivot=RobotStatus.PIVOT_TOOL)
        status.header.stamp = self.get_clock().now().to_msg()
        self._status.publish(status)

    def _publish_state(self) -> None:
        stamp = self.get_clock().now().to_msg()
        joints = JointState(name=list(JOINT_NAMES), position=[0.0] * len(JOINT_NAMES))
        joints.header.stamp = stamp
        self._joint_states.publish(joints)
        pose = PoseStamped()
        pose.header.stamp = stamp
        pose.header.frame_id = 'cell'
        pose.pose.orientation.w = 1.0
        self._tcp_pose.publish(pose)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = MasterRobot()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
