"""inspector: measures the countersink in each camera image (inspection.measure).

Interfaces (relative to the node's namespace):

- subscriptions ``camera/image`` (sensor_msgs/Image, mono8) and
  ``camera/camera_info`` (sensor_msgs/CameraInfo), sensor-data QoS; the scale
  is the CameraInfo with the image's stamp and frame (``k[0]`` = pixels per mm,
  the camera's convention); an image whose CameraInfo does not arrive within
  ``camera_info_timeout_s`` is answered with REASON_BAD_SCALE;
- ``~/measurement`` (cell_msgs/CountersinkMeasurement): one per image, with the
  image's header; invalid measurements carry a reason and NaN for every figure;
- action ``~/inspect`` (cell_msgs/Inspect): captures through ``camera/capture``
  and returns the measurement; a camera that does not answer within the
  goal's ``timeout_s`` (or ``inspect_timeout_s``) gives REASON_TIMEOUT.

It reads only images and their scale, never the simulator's truth.
"""

from __future__ import annotations

import collections
import math
import time
import zlib
from typing import Any

from cell_msgs.action import Capture, Inspect
from cell_msgs.msg import CountersinkMeasurement
from rcl_interfaces.msg import SetParametersResult
from rclpy.action import ActionClient, ActionServer
from rclpy.action.server import ServerGoalHandle
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.task import Future
from sensor_msgs.msg import CameraInfo, Image

from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_common.qos import RESULT_KEPT_S
from inspection.measure import MeasureConfig, Measurement, Reason, decode_mono8, measure_countersink
from inspection.measure import scale_from_camera_info as scale_of

MAX_INSPECT_TIMEOUT_S = 600.0  # an Inspect goal waits on a camera at most this long
SERVER_POLL_S = 0.05  # how often an Inspect goal looks for the capture server meanwhile

INFO_KEPT = 32
# Measurements kept to answer the same image again: a capture reaches the inspector twice, on
# camera/image and in the Capture result, and is measured once.
MEASURED_KEPT = 8


def to_message(measurement: Measurement, image: Image, tool_angle_deg: float) -> CountersinkMeasurement:
    """The message of a measurement, with the image's header."""
    message = CountersinkMeasurement(header=image.header, valid=measurement.valid,
                                     reason_code=int(measurement.reason_code), reason=measurement.reason,
                                     tool_angle_deg=tool_angle_deg)
    for field in ('depth_mm', 'top_diameter_mm', 'hole_diameter_mm', 'center_x_px', 'center_y_px', 'ellipticity',
                  'top_fit_residual_px', 'hole_fit_residual_px', 'mm_per_pixel', 'processing_time_ms'):
        value = getattr(measurement, field)
        # An invalid measurement reports nothing as a figure it did not measure.
        setattr(message, field, float(value) if measurement.valid or field in ('mm_per_pixel',
                                                                            'processing_time_ms') else math.nan)
    message.top_edge_points = measurement.top_edge_points
    message.hole_edge_points = measurement.hole_edge_points
    return message


def _key(header: Any) -> tuple[int, int, str]:
    return header.stamp.sec, header.stamp.nanosec, header.frame_id


