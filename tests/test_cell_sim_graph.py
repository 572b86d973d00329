"""One full hole through the simulated cell's nodes: move, clamp, cut 1, unclamp, pivot,
capture, pivot back, clamp, cut 2; the DAQ streams, the truth and the interlocks on the way."""

from __future__ import annotations

import collections
import dataclasses
import itertools
import pathlib
import textwrap
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from cell_msgs.action import Capture, Clamp, Countersink, Inspect, MoveToHole, SetPivot
from cell_msgs.msg import CountersinkMeasurement, HoleTruth, RobotStatus, SensorBlock
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from cell_bringup.graph import GraphProbe
from cell_bringup.launcher import Launcher
from cell_bringup.testing import GraphHarness
from cell_common.qos import LATCHED_QOS, SENSOR_QOS
from cell_sim.camera_node import TRUTH_WAIT_S
from cell_sim.camera_view import gauge_depth_mm, render_view
from cell_sim.devices import TRUTH_QOS
from cell_sim.geometry import top_diameter_mm
from cell_sim.process_model import ProcessModel
from cell_sim.scenario import load_scenario
from cell_sim.signals import timeline

NAMESPACES = itertools.count(1)
RATES = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}
BLOCK = 1024


class Recorder:
    """Keeps what arrives on the DAQ streams, the truth topic and /clock."""

    def __init__(self, probe: GraphProbe, namespace: str) -> None:
        self.namespace = namespace
        self.lock = threading.Lock()
        self.blocks: dict[str, list[SensorBlock]] = collections.defaultdict(list)
        self.truth: list[HoleTruth] = []
        self.measurements: list[CountersinkMeasurement] = []
        self.clock_ns = 0
        node = probe.node
        self.subscriptions = [
            node.create_subscription(SensorBlock, f'{namespace}/daq/{channel}', self._on_block, SENSOR_QOS)
            for channel in RATES]
        self.subscriptions.append(node.create_subscription(HoleTruth, f'{namespace}/sim/hole_truth', self._on_truth,
                                                           TRUTH_QOS))
        self.subscriptions.append(node.create_subscription(
            CountersinkMeasurement, f'{namespace}/inspector/measurement', self._on_measurement, 10))
        self.subscriptions.append(node.create_subscription(
            Clock, '/clock', self._on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)))
        self.node = node

    def _on_block(self, block: SensorBlock) -> None:
        with self.lock:
            self.blocks[block.channel].append(block)

    def _on_truth(self, truth: HoleTruth) -> None:
        with self.lock:
            self.truth.append(truth)

    def _on_measurement(self, measurement: CountersinkMeasurement) -> None:
        with self.lock:
            self.measurements.append(measurement)

    def _on_clock(self, clock: Clock) -> None:
        self.clock_ns = clock.clock.sec * 1_000_000_000 + clock.clock.nanosec

    def close(self) -> None:
        for subscription in self.subscriptions:
            self.node.destroy_subscription(subscription)


@dataclasses.dataclass
class Cell:
    """The simulated cell of one test, in its own namespace."""

    launcher: Launcher
    recorder: Recorder
    probe: GraphProbe
    namespace: str

    def act(self, action_type: Any, name: str, **goal: object) -> Any:
        """Run an action (``name`` relative to the namespace) to its result."""
        return self.probe.run_action(action_type, f'{self.namespace}/{name}', action_type.Goal(**goal),
                                     timeout_s=60.0)


