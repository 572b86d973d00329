"""Short campaigns through the real nodes: the procedure of table 2 end to end, pause / resume /
abort through the services, and an orchestrator killed mid-campaign that resumes from its journal
without cutting any hole twice."""

from __future__ import annotations

import dataclasses
import itertools
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from cell_msgs.msg import CellState, HoleRecord, HoleTruth, RobotStatus
from cell_msgs.srv import StartCampaign
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from cell_bringup.config import GraphConfig, load_config
from cell_bringup.graph import LATCHED_QOS, GraphProbe
from cell_bringup.process import NodeProcess
from cell_bringup.testing import GraphHarness
from cell_sim.devices import TRUTH_QOS

NAMESPACES = itertools.count(1)
D1, D2, DELTA = 2.0, 2.74, 0.2
RECORD_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


class Watch:
    """What the campaign publishes: states, hole records, and (as the evaluator) the truth."""

    def __init__(self, probe: GraphProbe, namespace: str) -> None:
        self.lock = threading.Lock()
        self.states: list[CellState] = []
        self.records: list[HoleRecord] = []
        self.truth: list[HoleTruth] = []
        self.probe = probe
        self.subscriptions = [
            probe.node.create_subscription(CellState, f'{namespace}/orchestrator/state', self._add(self.states),
                                           LATCHED_QOS),
            probe.node.create_subscription(HoleRecord, f'{namespace}/orchestrator/hole_records',
                                           self._add(self.records), RECORD_QOS),
            probe.node.create_subscription(HoleTruth, f'{namespace}/sim/hole_truth', self._add(self.truth), TRUTH_QOS),
        ]

    def _add(self, into: list[Any]) -> Any:
        def add(message: Any) -> None:
            with self.lock:
                into.append(message)
        return add

    def state(self) -> CellState | None:
        with self.lock:
            return self.states[-1] if self.states else None

    def wait_state(self, names: set[str], timeout_s: float, campaign: str | None = None) -> CellState:
        def reached() -> CellState | None:
            state = self.state()
            ok = state is not None and state.state_name in names and (campaign is None or state.campaign_id == campaign)
            return state if ok else None
        return self.probe.wait_until(reached, timeout_s, f'the orchestrator reached {sorted(names)}')

    def close(self) -> None:
        for subscription in self.subscriptions:
            self.probe.node.destroy_subscription(subscription)


def cell_config(namespace: str, tmp_path: Path, *, rtf: float, with_orchestrator: bool) -> GraphConfig:
    """The default graph in ``namespace``, its GPR models in ``tmp_path``."""
    base = load_config('package://cell_bringup/config/cell.yaml')
    nodes = []
    for spec in base.nodes:
        if spec.executable == 'orchestrator' and not with_orchestrator:
            continue
        extra: dict[str, Any] = {}
        if spec.executable == 'sim_clock':
            extra = {'real_time_factor': rtf}
        elif spec.executable == 'gpr':
            extra = {'data_dir': str(tmp_path / 'gpr')}
        elif spec.executable == 'orchestrator':
            extra = orchestrator_parameters(tmp_path)
        nodes.append(dataclasses.replace(spec, namespace=namespace, parameters=(*spec.parameters, extra)))
    return dataclasses.replace(base, nodes=tuple(nodes), namespace=namespace)


def orchestrator_parameters(tmp_path: Path, holes: int = 14) -> dict[str, Any]:
    # The GPR fits from 10 rows on (its min_fit_samples).
    return {'use_sim_time': True, 'initial_dataset_size': 10, 'holes_per_panel': holes, 'last_panel': 1,
            'journal_path': str(tmp_path / 'journal.jsonl'), 'seed': 3}


@pytest.fixture
def namespace() -> Iterator[str]:
    yield f'/orch{next(NAMESPACES)}_{int(time.monotonic()) % 10000}'


def start(probe: GraphProbe, namespace: str, campaign: str, *, resume: bool = False) -> StartCampaign.Response:
    return probe.call(StartCampaign, f'{namespace}/orchestrator/start',
                      StartCampaign.Request(campaign_id=campaign, resume=resume), timeout_s=30.0)


