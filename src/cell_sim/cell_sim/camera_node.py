"""camera: the telecentric camera over the hole.

Interfaces (relative to the node's namespace), all timing in simulated time:

- action ``~/capture`` (cell_msgs/Capture): one image of the hole under the
  camera, only with the pivot in CAMERA position (else PIVOT_NOT_IN_CAMERA,
  after waiting up to ``STATUS_WAIT_S`` for the status to show it);
  the result carries the image and its CameraInfo;
- ``~/image`` (sensor_msgs/Image, mono8) and ``~/camera_info``
  (sensor_msgs/CameraInfo), sensor-data QoS, one pair per capture, with the
  same header;
- subscription ``master_robot/status`` (the pivot and the hole).

Scale convention (a telecentric lens has no focal length in pixels): in
``camera_info``, ``k[0] = k[4] = p[0] = p[5]`` are the pixels per millimetre
at the object (1 / mm_per_pixel), ``k[2], k[5]`` the optical axis in pixels,
``distortion_model`` is ``"none"`` and ``d`` empty. header.frame_id is
``camera_optical``.

Simulator side: it renders (cell_sim.renderer) the hole's real geometry from
``sim/hole_truth``; a hole never cut shows only its pilot hole. Rendering takes
about 130 ms of wall time, so the first image of each cut is rendered ahead, on
a worker thread, as soon as the cut's truth arrives (while the robot releases
and swings the pivot); it is published only when it is captured. Each image's
random draws (centring, texture, noise) are seeded by the hole, the cut and
the how-many-th capture of that cut it is.

A capture names the cut it is for (its ``record_id``: the cut's record id, or a
retake's, ``<record id>_r<k>``: cell_common.capture_ids), and waits (at most ``TRUTH_WAIT_S``) until the
hole's truth is that cut's. A truth can come late after a restart: a respawned
drive latches every hole's truth again, and a reader that joins late gets those
samples, and the ones published after them, only once the reliable protocol
has caught up, which took over 2 s in a test (the camera then imaged cut 2 and
cut 3 of a hole as cut 1, and the hole was cut too deep); a respawned camera's
own subscription joins late the same way. A capture whose cut's truth never
comes (a cut that never reached the drive) images the hole as last known.
"""

from __future__ import annotations

import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor

from cell_msgs.action import Capture
from cell_msgs.msg import HoleTruth, RobotStatus
from rclpy.action import ActionServer, CancelResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from cell_common.capture_ids import is_for_cut
from cell_common.node_main import keep_freed_memory, run_node, threaded_executor
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS, RESULT_KEPT_S
from cell_sim.camera_view import render_view
from cell_sim.clock_holds import ClockHolds
from cell_sim.devices import TRUTH_QOS, WaitOutcome, declare_scenario, timed, wait_sim
from cell_sim.process_model import ProcessModel

FRAME_ID = 'camera_optical'
# Images rendered ahead and not captured yet that are kept (the latest cuts).
PREFETCH_KEPT = 4
# How long a capture waits for the master's status to show the pivot at the camera, s (wall time): the
# SetPivot result and the status topic travel apart, and a capture sent on the result can arrive first.
STATUS_WAIT_S = 1.0
# How long a capture waits for the truth of the cut it is for, s (wall time): a truth comes late when
# the drive was restarted (a late-joining reader got its re-latched truths over 2 s late once) or
# the camera itself was (its own late-joining subscription).
TRUTH_WAIT_S = 5.0