@pytest.fixture
def cell(graph: GraphHarness, tmp_path: pathlib.Path) -> Iterator[Cell]:
    # A namespace per test: the graph may still list the previous test's nodes for a while.
    namespace = f'/hole{next(NAMESPACES)}'
    config = tmp_path / 'sim.yaml'
    config.write_text(textwrap.dedent(f'''
        namespace: {namespace}
        parameters: [{{use_sim_time: true}}]
        nodes:
          - {{package: cell_sim, executable: sim_clock, parameters: [{{use_sim_time: false, real_time_factor: 4.0}}]}}
          - {{package: cell_sim, executable: master_robot}}
          - {{package: cell_sim, executable: slave_robot}}
          - {{package: cell_sim, executable: spindle_drive}}
          - {{package: cell_sim, executable: daq}}
          - {{package: cell_sim, executable: camera}}
          - {{package: inspection, executable: inspector}}
    '''))
    recorder = Recorder(graph.probe, namespace)
    launcher = graph.launch(config)
    for action in ('master_robot/move_to_hole', 'slave_robot/move_to_hole', 'master_robot/clamp',
                   'master_robot/set_pivot', 'spindle_drive/countersink', 'camera/capture', 'inspector/inspect'):
        graph.probe.wait_for_action(f'{namespace}/{action}', 20.0)
    yield Cell(launcher, recorder, graph.probe, namespace)
    recorder.close()





def test_one_full_hole_through_the_nodes(cell: Cell) -> None:
    recorder, probe = cell.recorder, cell.probe
    codes = Countersink.Result
    # Refusals on the way: each interlock answers with its own code.
    assert cell.act(Clamp, 'master_robot/clamp', clamp=True).code == Clamp.Result.FAULT  # not at a hole
    assert cell.act(MoveToHole, 'slave_robot/move_to_hole', panel=1, hole=45).code == MoveToHole.Result.INVALID_HOLE
    assert cell.act(MoveToHole, 'master_robot/move_to_hole', panel=1, hole=5).success
    assert cell.act(Clamp, 'master_robot/clamp', clamp=True).code == Clamp.Result.SLAVE_NOT_IN_CONTACT
    assert cell.act(MoveToHole, 'slave_robot/move_to_hole', panel=1, hole=5, contact=True).success
    assert cell.act(Countersink, 'spindle_drive/countersink', record_id='r0', panel=1, hole=5, cut=1,
               target_depth_mm=2.0).code == codes.NOT_CLAMPED
    assert cell.act(Capture, 'camera/capture', record_id='r0').code == Capture.Result.PIVOT_NOT_IN_CAMERA

    assert cell.act(Clamp, 'master_robot/clamp', clamp=True).success
    assert cell.act(SetPivot, 'master_robot/set_pivot', position=SetPivot.Goal.CAMERA).code == SetPivot.Result.CLAMPED
    assert cell.act(MoveToHole, 'master_robot/move_to_hole', panel=1, hole=6).code == MoveToHole.Result.CLAMPED
    assert cell.act(Countersink, 'spindle_drive/countersink', record_id='r0', panel=1, hole=5, cut=1,
               target_depth_mm=9.0).code == codes.TARGET_OUT_OF_LIMITS
    cut1 = cell.act(Countersink, 'spindle_drive/countersink', record_id='p01_h05_c1', panel=1, hole=5, cut=1,
               target_depth_mm=2.1)
    assert cut1.success and cut1.stroke_depth_mm == pytest.approx(2.1)
    assert cell.act(Countersink, 'spindle_drive/countersink', record_id='p01_h05_c1', panel=1, hole=5, cut=1,
                    target_depth_mm=2.1).code == codes.ALREADY_CUT  # never the same cut twice

    # The inspection: release, pivot to the camera, capture, pivot back, clamp again.
    inspection_began = recorder.clock_ns
    steps = [cell.act(Clamp, 'master_robot/clamp', clamp=False),
             cell.act(SetPivot, 'master_robot/set_pivot', position=SetPivot.Goal.CAMERA)]
    assert cell.act(Countersink, 'spindle_drive/countersink', record_id='r0', panel=1, hole=5, cut=2,
               target_depth_mm=2.7).code == codes.NOT_CLAMPED
    capture = cell.act(Capture, 'camera/capture', record_id='p01_h05_c1')
    # The inspector measures the image the camera published, and measures on demand.
    stamp = capture.image.header.stamp
    published = probe.wait_until(lambda: next((m for m in recorder.measurements if m.header.stamp == stamp), None),
                                 20.0, 'no measurement of the captured image')
    inspected = cell.act(Inspect, 'inspector/inspect', record_id='p01_h05_c1', timeout_s=20.0)
    steps += [capture, cell.act(SetPivot, 'master_robot/set_pivot', position=SetPivot.Goal.TOOL),
              cell.act(Clamp, 'master_robot/clamp', clamp=True)]
    assert all(step.success for step in steps)
    assert capture.image.encoding == 'mono8' and capture.image.width * capture.image.height >= 1.5e6
    assert len(capture.image.data) == capture.image.step * capture.image.height
    assert capture.camera_info.k[0] == pytest.approx(1.0 / load_scenario().camera.mm_per_pixel)
    # The paper's inspection overhead is 7-8 s. Each device takes at least its own (simulated)
    # time; more only by the machine's scheduling delays (seen up to 2 s of simulated time at a
    # real-time factor of 4 on 2 loaded cores) or, for the capture, the wall time of rendering.
    nominal = {'release': 0.3, 'pivot': 3.2, 'capture': 0.6, 'pivot back': 3.2, 'clamp': 0.4}
    assert 7.0 <= sum(nominal.values()) <= 8.0
    for (name, seconds), step in zip(nominal.items(), steps, strict=True):
        assert seconds - 0.05 <= step.duration_s <= seconds + 4.0, name
    assert (recorder.clock_ns - inspection_began) / 1e9 >= 7.0

    cut2_goal = Countersink.Goal(record_id='p01_h05_c2', panel=1, hole=5, cut=2, target_depth_mm=2.65)
    running = probe.send_goal(Countersink, f'{cell.namespace}/spindle_drive/countersink', cut2_goal)
    # The same goal again while it runs (a client that lost the first's answer): retryable, not ALREADY_CUT.
    assert cell.act(Countersink, 'spindle_drive/countersink', record_id='p01_h05_c2', panel=1, hole=5, cut=2,
                    target_depth_mm=2.65).code == codes.CUT_RUNNING
    cut2 = probe.action_result(running, 60.0)
    assert cut2.success
    assert cell.act(Clamp, 'master_robot/clamp', clamp=False).success

    probe.wait_until(lambda: len(recorder.truth) >= 2 and all(
        any(b.record_id == 'p01_h05_c2' and b.end_of_record for b in recorder.blocks[c]) for c in RATES),
        20.0, 'the truth and the last blocks of cut 2')
    check_truth(recorder.truth)
    model = ProcessModel(load_scenario())
    first = model.cut(model.site(1, 5), 1, recorder.truth[0].target_mm, engage_depth_mm=0.0)
    for measurement in (published, inspected.measurement):
        assert measurement.valid, measurement.reason
        # What the camera reads is the rim it sees (the gauge's error), to 0.01 mm.
        assert measurement.depth_mm == pytest.approx(gauge_depth_mm(model, 1, 5, 1, first.depth_mm), abs=0.01)
    for record in ('p01_h05_c1', 'p01_h05_c2'):
        for channel, rate in RATES.items():
            check_stream([b for b in recorder.blocks[channel] if b.record_id == record], rate)


