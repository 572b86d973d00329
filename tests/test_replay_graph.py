"""Replay regression: the small full-fidelity bag in bags/ played into a live inspector and a live feature
extractor, whose outputs must match what the bag recorded of the same nodes during the campaign.

The bag's topics are remapped into a namespace of the test's own, and played with ``--clock`` so that
the nodes (``use_sim_time``) run on the bag's time, which the stamp of a node's parameter event shows
(rclpy stamps those with the node's clock; its log lines always carry the system time).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cell_msgs.msg import CountersinkMeasurement, CutFeatures
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbag2_interfaces.srv import Resume

from cell_bag.reader import BagReader
from cell_bringup.graph import GraphProbe
from cell_bringup.testing import CellCommand, GraphHarness
from cell_common.errors import GraphTimeoutError

SMALL_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'small_full_fidelity'
RATE = 20.0  # the bag's simulated time (recorded at RTF 40), played 20 times faster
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
    """Play ``topics`` into ``namespace``, from a second before the first of them (the bag starts with the
    graph's bring-up), with /clock, once every topic's subscription has matched (the blocks are best
    effort: one published before it matched is lost, and with it its cut)."""
    reader = BagReader(SMALL_BAG)
    first_ns = min(m.log_time_ns for m in reader.messages(set(topics)))
    offset_s = max((first_ns - bag_time_range_ns()[0]) / 1e9 - 1.0, 0.0)
    remaps = [f'{topic}:={namespace}{topic[len("/cell"):]}' for topic in topics]
    return CellCommand('bag', 'play', str(SMALL_BAG), '--rate', str(RATE), '--clock', '100', '--topics', *topics,
                       '--remap', *remaps, '--start-offset', f'{offset_s:.3f}', '--start-paused',
                       '--wait-for-subscribers', '30',
                       '--node-name', f'player{namespace.replace("/", "_")}')


def resume_and_wait(probe: GraphProbe, player: CellCommand, namespace: str, topics: list[str]) -> None:
    name = f'/player{namespace.replace("/", "_")}'
    probe.wait_for_service(f'{name}/resume', 30.0)
    remapped = [f'{namespace}{topic[len("/cell"):]}' for topic in topics]
    probe.wait_until(lambda: all(probe.node.count_publishers(t) > 0 and probe.node.count_subscribers(t) > 0
                                 for t in remapped), 30.0, 'the player and the node on every played topic')
    time.sleep(1.0)  # discovered on our side: let their endpoints match too (the blocks are best effort)
    # Resume is idempotent: sent again if the first request went out before the server's endpoints matched ours.
    probe.call(Resume, f'{name}/resume', Resume.Request(), timeout_s=10.0, resend_after_s=2.0)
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
    topics = ['/cell/camera/image', '/cell/camera/camera_info']
    player = play(namespace, topics)
    try:
        resume_and_wait(probe, player, namespace, topics)
        probe.wait_until(lambda: len(measurements.snapshot()) >= len(expected), 30.0, 'a measurement per image')
    finally:
        player.close()
        measurements.close()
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
    events = Collector(probe, ParameterEvent, '/parameter_events',
                       QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    player = play(namespace, channels)
    try:
        resume_and_wait(probe, player, namespace, channels)
        try:
            probe.wait_until(lambda: len(features.snapshot()) >= len(expected), 30.0,
                             f'features of every one of the {len(expected)} records')
        except GraphTimeoutError as error:  # which cut's blocks were lost (best effort), for the next look
            came = sorted(f.record_id for f in features.snapshot())
            raise AssertionError(f'{error}: got {came}, expected {sorted(expected)}') from error
        # A parameter event carries the node's clock: set a parameter to its own value and read the stamp.
        set_to = Parameter('record_timeout_s', value=5.0).to_parameter_msg()
        answer = probe.call(SetParameters, f'{namespace}/feature_extractor/set_parameters',
                            SetParameters.Request(parameters=[set_to]), timeout_s=10.0)
        assert answer.results[0].successful
        probe.wait_until(lambda: own_events(events.snapshot(), namespace), 10.0, "the extractor's parameter event")
    finally:
        player.close()
        features.close()
        events.close()
    got = {f.record_id: f for f in features.snapshot()}
    assert set(got) == set(expected)
    for record_id, was in expected.items():
        now = got[record_id]
        assert now.signal_valid == was.signal_valid
        assert list(now.quality_issues) == list(was.quality_issues)
        # Every feature the bag recorded, computed again; features added since come on top.
        now_values = dict(zip(now.names, now.values, strict=True))
        assert set(was.names) <= set(now_values), sorted(set(was.names) - set(now_values))
        np.testing.assert_allclose([now_values[name] for name in was.names], was.values,
                                   rtol=FEATURE_RTOL, atol=1e-12)
        assert now.time_in_cut_s == pytest.approx(was.time_in_cut_s, rel=FEATURE_RTOL)
    # The extractor ran on the bag's clock (played /clock), not on today's.
    start_ns, end_ns = bag_time_range_ns()
    stamp = own_events(events.snapshot(), namespace)[-1].stamp
    assert start_ns <= stamp.sec * 1_000_000_000 + stamp.nanosec <= end_ns, (stamp, start_ns, end_ns)


def own_events(events: list[ParameterEvent], namespace: str) -> list[ParameterEvent]:
    return [e for e in events if e.node == f'{namespace}/feature_extractor'
            and any(p.name == 'record_timeout_s' for p in e.changed_parameters)]
