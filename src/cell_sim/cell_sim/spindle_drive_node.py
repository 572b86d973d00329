"""spindle_drive: the external feed drive that performs a cut.

Interfaces (relative to the node's namespace):

- action ``~/countersink`` (cell_msgs/Countersink): target depth -> feedback
  of tool position and thrust -> result. Interlocks refuse a goal with an
  explicit code and message (target outside the soft limits, panel not
  clamped, slave not in contact, pivot not in TOOL, robots moving, a cut
  already running);
- subscriptions ``master_robot/status`` and ``slave_robot/status``
  (cell_msgs/RobotStatus) for those interlocks;
- ``sim/hole_truth`` (cell_msgs/HoleTruth, latched): the simulator's truth,
  for the camera and for evaluation only.

The cut itself comes with the process model (issue #3); until then a goal is
accepted and ends with ``FAULT`` and a message saying so.
"""

from __future__ import annotations

import rclpy
from cell_msgs.action import Countersink
from cell_msgs.msg import HoleTruth, RobotStatus
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from cell_sim.devices import LATCHED_QOS, not_simulated_yet


class SpindleDrive(Node):
    """The feed drive's controller as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('spindle_drive')
        self.declare_parameter(
            'spindle_speed_rpm', 4978.0,
            ParameterDescriptor(
                description='Spindle speed, rev/min.',
                floating_point_range=[FloatingPointRange(from_value=500.0, to_value=20000.0)]))
        self.declare_parameter(
            'feed_rate_mm_per_min', 298.0,
            ParameterDescriptor(
                description='Feed rate of the drive while cutting, mm/min.',
                floating_point_range=[FloatingPointRange(from_value=10.0, to_value=2000.0)]))
        self.declare_parameter(
            'min_target_depth_mm', 0.5,
            ParameterDescriptor(
                description='Soft limit: shallowest target depth accepted, mm.',
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=5.0)]))
        self.declare_parameter(
            'max_target_depth_mm', 4.0,
            ParameterDescriptor(
                description='Soft limit: deepest target depth accepted, mm.',
                floating_point_range=[FloatingPointRange(from_value=0.5, to_value=8.0)]))

        self._master_status: RobotStatus | None = None
        self._slave_status: RobotStatus | None = None
        self.create_subscription(
            RobotStatus, 'master_robot/status', self._on_master_status, LATCHED_QOS)
        self.create_subscription(
            RobotStatus, 'slave_robot/status', self._on_slave_status, LATCHED_QOS)
        self._truth = self.create_publisher(HoleTruth, 'sim/hole_truth', LATCHED_QOS)
        self._countersink = ActionServer(
            self, Countersink, '~/countersink', not_simulated_yet(Countersink, self.get_name()))

    def _on_master_status(self, status: RobotStatus) -> None:
        self._master_status = status

    def _on_slave_status(self, status: RobotStatus) -> None:
        self._slave_status = status


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = SpindleDrive()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