def check_truth(truths: list[HoleTruth]) -> None:
    first, second = truths[0], truths[1]
    assert (first.cut, second.cut) == (1, 2)
    assert second.engage_depth_mm == first.depth_mm
    model = ProcessModel(load_scenario())
    for truth in (first, second):
        # The node's world is the pure process model's, hole by hole (its draws are seeded by the hole).
        expected = model.cut(model.site(truth.panel, truth.hole), truth.cut, truth.target_mm,
                             engage_depth_mm=truth.engage_depth_mm)
        assert truth.depth_mm == pytest.approx(expected.depth_mm, abs=1e-12)
        assert (truth.systematic_mm, truth.load_mm, truth.random_mm, truth.reclamp_mm) == pytest.approx(
            (expected.systematic_mm, expected.load_mm, expected.random_mm, expected.reclamp_mm), abs=1e-12)
        # The cone springs back from the deepest point of the tip (which no truth field carries).
        assert truth.depth_mm <= truth.target_mm + truth.systematic_mm + truth.load_mm + truth.random_mm \
            + truth.reclamp_mm + 1e-12
        assert truth.top_diameter_mm == pytest.approx(
            top_diameter_mm(truth.depth_mm, pilot_diameter_mm=4.8, included_angle_deg=100.0))
    assert first.systematic_mm == second.systematic_mm and first.reclamp_mm == 0.0


