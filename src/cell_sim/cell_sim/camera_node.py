"""camera: the telecentric camera over the hole.

Interfaces (relative to the node's namespace):

- action ``~/capture`` (cell_msgs/Capture): one image, only with the pivot in
  CAMERA position; the result carries the image and its CameraInfo;
- ``~/image`` (sensor_msgs/Image, mono8) and ``~/camera_info``
  (sensor_msgs/CameraInfo), sensor-data QoS, one pair per capture;
- subscription ``master_robot/status`` (the pivot position) and
  ``sim/hole_truth`` (the geometry it renders: the camera is part of the
  simulator).

The scale (mm per pixel) will travel with every image in a convention that
issue #3 fixes and documents. The rendering
comes with the process model; until then a goal ends with ``FAULT``.
"""

from __future__ import annotations

import rclpy
from cell_msgs.action import Capture
from cell_msgs.msg import HoleTruth, RobotStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from cell_sim.devices import LATCHED_QOS, not_simulated_yet


class Camera(Node):
    """The inspection camera as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('camera')
        self.declare_parameter(
            'width_px', 1600,
            ParameterDescriptor(
                description='Image width, pixels.', read_only=True,
                integer_range=[IntegerRange(from_value=64, to_value=8192)]))
        self.declare_parameter(
            'height_px', 1200,
            ParameterDescriptor(
                description='Image height, pixels.', read_only=True,
                integer_range=[IntegerRange(from_value=64, to_value=8192)]))
        self.declare_parameter(
            'mm_per_pixel', 0.0069,
            ParameterDescriptor(
                description='Object-side scale of the telecentric lens, mm per pixel.',
                read_only=True,
                floating_point_range=[FloatingPointRange(from_value=0.001, to_value=0.1)]))

        self._image = self.create_publisher(Image, '~/image', qos_profile_sensor_data)
        self._camera_info = self.create_publisher(CameraInfo, '~/camera_info', qos_profile_sensor_data)
        self._truth: HoleTruth | None = None
        self._master_status: RobotStatus | None = None
        self.create_subscription(HoleTruth, 'sim/hole_truth', self._on_truth, LATCHED_QOS)
        self.create_subscription(
            RobotStatus, 'master_robot/status', self._on_master_status, LATCHED_QOS)
        self._capture = ActionServer(
            self, Capture, '~/capture', not_simulated_yet(Capture, self.get_name()))

    def _on_truth(self, truth: HoleTruth) -> None:
        self._truth = truth

    def _on_master_status(self, status: RobotStatus) -> None:
        self._master_status = status


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = Camera()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
