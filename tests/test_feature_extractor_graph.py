"""The feature extractor on the simulated cell's DAQ streams: one CutFeatures per record, valid,
with the time in cut of the depth the simulator reached (its truth read by the test only)."""

from __future__ import annotations

import dataclasses
import itertools
import pathlib
import textwrap
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from cell_msgs.action import Clamp, Countersink, MoveToHole
from cell_msgs.msg import CutFeatures, HoleTruth

from cell_bringup.graph import GraphProbe
from cell_bringup.testing import GraphHarness
from cell_common.qos import RECORD_QOS
from cell_sim.devices import TRUTH_QOS
from cell_sim.process_model import ProcessModel
from cell_sim.scenario import load_scenario
from orchestrator.features import feature_names

NAMESPACES = itertools.count(1)
# record id, hole, cut, target depth mm: a first cut, its second step, a first cut elsewhere.
CUTS = [('p01_h05_c1', 5, 1, 2.0), ('p01_h05_c2', 5, 2, 2.74), ('p01_h06_c1', 6, 1, 2.3)]


@dataclasses.dataclass
class Extractor:
    """The DAQ's side of the cell and the feature extractor, in a namespace of their own."""

    probe: GraphProbe
    namespace: str
    lock: threading.Lock = dataclasses.field(default_factory=threading.Lock)
    features: list[CutFeatures] = dataclasses.field(default_factory=list)
    truths: list[HoleTruth] = dataclasses.field(default_factory=list)

    def on_features(self, message: CutFeatures) -> None:
        with self.lock:
            self.features.append(message)

    def on_truth(self, message: HoleTruth) -> None:
        with self.lock:
            self.truths.append(message)

    def act(self, action_type: Any, name: str, **goal: object) -> None:
        result = self.probe.run_action(action_type, f'{self.namespace}/{name}', action_type.Goal(**goal),
                                       timeout_s=60.0)
        assert result.success, result.message


@pytest.fixture
def extractor(graph: GraphHarness, tmp_path: pathlib.Path) -> Iterator[Extractor]:
    namespace = f'/features{next(NAMESPACES)}'
    config = tmp_path / 'features.yaml'
    config.write_text(textwrap.dedent(f'''
        namespace: {namespace}
        parameters: [{{use_sim_time: true}}]
        nodes:
          - {{package: cell_sim, executable: sim_clock, parameters: [{{use_sim_time: false, real_time_factor: 4.0}}]}}
          - {{package: cell_sim, executable: master_robot}}
          - {{package: cell_sim, executable: slave_robot}}
          - {{package: cell_sim, executable: spindle_drive}}
          - {{package: cell_sim, executable: daq}}
          - {{package: orchestrator, executable: feature_extractor}}
    '''))
    probe = graph.probe
    cell = Extractor(probe, namespace)
    subscriptions = [
        probe.node.create_subscription(CutFeatures, f'{namespace}/feature_extractor/features', cell.on_features,
                                       RECORD_QOS),
        probe.node.create_subscription(HoleTruth, f'{namespace}/sim/hole_truth', cell.on_truth, TRUTH_QOS)]
    try:
        graph.launch(config)
        for action in ('master_robot/move_to_hole', 'slave_robot/move_to_hole', 'master_robot/clamp',
                       'spindle_drive/countersink'):
            probe.wait_for_action(f'{namespace}/{action}', 20.0)
        probe.wait_for_topic(f'{namespace}/feature_extractor/features', 'cell_msgs/msg/CutFeatures', 20.0)
        yield cell
    finally:
        for subscription in subscriptions:
            probe.node.destroy_subscription(subscription)


def test_one_valid_feature_vector_per_cut(extractor: Extractor) -> None:
    for hole in (5, 6):
        extractor.act(MoveToHole, 'slave_robot/move_to_hole', panel=1, hole=hole, contact=True)
        extractor.act(MoveToHole, 'master_robot/move_to_hole', panel=1, hole=hole)
        extractor.act(Clamp, 'master_robot/clamp', clamp=True)
        for record_id, _, cut, target in (c for c in CUTS if c[1] == hole):
            extractor.act(Countersink, 'spindle_drive/countersink', record_id=record_id, panel=1, hole=hole,
                          cut=cut, target_depth_mm=target)
        extractor.act(Clamp, 'master_robot/clamp', clamp=False)
    extractor.probe.wait_until(lambda: len(extractor.features) >= len(CUTS) and len(extractor.truths) >= len(CUTS),
                               30.0, 'a feature vector and the truth of every cut')

    with extractor.lock:
        received, truth = list(extractor.features), {t.record_id: t for t in extractor.truths}
    assert [f.record_id for f in received] == [c[0] for c in CUTS]  # one each, in order
    feed = load_scenario().process.feed_mm_per_s
    model = ProcessModel(load_scenario())
    names = list(feature_names())
    for message, (record_id, hole, cut, _) in zip(received, CUTS, strict=True):
        assert (message.panel, message.hole, message.cut) == (1, hole, cut)
        # Valid: no block was lost on the way either (a lost block is a dropout).
        assert message.signal_valid and list(message.quality_issues) == [], message.quality_issues
        assert list(message.names) == names and len(message.values) == len(names) >= 200
        assert np.all(np.isfinite(message.values))
        values = dict(zip(message.names, message.values, strict=True))
        assert (values['hole_number'], values['cut_number']) == (hole, cut)
        assert values['time_in_cut_s'] == message.time_in_cut_s
        # The time in cut is the stroke from the tool's first contact to the target over the feed,
        # to 6 ms (the contact from the simulator's own model: the same draws, seeded by the hole).
        cut_truth = truth[record_id]
        contact = model.cut(model.site(1, hole), cut, cut_truth.target_mm,
                            engage_depth_mm=cut_truth.engage_depth_mm).contact_stroke_mm
        expected = (cut_truth.target_mm - contact) / feed
        assert message.time_in_cut_s == pytest.approx(expected, abs=0.006)
    first, second, other = received
    # About 2.2 mm at the feed; the second step 0.74 mm plus what the first cone sprang back.
    assert 0.40 <= first.time_in_cut_s <= 0.47 and 0.13 <= second.time_in_cut_s <= 0.19
    assert second.time_in_cut_s < first.time_in_cut_s < other.time_in_cut_s
    # Stamped with each record's start in simulated time; the second cut comes after the first's record.
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in received]
    assert stamps[0] > 0.0 and stamps == sorted(stamps) and stamps[1] - stamps[0] > 1.0