def check_stream(blocks: list[SensorBlock], rate: float) -> None:
    """Consecutive blocks, no gaps, the rate, stamps in simulated time, one end of record."""
    assert blocks, 'no blocks'
    indices = [b.first_sample_index for b in blocks]
    assert indices == sorted(indices) and indices[0] == 0
    for block, following in itertools.pairwise(blocks):
        assert following.first_sample_index == block.first_sample_index + len(block.data)  # no gaps
        assert len(block.data) == BLOCK
        stamp = block.header.stamp.sec + block.header.stamp.nanosec * 1e-9
        next_stamp = following.header.stamp.sec + following.header.stamp.nanosec * 1e-9
        assert next_stamp - stamp == pytest.approx(BLOCK / rate, abs=2e-9)
    assert [b.end_of_record for b in blocks].count(True) == 1 and blocks[-1].end_of_record
    assert all(b.sample_rate_hz == rate for b in blocks)
    assert {(b.panel, b.hole) for b in blocks} == {(1, 5)}
    total = blocks[-1].first_sample_index + len(blocks[-1].data)
    assert 1.0 < total / rate < 3.0  # a record lasts from the clamp to the drive's return


def test_a_canceled_cut_stops_short_and_closes_its_record(cell: Cell) -> None:
    recorder, probe = cell.recorder, cell.probe
    assert cell.act(MoveToHole, 'slave_robot/move_to_hole', panel=2, hole=30, contact=True).success
    assert cell.act(MoveToHole, 'master_robot/move_to_hole', panel=2, hole=30).success
    assert cell.act(Clamp, 'master_robot/clamp', clamp=True).success
    feedback: list[Countersink.Feedback] = []
    target = 3.5
    handle = probe.send_goal(Countersink, f'{cell.namespace}/spindle_drive/countersink', Countersink.Goal(
        record_id='p02_h30_c1', panel=2, hole=30, cut=1, target_depth_mm=target), feedback=feedback)
    # Cancel during the rapid approach: the feed to 3.5 mm then leaves a full second (simulated)
    # for the cancel and the DAQ's truncation to take effect, even on a loaded machine.
    probe.wait_until(lambda: any(f.phase == 'approach' for f in feedback), 30.0, 'the drive did not start')
    assert probe.cancel_goal(handle).goals_canceling
    result = probe.action_result(handle, 30.0)
    assert not result.success and result.code == Countersink.Result.CANCELED
    probe.wait_until(lambda: any(t.record_id == 'p02_h30_c1' for t in recorder.truth), 10.0, 'no truth')
    truth = next(t for t in recorder.truth if t.record_id == 'p02_h30_c1')
    assert truth.aborted and truth.depth_mm < target + truth.systematic_mm - 0.2
    # The record ends early, with its last block.
    probe.wait_until(lambda: all(any(b.record_id == 'p02_h30_c1' and b.end_of_record for b in recorder.blocks[c])
                                 for c in RATES), 10.0, 'the record was not closed')
    full_s = timeline(load_scenario(), target).end_s
    for channel, rate in RATES.items():
        blocks = [b for b in recorder.blocks[channel] if b.record_id == 'p02_h30_c1']
        indices = [b.first_sample_index for b in blocks]
        assert indices == list(range(0, indices[-1] + 1, 1024))
        assert (indices[-1] + len(blocks[-1].data)) / rate < full_s - 0.2  # shorter than the full record
    # The drive is free again and the foot can be released.
    assert cell.act(Clamp, 'master_robot/clamp', clamp=False).success


