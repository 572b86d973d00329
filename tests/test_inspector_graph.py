"""The inspector through the graph: a published image in, its measurement out (matched by
header), the bad cases, and the Inspect action's bounded wait."""

from __future__ import annotations

import itertools
import math
import threading
import time

import numpy as np
import pytest
from cell_msgs.action import Inspect
from cell_msgs.msg import CountersinkMeasurement
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image

from cell_bringup.errors import GraphTimeoutError
from cell_bringup.graph import GraphProbe
from cell_bringup.testing import GraphHarness
from cell_sim.camera_node import camera_info
from cell_sim.geometry import top_diameter_mm
from cell_sim.renderer import render_countersink
from cell_sim.scenario import load_scenario

CAMERA = load_scenario().camera
NAMESPACES = itertools.count(1)
WARM_UP_STAMP = 1_000_000


class Bench:
    """Publishes images and CameraInfo to an inspector and keeps its measurements."""

    def __init__(self, probe: GraphProbe, namespace: str) -> None:
        self.probe, self.namespace = probe, namespace
        node = probe.node
        self.images = node.create_publisher(Image, f'{namespace}/camera/image', qos_profile_sensor_data)
        self.infos = node.create_publisher(CameraInfo, f'{namespace}/camera/camera_info', qos_profile_sensor_data)
        self.lock = threading.Lock()
        self.received: list[CountersinkMeasurement] = []
        self.subscription = node.create_subscription(
            CountersinkMeasurement, f'{namespace}/inspector/measurement', self._on_measurement, 10)
        self.stamp = itertools.count(1)

    def _on_measurement(self, message: CountersinkMeasurement) -> None:
        with self.lock:
            self.received.append(message)

    def ready(self) -> None:
        self.probe.wait_until(lambda: self.images.get_subscription_count() > 0
                              and self.infos.get_subscription_count() > 0
                              and self.subscription.get_publisher_count() > 0, 20.0, 'the inspector is connected')
        # Matched on our side is not yet matched on the inspector's: a best-effort sample sent
        # before it is, is dropped. Warm the path up until one small image gets its measurement
        # through, then forget the warm-up (its stamps are far from the tests' own).
        self.stamp = itertools.count(WARM_UP_STAMP)
        deadline = time.monotonic() + 20.0
        while True:
            stamp = self.send(np.zeros((8, 8), np.uint8), encoding='rgb8')
            try:
                self.measurement_of(stamp, timeout_s=1.0)
                break
            except GraphTimeoutError:
                if time.monotonic() > deadline:
                    raise
        time.sleep(0.5)  # a delayed warm-up measurement lands now, not during the test
        with self.lock:
            self.received.clear()
        self.stamp = itertools.count(1)

    def send(self, pixels: np.ndarray, *, encoding: str = 'mono8', with_info: bool = True,
             info_first: bool = False, sec: int | None = None) -> tuple[int, int]:
        sec = next(self.stamp) if sec is None else sec
        image = Image(height=pixels.shape[0], width=pixels.shape[1], encoding=encoding, step=pixels.shape[1])
        image.data = pixels.tobytes()
        info = camera_info(pixels.shape[1], pixels.shape[0], CAMERA.mm_per_pixel)
        for message in (image, info):
            message.header.stamp.sec = sec
            message.header.frame_id = 'camera_optical'
        if with_info and info_first:
            self.infos.publish(info)
        self.images.publish(image)
        if with_info and not info_first:
            self.infos.publish(info)
        return sec, 0

    def measurement_of(self, stamp: tuple[int, int], timeout_s: float = 10.0) -> CountersinkMeasurement:
        def found() -> CountersinkMeasurement | None:
            with self.lock:
                return next((m for m in self.received if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp),
                            None)
        return self.probe.wait_until(found, timeout_s, f'no measurement of the image stamped {stamp}')