def camera_info(width: int, height: int, mm_per_pixel: float) -> CameraInfo:
    """The CameraInfo of the telecentric camera (the scale convention of this module)."""
    per_mm = 1.0 / mm_per_pixel
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    info = CameraInfo(width=width, height=height, distortion_model='none')
    info.k = [per_mm, 0.0, cx, 0.0, per_mm, cy, 0.0, 0.0, 1.0]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [per_mm, 0.0, cx, 0.0, 0.0, per_mm, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


class Camera(Node):
    """The inspection camera as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('camera')
        self.scenario = declare_scenario(self)
        self.model = ProcessModel(self.scenario)
        self.declare_parameter(
            'exposure_time_s', 0.6,
            descriptor('Time to expose and transfer an image, s (simulated).', (0.0, 10.0)))
        self._lock = threading.Lock()
        self._truth: dict[tuple[int, int], HoleTruth] = {}
        self._captures: dict[tuple[int, int, int], int] = {}  # (panel, hole, cut) -> images taken
        self._ahead: dict[tuple[int, int, int], Future[tuple[Image, CameraInfo]]] = {}
        self._renderer = ThreadPoolExecutor(max_workers=1, thread_name_prefix='render')
        self._master: RobotStatus | None = None
        self.clock_holds = ClockHolds(self)
        self._image = self.create_publisher(Image, '~/image', qos_profile_sensor_data)
        self._info = self.create_publisher(CameraInfo, '~/camera_info', qos_profile_sensor_data)
        self.create_subscription(HoleTruth, 'sim/hole_truth', self._on_truth, TRUTH_QOS)
        self.create_subscription(RobotStatus, 'master_robot/status', self._on_master, LATCHED_QOS)
        self._capture = ActionServer(
            self, Capture, '~/capture', timed(self, self._execute), callback_group=ReentrantCallbackGroup(),
            cancel_callback=lambda _: CancelResponse.ACCEPT, result_timeout=RESULT_KEPT_S)

    def destroy_node(self) -> None:
        self._renderer.shutdown(wait=True, cancel_futures=True)
        super().destroy_node()

    def _on_truth(self, truth: HoleTruth) -> None:
        key = (truth.panel, truth.hole, truth.cut)
        with self._lock:
            # A hole only deepens cut by cut: a restarted drive's re-latched truth of an earlier cut,
            # arriving after a later cut's, must not roll the hole back (a stale image was measured).
            current = self._truth.get((truth.panel, truth.hole))
            if current is None or truth.cut >= current.cut:
                self._truth[truth.panel, truth.hole] = truth
            if truth.aborted or key in self._captures or key in self._ahead:
                return
            self._ahead[key] = self._renderer.submit(self._draw, truth.panel, truth.hole, truth, 0)
            while len(self._ahead) > PREFETCH_KEPT:
                self._ahead.pop(next(iter(self._ahead))).cancel()

    def _on_master(self, status: RobotStatus) -> None:
        self._master = status

    def _pivot_at_camera(self) -> RobotStatus | None:
        """The master's status once it shows the pivot at the camera and still (None: not within the wait)."""
        give_up = time.monotonic() + STATUS_WAIT_S
        while True:
            master = self._master
            if master is not None and master.pivot == RobotStatus.PIVOT_CAMERA and not master.moving:
                return master
            if time.monotonic() >= give_up or not self.context.ok():
                return None
            time.sleep(0.005)

    def _execute(self, goal_handle: ServerGoalHandle) -> Capture.Result:
        codes = Capture.Result
        master = self._pivot_at_camera()
        if master is None:
            goal_handle.abort()
            return Capture.Result(success=False, code=codes.PIVOT_NOT_IN_CAMERA,
                                  message='the pivot is not in CAMERA position')
        if master.hole == 0:
            goal_handle.abort()
            return Capture.Result(success=False, code=codes.FAULT, message='the camera is not over a hole')
        # Rendering takes wall time, during which simulated time runs on: it counts as exposure. At
        # --rtf max the clock is held while the image is made (it would otherwise run on unheld).
        began = self.get_clock().now()
        with self.clock_holds.holding('render', began):
            image, info = self._render(master.panel, master.hole, goal_handle.request.record_id)
        spent_s = (self.get_clock().now() - began).nanoseconds / 1e9
        outcome = wait_sim(self, max(float(self.get_parameter('exposure_time_s').value) - spent_s, 0.0),
                           goal_handle, holds=self.clock_holds)
        if outcome != WaitOutcome.DONE:
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return Capture.Result(success=False, code=codes.CANCELED, message=f'capture {outcome}')
        self._image.publish(image)
        self._info.publish(info)
        goal_handle.succeed()
        return Capture.Result(success=True, code=codes.OK, message='captured', image=image, camera_info=info)

    def _wait_for_the_truth_of(self, panel: int, hole: int, record_id: str) -> None:
        """Wait (bounded) until the hole's truth is that of the cut ``record_id`` names, if it names one.

        Without it a capture after a restart imaged a hole as it was before its last two cuts (the
        restarted drive's re-latched truths not yet in). A truth that never comes (a cut that never
        reached the drive) leaves the hole as last known, which is where the tool left it.
        """
        if not record_id:
            return
        began = time.monotonic()
        while True:
            with self._lock:
                truth = self._truth.get((panel, hole))
            if truth is not None and is_for_cut(record_id, truth.record_id):
                break
            if time.monotonic() - began >= TRUTH_WAIT_S or not self.context.ok():
                self.get_logger().warning(
                    f'no truth of {record_id} came within {TRUTH_WAIT_S:g} s: panel {panel} hole {hole} imaged '
                    f'as last known ({truth.record_id if truth is not None else "not cut"})')
                return
            time.sleep(0.005)
        waited_s = time.monotonic() - began
        if waited_s > 0.05:
            self.get_logger().info(f'waited {waited_s:.2f} s for the truth of {record_id}')

    def _render(self, panel: int, hole: int, record_id: str) -> tuple[Image, CameraInfo]:
        """The image of the hole as it is now, stamped now: the one rendered ahead if it is its first."""
        self._wait_for_the_truth_of(panel, hole, record_id)
        with self._lock:
            truth = self._truth.get((panel, hole))
            key = (panel, hole, truth.cut if truth is not None else 0)
            attempt = self._captures.get(key, 0)
            self._captures[key] = attempt + 1
            ahead = self._ahead.pop(key, None) if attempt == 0 else None
        image, info = ahead.result() if ahead is not None else self._draw(panel, hole, truth, attempt)
        stamp = self.get_clock().now().to_msg()
        for message in (image, info):
            message.header.stamp = stamp
            message.header.frame_id = FRAME_ID
        self.get_logger().debug(f'captured {record_id or "(no record)"} of panel {panel} hole {hole}')
        return image, info

    def _draw(self, panel: int, hole: int, truth: HoleTruth | None, attempt: int) -> tuple[Image, CameraInfo]:
        camera = self.scenario.camera
        rendered = render_view(self.model, panel, hole, truth.cut if truth is not None else 0,
                               truth.depth_mm if truth is not None else None, attempt=attempt)
        image = Image(height=camera.height_px, width=camera.width_px, encoding='mono8', is_bigendian=0,
                      step=camera.width_px)
        image.data = rendered.image.tobytes()
        return image, camera_info(camera.width_px, camera.height_px, camera.mm_per_pixel)


def main(args: list[str] | None = None) -> None:
    keep_freed_memory()  # a render makes a dozen arrays of megabytes: no page faults for each anew
    run_node(Camera, args, threaded_executor, exit_at_once=True)
