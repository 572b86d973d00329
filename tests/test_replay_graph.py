"""Replay regression: the small full-fidelity bag in bags/ played into a live inspector and a live feature
extractor, whose outputs must match what the bag recorded of the same nodes during the campaign.

The bag's topics are remapped into a namespace of the test's own, and played with ``--clock`` so that
the nodes (``use_sim_time``) run on the bag's time, which /rosout's stamps show.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cell_msgs.msg import CountersinkMeasurement, CutFeatures
from rcl_interfaces.msg import Log
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from std_srvs.srv import Trigger

from cell_bringup.bag import BagReader
from cell_bringup.graph import GraphProbe
from cell_bringup.testing import CellCommand, GraphHarness

SMALL_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'small_full_fidelity'
RATE = 10.0  # the bag's simulated time, played ten times faster
# The same code on the same bytes: the figures agree to rounding.
DEPTH_TOLERANCE_MM = 1e-9
FEATURE_RTOL = 1e-9


def recorded(topic: str, message_type: Any) -> list[Any]:
    reader = BagReader(SMALL_BAG)
    return [deserialize_message(m.data, message_type) for m in reader.messages({topic})]


def bag_time_range_ns() -> tuple[int, int]:
    times = [m.log_time_ns for m in BagReader(SMALL_BAG).messages()]
    return min(times), max(times)


class Collector:
    """Messages of one topic, collected by the probe (thread-safe)."""

    def __init__(self, probe: GraphProbe, message_type: Any, topic: str, qos: QoSProfile | int = 50) -> None:
        self.messages: list[Any] = []
        self._lock = threading.Lock()
        self._probe = probe
        self.subscription = probe.node.create_subscription(message_type, topic, self._on, qos)

    def _on(self, message: Any) -> None:
        with self._lock:
            self.messages.append(message)

    def snapshot(self) -> list[Any]:
        with self._lock:
            return list(self.messages)

    def close(self) -> None:
        self._probe.node.destroy_subscription(self.subscription)


def play(namespace: str, topics: list[str]) -> CellCommand:
    remaps = [f'{topic}:={namespace}{topic[len("/cell"):]}' for topic in topics]
    return CellCommand('bag', 'play', str(SMALL_BAG), '--rate', str(RATE), '--clock', '100', '--topics', *topics,
                       '--remap', *remaps, '--start-paused', '--node-name', f'player{namespace.replace("/", "_")}')


def resume_and_wait(probe: GraphProbe, player: CellCommand, namespace: str) -> None:
    name = f'/player{namespace.replace("/", "_")}'
    probe.wait_for_service(f'{name}/resume', 30.0)
    time.sleep(1.0)  # the player's publishers and the node's subscriptions match
    assert probe.call(Trigger, f'{name}/resume', Trigger.Request(), timeout_s=10.0).success
    assert player.process.wait(timeout=120.0) == 0, player.interrupt()[1]


def test_the_small_bag_is_in_the_repository_and_small() -> None:
    size = sum(f.stat().st_size for f in SMALL_BAG.iterdir())
    assert size <= 21e6, size
    topics = BagReader(SMALL_BAG).topics
    assert {'/cell/camera/image', '/cell/daq/accel_z', '/clock', '/cell/orchestrator/hole_records'} <= set(topics)


def test_the_inspector_measures_the_recorded_images_as_it_did(graph: GraphHarness, probe: GraphProbe) -> None:
    namespace = f'/replay_insp_{int(time.monotonic() * 1000) % 100000}'
    expected = {(m.header.stamp.sec, m.header.stamp.nanosec): m
                for m in recorded('/cell/inspector/measurement', CountersinkMeasurement)}
    assert len(expected) >= 4
    graph.start_node('inspection', 'inspector', namespace=namespace, parameters=[{'use_sim_time': True}])
    measurements = Collector(probe, CountersinkMeasurement, f'{namespace}/inspector/measurement')
    logs = Collector(probe, Log, '/rosout', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    player = play(namespace, ['/cell/camera/image', '/cell/camera/camera_info'])
    try:
        resume_and_wait(probe, player, namespace)
        probe.wait_until(lambda: len(measurements.snapshot()) >= len(expected), 30.0, 'a measurement per image')
    finally:
        player.close()
        measurements.close()
        logs.close()
    got = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in measurements.snapshot()}
    assert set(got) == set(expected)
    for stamp, was in expected.items():
        now = got[stamp]
        assert now.valid == was.valid and now.reason_code == was.reason_code
        if was.valid:
            assert now.depth_mm == pytest.approx(was.depth_mm, abs=DEPTH_TOLERANCE_MM)
            assert now.top_diameter_mm == pytest.approx(was.top_diameter_mm, abs=DEPTH_TOLERANCE_MM)


def test_the_feature_extractor_computes_the_recorded_features_on_the_bags_clock(
        graph: GraphHarness, probe: GraphProbe) -> None:
    namespace = f'/replay_feat_{int(time.monotonic() * 1000) % 100000}'
    expected = {f.record_id: f for f in recorded('/cell/feature_extractor/features', CutFeatures)}
    assert len(expected) >= 4
    channels = [t for t in BagReader(SMALL_BAG).topics if t.startswith('/cell/daq/')]
    graph.start_node('orchestrator', 'feature_extractor', namespace=namespace, parameters=[{'use_sim_time': True}])
    features = Collector(probe, CutFeatures, f'{namespace}/feature_extractor/features',
                         QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE))
    logs = Collector(probe, Log, '/rosout', QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    player = play(namespace, channels)
    try:
        resume_and_wait(probe, player, namespace)
        probe.wait_until(lambda: len(features.snapshot()) >= len(expected), 30.0, 'features of every record')
        time.sleep(0.5)
    finally:
        player.close()
        features.close()
        logs.close()
    got = {f.record_id: f for f in features.snapshot()}
    assert set(got) == set(expected)
    for record_id, was in expected.items():
        now = got[record_id]
        assert now.signal_valid == was.signal_valid and list(now.names) == list(was.names)
        assert list(now.quality_issues) == list(was.quality_issues)
        np.testing.assert_allclose(now.values, was.values, rtol=FEATURE_RTOL, atol=1e-12)
        assert now.time_in_cut_s == pytest.approx(was.time_in_cut_s, rel=FEATURE_RTOL)
    # The extractor ran on the bag's clock: its log lines carry the bag's (simulated) time, not today's.
    start_ns, end_ns = bag_time_range_ns()
    stamps = [log.stamp.sec * 1_000_000_000 + log.stamp.nanosec for log in logs.snapshot()
              if log.name.endswith('feature_extractor') and 's in cut' in log.msg]
    assert stamps, 'the extractor logged its records'
    assert all(start_ns <= stamp <= end_ns + 5_000_000_000 for stamp in stamps), (stamps, start_ns, end_ns)