def test_a_canceled_move_leaves_the_robot_between_holes(cell: Cell) -> None:
    probe = cell.probe
    # A whole move first: the probe's feedback subscription then matches the server's before the move
    # to cancel starts (on a loaded machine discovery took longer than that move's middle part).
    warm_up: list[MoveToHole.Feedback] = []
    first = probe.send_goal(MoveToHole, f'{cell.namespace}/master_robot/move_to_hole',
                            MoveToHole.Goal(panel=1, hole=1), feedback=warm_up)
    assert probe.action_result(first, 60.0).success
    probe.wait_until(lambda: bool(warm_up), 10.0, 'no feedback')
    feedback: list[MoveToHole.Feedback] = []
    handle = probe.send_goal(MoveToHole, f'{cell.namespace}/master_robot/move_to_hole',
                             MoveToHole.Goal(panel=3, hole=44), feedback=feedback)
    probe.wait_until(lambda: any(0.1 < f.progress < 0.9 for f in feedback), 30.0, 'no progress')
    probe.cancel_goal(handle)
    result = probe.action_result(handle, 30.0)
    assert result.code == MoveToHole.Result.CANCELED
    assert cell.act(Clamp, 'master_robot/clamp', clamp=True).code == Clamp.Result.FAULT  # not at a hole


def test_a_capture_waits_for_the_truth_of_its_cut(graph: GraphHarness, tmp_path: pathlib.Path) -> None:
    """A capture images the cut it names, however late that cut's truth comes (a restarted drive's
    or camera's late-joining reader), and a retake of it likewise; one whose truth never comes
    images the hole as last known."""
    namespace = f'/hole{next(NAMESPACES)}'
    config = tmp_path / 'camera.yaml'
    config.write_text(textwrap.dedent(f'''
        namespace: {namespace}
        parameters: [{{use_sim_time: true}}]
        nodes:
          - {{package: cell_sim, executable: sim_clock, parameters: [{{use_sim_time: false, real_time_factor: 4.0}}]}}
          - {{package: cell_sim, executable: camera}}
    '''))
    graph.launch(config)
    probe = graph.probe
    probe.wait_for_action(f'{namespace}/camera/capture', 20.0)
    node = probe.node
    status = node.create_publisher(RobotStatus, f'{namespace}/master_robot/status', LATCHED_QOS)
    truths = node.create_publisher(HoleTruth, f'{namespace}/sim/hole_truth', TRUTH_QOS)
    status.publish(RobotStatus(robot='master', panel=1, hole=5, pivot=RobotStatus.PIVOT_CAMERA, moving=False))
    truths.publish(HoleTruth(record_id='t_p01_h05_c1', panel=1, hole=5, cut=1, depth_mm=2.05))

    def capture(record_id: str) -> Any:
        return probe.run_action(Capture, f'{namespace}/camera/capture', Capture.Goal(record_id=record_id),
                                timeout_s=60.0)

    model = ProcessModel(load_scenario())
    first = capture('t_p01_h05_c1')
    assert first.success and bytes(first.image.data) == render_view(model, 1, 5, 1, 2.05).image.tobytes()

    result: list[Any] = []
    late = threading.Thread(target=lambda: result.append(capture('t_p01_h05_c2')))
    late.start()
    time.sleep(1.5)  # the capture is waiting: cut 2's truth is not in
    assert not result
    truths.publish(HoleTruth(record_id='t_p01_h05_c2', panel=1, hole=5, cut=2, depth_mm=2.71))
    late.join(30.0)
    assert result and result[0].success
    assert bytes(result[0].image.data) == render_view(model, 1, 5, 2, 2.71).image.tobytes()
    retake = capture('t_p01_h05_c2_r1')
    assert bytes(retake.image.data) == render_view(model, 1, 5, 2, 2.71, attempt=1).image.tobytes()
    began = time.monotonic()
    evaluation = capture('t_p01_h05_c2_eval')  # an evaluation measurement of cut 2: no wait
    assert evaluation.success and time.monotonic() - began < TRUTH_WAIT_S
    assert bytes(evaluation.image.data) == render_view(model, 1, 5, 2, 2.71, attempt=2).image.tobytes()

    began = time.monotonic()
    never = capture('t_p01_h05_c3')  # a cut that never reached the drive: the hole as it is
    assert never.success and time.monotonic() - began >= TRUTH_WAIT_S
    assert bytes(never.image.data) == render_view(model, 1, 5, 2, 2.71, attempt=3).image.tobytes()
    for entity in (status, truths):
        node.destroy_publisher(entity)