@pytest.fixture
def bench(graph: GraphHarness) -> Bench:
    namespace = f'/inspect{next(NAMESPACES)}'
    graph.start_node('inspection', 'inspector', namespace=namespace)
    bench = Bench(graph.probe, namespace)
    bench.ready()
    return bench


def rendered(depth: float, seed: int) -> np.ndarray:
    top = top_diameter_mm(depth, pilot_diameter_mm=4.8, included_angle_deg=100.0)
    return render_countersink(CAMERA, top_diameter_mm=top, hole_diameter_mm=4.8, offset_mm=(0.1, -0.2),
                              rng=np.random.default_rng(seed)).image


def test_a_published_image_gets_its_measurement(bench: Bench) -> None:
    for seed, (depth, info_first) in enumerate([(2.5, False), (1.8, True), (3.2, False)]):
        stamp = bench.send(rendered(depth, seed), info_first=info_first)
        measurement = bench.measurement_of(stamp)
        assert measurement.header.frame_id == 'camera_optical'
        assert measurement.valid, measurement.reason
        assert measurement.depth_mm == pytest.approx(depth, abs=0.01)
        assert measurement.mm_per_pixel == pytest.approx(CAMERA.mm_per_pixel)
        assert measurement.tool_angle_deg == 100.0
    time.sleep(0.5)
    with bench.lock:
        assert len(bench.received) == 3  # one measurement per image


def test_an_image_received_again_is_answered_with_its_measurement(bench: Bench) -> None:
    # A capture reaches the inspector twice (camera/image and the Capture result): measured once.
    def measurements_of(stamp: tuple[int, int], count: int) -> list[CountersinkMeasurement]:
        def found() -> list[CountersinkMeasurement] | None:
            with bench.lock:
                matching = [m for m in bench.received if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp]
            return matching if len(matching) >= count else None
        return bench.probe.wait_until(found, 10.0, f'{count} measurements of the image stamped {stamp}')

    image = rendered(2.4, 7)
    stamp = bench.send(image)
    first = measurements_of(stamp, 1)[0]
    bench.send(image, sec=stamp[0])
    again = measurements_of(stamp, 2)[1]
    assert again.depth_mm == first.depth_mm
    assert again.processing_time_ms == first.processing_time_ms  # the same measurement, not a new one
    bench.send(rendered(2.9, 8), sec=stamp[0])  # the same stamp, other pixels: measured
    other = measurements_of(stamp, 3)[2]
    assert other.depth_mm == pytest.approx(2.9, abs=0.01)


def test_bad_images_through_the_graph(bench: Bench) -> None:
    rgb = bench.send(np.zeros((100, 300), np.uint8), encoding='rgb8')
    no_scale = bench.send(rendered(2.0, 1), with_info=False)
    blank = bench.send(np.zeros((CAMERA.height_px, CAMERA.width_px), np.uint8))
    expected = {rgb: CountersinkMeasurement.REASON_BAD_ENCODING, no_scale: CountersinkMeasurement.REASON_BAD_SCALE,
                blank: CountersinkMeasurement.REASON_BLANK}
    for stamp, reason in expected.items():
        measurement = bench.measurement_of(stamp)
        assert not measurement.valid and measurement.reason_code == reason, measurement.reason
        assert math.isnan(measurement.depth_mm)  # never a made-up number


def test_inspect_without_a_camera_times_out_with_its_reason(bench: Bench) -> None:
    began = time.monotonic()
    result = bench.probe.run_action(Inspect, f'{bench.namespace}/inspector/inspect',
                                    Inspect.Goal(record_id='x', timeout_s=1.0), timeout_s=20.0)
    assert not result.success
    assert result.measurement.reason_code == CountersinkMeasurement.REASON_TIMEOUT
    assert "capture server was not available within 1 s" in result.measurement.reason
    # It waited the goal's time for a camera to appear (a respawned one is found only after
    # discovery), and no longer.
    assert 0.9 <= time.monotonic() - began < 10.0