class Inspector(Node):
    """Turns images into countersink measurements."""

    def __init__(self) -> None:
        super().__init__('inspector')
        defaults = MeasureConfig()
        self.declare_parameter(
            'tool_angle_deg', defaults.tool_angle_deg,
            descriptor('Included angle of the countersink tool, deg.', (60.0, 140.0)))
        self.declare_parameter(
            'hole_diameter_range_mm', list(defaults.hole_diameter_range_mm),
            descriptor('Accepted bore diameters [min, max], mm.'))
        self.declare_parameter(
            'top_diameter_range_mm', list(defaults.top_diameter_range_mm),
            descriptor('Accepted top-rim diameters [min, max], mm.'))
        self.declare_parameter(
            'max_ellipticity', defaults.max_ellipticity,
            descriptor('Largest 1 - minor/major of the rim before the tool is judged not normal to the panel.',
                       (0.0, 0.5)))
        self.declare_parameter(
            'max_edge_sigma_px', defaults.max_edge_sigma_px,
            descriptor('Largest blur of the rim (sigma of its edge), px.', (0.5, 50.0)))
        self.declare_parameter(
            'max_fit_residual_px', defaults.max_fit_residual_px,
            descriptor('Largest rms residual of the rim points from their circle, px.', (0.1, 20.0)))
        self.declare_parameter(
            'inspect_timeout_s', 10.0,
            descriptor('Default time limit of an Inspect goal, s (wall time).', (0.1, 120.0)))
        self.declare_parameter(
            'max_image_bytes', 32 * 1024 * 1024,
            descriptor('Largest image measured, bytes (the camera\'s are 2.56 MB); a larger one is refused.',
                       (1024, 2**31 - 1), integer=True))
        self.declare_parameter(
            'camera_info_timeout_s', 1.0,
            descriptor('How long an image waits for its CameraInfo, s (wall time).', (0.01, 10.0)))
        self._measured: collections.OrderedDict[tuple[Any, ...], CountersinkMeasurement] = collections.OrderedDict()
        self.add_on_set_parameters_callback(self._validate)
        self.add_post_set_parameters_callback(lambda _: self._configure())
        self._configure()

        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._infos: collections.OrderedDict[tuple[int, int, str], CameraInfo] = collections.OrderedDict()
        self._pending: list[tuple[Image, float]] = []
        self.create_subscription(Image, 'camera/image', self._on_image, qos_profile_sensor_data)
        self.create_subscription(CameraInfo, 'camera/camera_info', self._on_camera_info, qos_profile_sensor_data)
        self._measurements = self.create_publisher(CountersinkMeasurement, '~/measurement', 10)
        self._capture = ActionClient(self, Capture, 'camera/capture')
        self._inspect = ActionServer(self, Inspect, '~/inspect', self._execute_inspect, result_timeout=RESULT_KEPT_S)
        self.create_timer(0.05, self._expire_pending, clock=self._steady)

    @staticmethod
    def _validate(parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name.endswith('_range_mm'):
                values = list(parameter.value or [])
                if len(values) != 2 or not 0.0 < values[0] < values[1]:
                    return SetParametersResult(successful=False,
                                               reason=f'{parameter.name} must be [min, max] with 0 < min < max')
        return SetParametersResult(successful=True)

    def _configure(self) -> None:
        value = self.get_parameter
        self.config = MeasureConfig(
            tool_angle_deg=float(value('tool_angle_deg').value),
            hole_diameter_range_mm=tuple(float(v) for v in value('hole_diameter_range_mm').value),  # type: ignore[arg-type]
            top_diameter_range_mm=tuple(float(v) for v in value('top_diameter_range_mm').value),  # type: ignore[arg-type]
            max_ellipticity=float(value('max_ellipticity').value),
            max_edge_sigma_px=float(value('max_edge_sigma_px').value),
            max_fit_residual_px=float(value('max_fit_residual_px').value))
        self._measured.clear()  # measured under the old parameters

    def measure(self, image: Image, camera_info: CameraInfo | None) -> CountersinkMeasurement:
        """Measure one image with the scale of its CameraInfo (None: no scale)."""
        data = bytes(image.data)
        # The same capture (header, pixels and scale) measured before: that measurement.
        key = (_key(image.header), image.encoding, image.width, image.height, image.step, zlib.crc32(data),
               None if camera_info is None else tuple(camera_info.k))
        if (known := self._measured.get(key)) is not None:
            return known
        pixels = decode_mono8(image.encoding, image.width, image.height, image.step, data,
                              max_bytes=int(self.get_parameter('max_image_bytes').value))
        if isinstance(pixels, Measurement):
            result = pixels
        elif camera_info is None:
            result = Measurement(False, Reason.BAD_SCALE, 'no CameraInfo with the image\'s stamp and frame')
        else:
            result = measure_countersink(pixels, scale_of(list(camera_info.k)), self.config)
        message = to_message(result, image, self.config.tool_angle_deg)
        self._measured[key] = message
        while len(self._measured) > MEASURED_KEPT:
            self._measured.popitem(last=False)
        return message

    def _on_camera_info(self, camera_info: CameraInfo) -> None:
        self._infos[_key(camera_info.header)] = camera_info
        while len(self._infos) > INFO_KEPT:
            self._infos.popitem(last=False)
        waiting = [(image, t) for image, t in self._pending if _key(image.header) == _key(camera_info.header)]
        self._pending = [item for item in self._pending if item not in waiting]
        for image, _ in waiting:
            self._measurements.publish(self.measure(image, camera_info))

    def _on_image(self, image: Image) -> None:
        camera_info = self._infos.get(_key(image.header))
        if camera_info is None:
            self._pending.append((image, time.monotonic()))
            return
        self._measurements.publish(self.measure(image, camera_info))

    def _expire_pending(self) -> None:
        limit = float(self.get_parameter('camera_info_timeout_s').value)
        now = time.monotonic()
        expired = [(image, t) for image, t in self._pending if now - t > limit]
        self._pending = [item for item in self._pending if item not in expired]
        for image, _ in expired:
            self._measurements.publish(self.measure(image, None))

    async def _pause(self, seconds: float) -> None:
        """Let the executor run the rest for ``seconds`` (of the steady clock, not the simulated one)."""
        done = Future()
        timer = self.create_timer(seconds, lambda: done.done() or done.set_result(None), clock=self._steady)
        try:
            await done
        finally:
            self.destroy_timer(timer)

    async def _bounded(self, future: Future, deadline: float) -> Any:
        """Await ``future`` until the monotonic ``deadline``; raise TimeoutError after it."""
        done = Future()
        future.add_done_callback(lambda _: done.done() or done.set_result(True))
        timer = self.create_timer(max(deadline - time.monotonic(), 0.001),
                                  lambda: done.done() or done.set_result(False), clock=self._steady)
        try:
            finished = await done
        finally:
            self.destroy_timer(timer)
        if not finished:
            raise TimeoutError
        return future.result()

    async def _execute_inspect(self, goal_handle: ServerGoalHandle) -> Inspect.Result:
        goal = goal_handle.request
        if not (math.isfinite(goal.timeout_s) and 0.0 <= goal.timeout_s <= MAX_INSPECT_TIMEOUT_S):
            refused = CountersinkMeasurement(valid=False, reason_code=CountersinkMeasurement.REASON_CAPTURE_FAILED,
                                             reason=f'timeout_s {goal.timeout_s!r}: give 0 (the node\'s default) '
                                                    f'or up to {MAX_INSPECT_TIMEOUT_S:g} s')
            goal_handle.abort()
            return Inspect.Result(success=False, message=refused.reason, measurement=refused)
        timeout_s = goal.timeout_s if goal.timeout_s > 0 else float(self.get_parameter('inspect_timeout_s').value)
        deadline = time.monotonic() + timeout_s
        failure = CountersinkMeasurement(valid=False, reason_code=CountersinkMeasurement.REASON_TIMEOUT)
        try:
            # A respawned inspector, or camera, meets the other only once discovery has matched them:
            # wait for that within the goal's time rather than fail at once.
            while not self._capture.server_is_ready():
                if time.monotonic() + SERVER_POLL_S >= deadline:
                    failure.reason = f'the camera\'s capture server was not available within {timeout_s:g} s'
                    goal_handle.abort()
                    return Inspect.Result(success=False, message=failure.reason, measurement=failure)
                await self._pause(SERVER_POLL_S)
            handle = await self._bounded(self._capture.send_goal_async(Capture.Goal(record_id=goal.record_id)),
                                         deadline)
            if not handle.accepted:
                raise TimeoutError
            try:
                captured = (await self._bounded(handle.get_result_async(), deadline)).result
            except TimeoutError:
                handle.cancel_goal_async()
                raise
        except TimeoutError:
            failure.reason = f'the camera did not deliver an image within {timeout_s:g} s'
            goal_handle.abort()
            return Inspect.Result(success=False, message=failure.reason, measurement=failure)
        if not captured.success:
            failure.reason_code = CountersinkMeasurement.REASON_CAPTURE_FAILED
            failure.reason = f'the camera refused: {captured.message}'
            goal_handle.abort()
            return Inspect.Result(success=False, message=failure.reason, measurement=failure)
        measurement = self.measure(captured.image, captured.camera_info)
        goal_handle.succeed()
        return Inspect.Result(success=measurement.valid, message=measurement.reason or 'measured',
                              measurement=measurement)


def main(args: list[str] | None = None) -> None:
    run_node(Inspector, args, exit_at_once=True)
