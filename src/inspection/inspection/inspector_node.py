"""inspector: measures the countersink in each camera image.

Interfaces (relative to the node's namespace):

- subscriptions ``camera/image`` (sensor_msgs/Image, mono8) and
  ``camera/camera_info`` (sensor_msgs/CameraInfo), sensor-data QoS;
- ``~/measurement`` (cell_msgs/CountersinkMeasurement): one per image, with
  the image's header;
- action ``~/inspect`` (cell_msgs/Inspect): capture through ``camera/capture``
  and return the measurement, within a timeout.

The measurement library comes with issue #4; until then every image is
answered with ``valid = false`` and ``REASON_FIT_FAILED`` saying so, never a
made-up number.
"""

from __future__ import annotations

from typing import Any

import rclpy
from cell_msgs.action import Capture, Inspect
from cell_msgs.msg import CountersinkMeasurement
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.action import ActionClient, ActionServer
from rclpy.action.server import ServerGoalHandle
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

NOT_IMPLEMENTED = 'the measurement library is not implemented yet (issue #4)'


class Inspector(Node):
    """Turns images into countersink measurements."""

    def __init__(self) -> None:
        super().__init__('inspector')
        self.declare_parameter(
            'tool_angle_deg', 100.0,
            ParameterDescriptor(
                description='Included angle of the countersink tool, deg.',
                floating_point_range=[FloatingPointRange(from_value=60.0, to_value=140.0)]))
        self.declare_parameter(
            'hole_diameter_range_mm', [4.0, 7.0],
            ParameterDescriptor(description='Accepted bore diameters [min, max], mm.'))
        self.declare_parameter(
            'top_diameter_range_mm', [6.0, 15.0],
            ParameterDescriptor(description='Accepted top-rim diameters [min, max], mm.'))
        self.declare_parameter(
            'max_ellipticity', 0.03,
            ParameterDescriptor(
                description='Largest 1 - minor/major of the top rim before the tool is judged '
                            'not normal to the panel.',
                floating_point_range=[FloatingPointRange(from_value=0.0, to_value=0.5)]))
        self.declare_parameter(
            'inspect_timeout_s', 10.0,
            ParameterDescriptor(
                description='Default time limit of an Inspect goal, s.',
                floating_point_range=[FloatingPointRange(from_value=0.1, to_value=120.0)]))

        self._camera_info: CameraInfo | None = None
        self.create_subscription(Image, 'camera/image', self._on_image, qos_profile_sensor_data)
        self.create_subscription(
            CameraInfo, 'camera/camera_info', self._on_camera_info, qos_profile_sensor_data)
        self._measurements = self.create_publisher(CountersinkMeasurement, '~/measurement', 10)
        self._capture = ActionClient(self, Capture, 'camera/capture')
        self._inspect = ActionServer(self, Inspect, '~/inspect', self._execute_inspect)

    def _on_camera_info(self, camera_info: CameraInfo) -> None:
        self._camera_info = camera_info

    def _on_image(self, image: Image) -> None:
        self._measurements.publish(self._measure(image))

    def _measure(self, image: Image) -> CountersinkMeasurement:
        measurement = CountersinkMeasurement(header=image.header)
        measurement.valid = False
        measurement.reason_code = CountersinkMeasurement.REASON_FIT_FAILED
        measurement.reason = NOT_IMPLEMENTED
        return measurement

    def _execute_inspect(self, goal_handle: ServerGoalHandle) -> Any:
        goal_handle.abort()
        return Inspect.Result(success=False, message=NOT_IMPLEMENTED)


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = Inspector()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