def test_a_short_campaign_runs_table_2_through_the_real_nodes(
        graph: GraphHarness, probe: GraphProbe, namespace: str, tmp_path: Path) -> None:
    graph.launch(cell_config(namespace, tmp_path, rtf=10.0, with_orchestrator=True))
    watch = Watch(probe, namespace)
    try:
        probe.wait_for_service(f'{namespace}/orchestrator/start', 30.0)
        time.sleep(1.0)
        response = start(probe, namespace, 'short')
        assert response.success, response.message
        refused = start(probe, namespace, 'again')
        assert not refused.success and 'running' in refused.message
        final = watch.wait_state({'DONE', 'FAULT', 'ABORTED'}, 300.0, 'short')
        assert final.state_name == 'DONE', final.fault_reason
        probe.wait_until(lambda: len(watch.records) >= 14, 10.0, 'every hole record')
        with watch.lock:
            records, truth = list(watch.records), list(watch.truth)
    finally:
        watch.close()
    assert final.holes_done == final.holes_total == 14
    assert [r.hole for r in records] == list(range(1, 15))
    # Initial phase: the first cuts until 10 valid rows per model, every one inspected, none predicted.
    first_cuts = [r.cuts[0] for r in records]
    assert all(c.inspected and not c.predicted for c in first_cuts[:10])
    assert any(c.predicted for c in first_cuts[10:]), 'model 1 never predicted after its initial dataset'
    for record in records:
        cut1, cut2 = record.cuts[0], record.cuts[1]
        assert cut1.target_mm == pytest.approx(D1 + record.perturbation_mm)
        assert cut2.target_mm == pytest.approx(D2 - cut1.error_mm + record.perturbation_mm)
        for cut in record.cuts[:2]:
            assert cut.evaluated  # evaluation mode: every cut measured
            if cut.predicted:
                assert cut.inspected == (cut.predicted_std_f_mm > cut.threshold_mm)
            assert cut.added_to_dataset == (cut.inspected and cut.features_valid)
    # The truth (read here as the evaluator, never by the orchestrator): one cut of each number per
    # hole, and every final depth within tolerance.
    cuts = [(t.hole, t.cut) for t in truth]
    assert len(cuts) == len(set(cuts))
    final_depth = {t.hole: t.depth_mm for t in truth}
    assert all(abs(final_depth[h] - D2) <= DELTA for h in range(1, 15)), final_depth
    for name in ('orchestrator', 'feature_extractor', 'inspector', 'gpr'):
        subscriptions = probe.node_interfaces(f'{namespace}/{name}').subscriptions
        assert not [t for t in subscriptions if '/sim/' in t], (name, subscriptions)


def abort_in_a_cut(probe: GraphProbe, namespace: str, watch: Watch, master: list[RobotStatus],
                   drive: list[RobotStatus]) -> None:
    """Abort in the middle of a new campaign: ABORTED, the foot released, nothing cutting."""
    assert start(probe, namespace, 'aborted').success
    probe.wait_until(lambda: (watch.state() or CellState()).state_name == 'CUT', 60.0, 'a cut running')
    assert probe.call(Trigger, f'{namespace}/orchestrator/abort', Trigger.Request()).success
    aborted = watch.wait_state({'ABORTED'}, 60.0, 'aborted')
    assert aborted.state_name == 'ABORTED'
    time.sleep(0.5)
    assert master and not master[-1].clamped and drive and not drive[-1].cutting
    assert not probe.call(Trigger, f'{namespace}/orchestrator/abort', Trigger.Request()).success


def test_pause_resume_abort_and_a_killed_orchestrator_that_resumes_from_its_journal(
        graph: GraphHarness, probe: GraphProbe, namespace: str, tmp_path: Path) -> None:
    graph.launch(cell_config(namespace, tmp_path, rtf=10.0, with_orchestrator=False))
    parameters = orchestrator_parameters(tmp_path, holes=8)

    def orchestrator() -> NodeProcess:
        process = graph.start_node('orchestrator', 'orchestrator', namespace=namespace, parameters=[parameters])
        probe.wait_for_service(f'{namespace}/orchestrator/start', 30.0)
        time.sleep(1.0)
        return process

    watch = Watch(probe, namespace)
    master: list[RobotStatus] = []
    drive: list[RobotStatus] = []
    statuses = [probe.node.create_subscription(RobotStatus, f'{namespace}/{robot}/status', into.append, 10)
                for robot, into in (('master_robot', master), ('spindle_drive', drive))]
    try:
        first = orchestrator()
        assert start(probe, namespace, 'journal').success
        probe.wait_until(lambda: (watch.state() or CellState()).holes_done >= 1, 120.0, 'a hole done')
        assert probe.call(Trigger, f'{namespace}/orchestrator/pause', Trigger.Request()).success
        watch.wait_state({'PAUSED'}, 60.0)
        cuts_paused = len(watch.truth)
        time.sleep(1.5)
        assert len(watch.truth) == cuts_paused and watch.state().state_name == 'PAUSED'
        assert probe.call(Trigger, f'{namespace}/orchestrator/resume', Trigger.Request()).success
        probe.wait_until(lambda: len(watch.truth) > cuts_paused, 60.0, 'cutting again after resume')

        # The orchestrator dies in the middle of the campaign; a new one resumes from the journal.
        first.send_signal(signal.SIGKILL)
        first.wait(timeout_s=10.0)
        graph.stop(first)
        cut_before = len(watch.truth)
        with watch.lock:
            watch.states.clear()
        # The killed node stays in the graph until its lease ends: the new one is known by its first state.
        second = orchestrator()
        watch.wait_state({'IDLE'}, 60.0)
        time.sleep(1.0)
        resumed = start(probe, namespace, '', resume=True)
        assert resumed.success and resumed.campaign_id == 'journal', resumed.message
        final = watch.wait_state({'DONE', 'FAULT'}, 300.0, 'journal')
        assert final.state_name == 'DONE', final.fault_reason
        assert len(watch.truth) > cut_before
        cuts = [(t.hole, t.cut) for t in watch.truth]
        assert len(cuts) == len(set(cuts)), cuts  # no hole's cut twice
        probe.wait_until(lambda: {r.hole for r in watch.records} >= set(range(1, 9)), 10.0, 'every hole recorded')

        abort_in_a_cut(probe, namespace, watch, master, drive)
        graph.stop(second)
    finally:
        watch.close()
        for subscription in statuses:
            probe.node.destroy_subscription(subscription)
