"""The procedure of table 2 against a fake cell: initial phase, decisions both ways, refits, targets,
third cut, faults and timeouts, inspections that fail, pause / resume / abort, and resuming from
the journal without cutting a hole twice."""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from cell_msgs.msg import HoleRecord

from orchestrator import procedure as procedure_module
from orchestrator.errors import AbortRequestedError, CutLostError, StepError
from orchestrator.journal import Journal
from orchestrator.procedure import (
    CellPort,
    Control,
    Features,
    HoleResult,
    Measurement,
    Prediction,
    Procedure,
    ProcedureConfig,
    State,
    Status,
    Verdict,
    perturbation_mm,
)

D1, D2 = 2.0, 2.74


class CrashError(BaseException):
    """The orchestrator process dies here (nothing after it runs, nothing catches it)."""


class FakeCell:
    """A cell whose cut n of a hole reaches T + bias(hole) + noise, with scripted model answers.

    ``calls`` logs every call in order. ``std`` gives the predicted std_f per (model, call index);
    ``failures`` maps a method name to a list of exceptions raised on its next calls.
    """

    def __init__(self, *, bias_mm: float = 0.15, std: Callable[[int, int], float] | None = None,
                 prediction_error_mm: float = 0.01) -> None:
        self.bias_mm = bias_mm
        self.std = std or (lambda model, index: 0.01)
        self.prediction_error_mm = prediction_error_mm
        self.calls: list[tuple] = []
        self.failures: dict[str, list[BaseException]] = {}
        self.depth: dict[tuple[int, int], float] = {}
        self.location: tuple[int, int] | None = None
        self.clamped = False
        self.camera = False
        self.last_cut: str | None = None
        self.predictions = {1: 0, 2: 0}
        self.datasets: dict[int, list[str]] = {1: [], 2: []}
        self.rows: dict[str, tuple[tuple[float, ...], float]] = {}  # each sample id's features and label
        self.targets: list[float] = []
        self.last_target = 0.0
        self.measure: Callable[[str, float], Measurement] = lambda capture, depth: Measurement(True, depth)
        self.on_call: Callable[[str], None] = lambda name: None

    def _enter(self, name: str, *args: object) -> None:
        self.calls.append((name, *args))
        self.on_call(name)
        pending = self.failures.get(name)
        if pending:
            raise pending.pop(0)

    def prepare(self) -> None:
        self._enter('prepare')

    def move_to_hole(self, panel: int, hole: int) -> None:
        self._enter('move_to_hole', panel, hole)
        assert not self.clamped
        self.location = (panel, hole)

    def clamp(self, clamped: bool) -> None:
        self._enter('clamp', clamped)
        assert not self.camera or not clamped
        self.clamped = clamped

    def pivot(self, camera: bool) -> None:
        self._enter('pivot', camera)
        assert not self.clamped
        self.camera = camera

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        self._enter('cut', record_id, cut, target_mm)
        assert self.clamped and not self.camera and self.location == (panel, hole)
        reached = target_mm + self.bias_mm + 0.001 * (hole % 5)
        self.depth[panel, hole] = max(self.depth.get((panel, hole), 0.0), reached)
        self.last_cut = record_id
        self.last_target = target_mm

    def features(self, record_id: str) -> Features:
        self._enter('features', record_id)
        panel, hole = self.location or (0, 0)
        # A signal that tells the depth reached beyond the target, as the stroke and AE tell the cell's.
        return Features(record_id, ('excess_signal', 'hole'), (self.depth[panel, hole] - self.last_target,
                                                                float(hole)), True)

    def inspect(self, capture_id: str) -> Measurement:
        self._enter('inspect', capture_id)
        assert self.camera and not self.clamped
        return self.measure(capture_id, self.depth[self.location or (0, 0)])

    def predict(self, model: int, features: Features) -> Prediction:
        self._enter('predict', model)
        index = self.predictions[model]
        self.predictions[model] += 1
        std_f = self.std(model, index)  # and a measurement noise of 0.03 mm
        return Prediction(features.values[0] + self.prediction_error_mm, std_f, math.hypot(std_f, 0.03),
                          len(self.datasets[model]))

    def train(self, model: int, sample_id: str, features: Features, depth_mm: float,
              fit: bool) -> Callable[[], int]:
        self._enter('train', model, sample_id, fit)
        row = (features.values, depth_mm)
        if sample_id in self.datasets[model]:  # a Train sent again after a lost answer: the same row
            if self.rows[sample_id] != row:  # as the gpr: an id held with other values is refused
                raise StepError('train', f'duplicate sample id {sample_id!r}', retryable=False)
        else:
            self.targets.append(depth_mm)
            self.datasets[model].append(sample_id)
            self.rows[sample_id] = row
        size = len(self.datasets[model])

        def answer() -> int:  # its own call in the log: when the procedure waited for it
            self._enter('train_answer', model, sample_id)
            return size
        return answer

    def reset_models(self) -> None:
        self._enter('reset_models')
        self.datasets = {1: [], 2: []}

    def make_safe(self) -> None:
        self._enter('make_safe')
        self.clamped, self.camera = False, False

    def names(self) -> list[str]:
        return [call[0] for call in self.calls]


def config(**changes: object) -> ProcedureConfig:
    return dataclasses.replace(ProcedureConfig(initial_dataset_size=3, retry_delay_s=0.0, seed=7), **changes)


def holes(count: int, panel: int = 1) -> list[tuple[int, int]]:
    return [(panel, hole) for hole in range(1, count + 1)]


def run(cell: CellPort, count: int = 6, **changes: object) -> tuple[Procedure, list[Status], list[HoleResult]]:
    statuses: list[Status] = []
    records: list[HoleResult] = []
    procedure = Procedure(config(**changes), cell, on_status=statuses.append, on_hole=records.append)
    procedure.run('c1', holes(count))
    return procedure, statuses, records


def test_the_initial_phase_inspects_and_adds_every_cut_then_fits_once_at_the_initial_size() -> None:
    cell = FakeCell()
    procedure, _, records = run(cell, count=5)
    assert procedure.outcome == 'done'
    trains = [call for call in cell.calls if call[0] == 'train' and call[1] == 1]
    assert [call[3] for call in trains[:3]] == [False, False, True]  # defer the fit until 3 rows
    for record in records[:3]:
        assert all(cut.inspected and not cut.predicted and cut.added_to_dataset for cut in record.cuts)
    # After the initial phase: predictions (std 0.01 < theta), no inspection, nothing added.
    for record in records[3:]:
        assert all(cut.predicted and not cut.inspected and not cut.added_to_dataset for cut in record.cuts)
    assert cell.predictions == {1: 2, 2: 2}
    assert procedure.inspections == {1: 3, 2: 3} and procedure.dataset_size == {1: 3, 2: 3}
    # The models learn the depth beyond the commanded target (Y - T) and predict T + that.
    learnt = [cut.measured_depth_mm - cut.target_mm for record in records[:3] for cut in record.cuts]
    assert cell.targets == pytest.approx(learnt)
    predicted = records[3].cuts[0]
    # Hole 4 reached its target + 0.15 mm bias + 0.004 mm; the fake model is 0.01 mm off.
    assert predicted.predicted_depth_mm == pytest.approx(predicted.target_mm + 0.154 + 0.01)


def test_the_threshold_decides_both_ways_and_an_inspected_cut_refits_before_the_next_prediction() -> None:
    # Model 1 is unsure on its 1st and 3rd prediction; model 2 only on its 2nd.
    unsure = {(1, 0), (1, 2), (2, 1)}
    cell = FakeCell(std=lambda model, index: 0.08 if (model, index) in unsure else 0.05)
    procedure, _, records = run(cell, count=7, protocol='production')
    predicted = records[3:]
    assert [r.cuts[0].inspected for r in predicted] == [True, False, True, False]
    assert [r.cuts[1].inspected for r in predicted] == [False, True, False, False]
    assert all(r.cuts[0].predicted_std_f_mm > 0.06 for r in predicted if r.cuts[0].inspected)
    assert predicted[0].cuts[0].added_to_dataset and not predicted[1].cuts[0].added_to_dataset
    # Not inspected: the error is the prediction's, marked estimated.
    estimated = predicted[1].cuts[0]
    assert estimated.error_estimated and estimated.error_mm == pytest.approx(estimated.predicted_depth_mm - D1)
    assert math.isnan(estimated.measured_depth_mm)
    # Every Train of model 1 after the initial phase refits (fit=True) and is answered before its
    # next Predict.
    sequence = [call for call in cell.calls if call[0] in ('train', 'train_answer', 'predict') and call[1] == 1]
    after_initial = sequence[6:]
    for index, call in enumerate(after_initial):
        if call[0] == 'train':
            assert call[3] is True and [c[0] for c in after_initial[index + 1:index + 3]] == ['train_answer', 'predict']
    assert procedure.inspections == {1: 5, 2: 4}


def test_the_cell_moves_on_while_a_model_fits_and_the_model_answers_only_from_every_label() -> None:
    unsure = {(1, 0), (2, 1)}
    cell = FakeCell(std=lambda model, index: 0.08 if (model, index) in unsure else 0.05)
    procedure, _, records = run(cell, count=7, protocol='production')
    assert procedure.outcome == 'done'
    names = cell.names()
    trains = [i for i, name in enumerate(names) if name == 'train']
    assert len(trains) == 3 + 3 + 2 and names.count('train_answer') == len(trains)
    for index in trains:  # the next cut or hole begins before the Train's answer is awaited
        assert names[index + 1] in ('clamp', 'move_to_hole'), names[index:index + 3]
    for model in (1, 2):
        sent, answered = 0, 0
        for call in cell.calls:
            if call[0] == 'train' and call[1] == model:
                assert sent == answered, 'a Train sent before the previous one of its model was answered'
                sent += 1
            elif call[0] == 'train_answer' and call[1] == model:
                answered += 1
            elif call[0] == 'predict' and call[1] == model:
                assert sent == answered, f'model {model} predicted before its Train was answered'
    assert procedure.dataset_size == {1: 4, 2: 4}
    assert [cut.dataset_size for cut in records[4].cuts] == [4, 3]
    # Both models' last Trains are answered before the campaign is done.
    initial_only = FakeCell()
    run(initial_only, count=3)
    assert initial_only.calls[-3:] == [('train', 2, 'c1_p01_h03_c2', True), ('train_answer', 1, 'c1_p01_h03_c1'),
                                       ('train_answer', 2, 'c1_p01_h03_c2')]


def test_a_train_answer_lost_is_sent_again_and_one_refused_faults_the_campaign() -> None:
    cell = FakeCell()
    cell.failures['train_answer'] = [StepError('train', 'the server of gpr/train died during the call',
                                               retryable=True)]
    procedure, _, records = run(cell, count=4)
    assert procedure.outcome == 'done' and len(records) == 4
    assert cell.names().count('train') == 3 + 3 + 1 and cell.datasets[1] == [f'c1_p01_h{h:02d}_c1' for h in (1, 2, 3)]
    assert procedure.dataset_size == {1: 3, 2: 3}

    refused = FakeCell()
    refused.failures['train_answer'] = [StepError('train', 'the rows were added but the fit failed',
                                                  retryable=False)]
    procedure, _, records = run(refused, count=4)
    assert procedure.outcome == 'fault' and 'train model 1: ' in procedure.fault_reason
    assert 'the fit failed' in procedure.fault_reason and refused.names()[-1] == 'make_safe'


def test_the_second_target_corrects_the_first_error_with_the_same_perturbation() -> None:
    cell = FakeCell(bias_mm=0.15)
    _, _, records = run(cell, count=5)
    cuts = [call for call in cell.calls if call[0] == 'cut']
    for record in records:
        p = perturbation_mm(7, record.panel, record.hole, 0.25)
        assert record.perturbation_mm == p
        first, second = record.cuts[:2]
        assert first.target_mm == pytest.approx(D1 + p)
        assert second.target_mm == pytest.approx(D2 - first.error_mm + p)
    # Sent to the drive as decided, first cut before second.
    assert [c[3] for c in cuts[:2]] == [records[0].cuts[0].target_mm, records[0].cuts[1].target_mm]
    # Measured holes end at D2 + (the bias difference between cuts, here 0): in tolerance.
    assert all(r.verdict == Verdict.IN_TOLERANCE for r in records[:3])
    assert all(abs(r.final_error_mm) < 0.02 for r in records[:3])
    # Perturbations stay within 2 sigma_p (redrawn beyond), unless told otherwise.
    draws = [perturbation_mm(0, panel, hole, 0.25) for panel in range(1, 8) for hole in range(1, 45)]
    assert max(abs(p) for p in draws) <= 0.5 and 0.2 < float(np.std(draws)) < 0.25
    assert perturbation_mm(0, 3, 16, 0.25, limit_sigma=0.0) > 0.9  # the 3.6-sigma P that a campaign met
    # Perturbations differ between holes and are repeatable.
    assert len({r.perturbation_mm for r in records}) == 5
    assert perturbation_mm(7, 1, 2, 0.25) == perturbation_mm(7, 1, 2, 0.25) != perturbation_mm(8, 1, 2, 0.25)


def shallow_second_cut(cell: FakeCell) -> None:
    """Second cuts come out 0.3 mm short (their measurement says so)."""
    def measure(capture: str, depth: float) -> Measurement:
        return Measurement(True, depth - 0.3 if '_c2' in capture else depth)
    cell.measure = measure


def test_a_shallow_hole_gets_a_third_cut_corrected_by_e2() -> None:
    cell = FakeCell()
    shallow_second_cut(cell)
    _, _, records = run(cell, count=1)
    record = records[0]
    assert record.third_cut and len(record.cuts) == 3
    second, third = record.cuts[1], record.cuts[2]
    assert second.error_mm == pytest.approx(-0.3, abs=0.02)
    assert third.target_mm == pytest.approx(second.target_mm - second.error_mm)
    assert third.inspected and not third.predicted and not third.added_to_dataset
    assert record.final_error_mm == third.error_mm and not record.final_error_estimated
    assert [c[0] for c in cell.calls if c[0] == 'train'] == ['train', 'train']  # cut 3 has no model


def test_without_third_cuts_a_shallow_hole_is_out_of_tolerance_and_a_deep_one_never_gets_one() -> None:
    cell = FakeCell()
    shallow_second_cut(cell)
    _, _, records = run(cell, count=1, third_cut=False)
    assert records[0].verdict == Verdict.OUT_OF_TOLERANCE_SHALLOW and not records[0].third_cut

    deep = FakeCell()
    deep.measure = lambda capture, depth: Measurement(True, depth + 0.3 if '_c2' in capture else depth)
    _, _, records = run(deep, count=1)
    assert records[0].verdict == Verdict.OUT_OF_TOLERANCE_DEEP and not records[0].third_cut
    assert len([c for c in deep.calls if c[0] == 'cut']) == 2


def test_a_retryable_failure_is_retried_and_the_campaign_goes_on() -> None:
    cell = FakeCell()
    cell.failures['move_to_hole'] = [StepError('move', 'server not available')]
    cell.failures['predict'] = [StepError('predict', 'timed out after 10 s')]
    procedure, _, records = run(cell, count=4)
    assert procedure.outcome == 'done' and len(records) == 4
    assert cell.names().count('move_to_hole') == 5


@pytest.mark.parametrize(('method', 'error', 'named'), [
    ('move_to_hole', StepError('move', 'timed out after 60 s'), 'move to panel 1 hole 1 after 5 attempts'),
    ('clamp', StepError('clamp', 'FORCE_NOT_REACHED', retryable=False), 'clamp the panel: clamp: FORCE_NOT_REACHED'),
    ('cut', StepError('cut', 'TARGET_OUT_OF_LIMITS', retryable=False), 'cut 1: cut: TARGET_OUT_OF_LIMITS'),
    ('pivot', StepError('pivot', 'no answer', retryable=True), 'pivot to the camera after 5 attempts'),
    ('train', StepError('train', 'duplicate sample id', retryable=False), 'train model 1'),
    ('inspect', StepError('inspect', 'action timed out'), 'inspect after 5 attempts'),
    ('reset_models', StepError('reset', 'gpr not available'), 'reset the models after 5 attempts'),
])
def test_a_failure_that_persists_faults_the_campaign_naming_it_and_leaves_the_cell_safe(
        method: str, error: StepError, named: str) -> None:
    cell = FakeCell()
    cell.failures[method] = [error] * 5
    procedure, statuses, records = run(cell, count=2)
    assert procedure.outcome == 'fault'
    assert named in procedure.fault_reason
    assert statuses[-1].state == State.FAULT and named in statuses[-1].fault_reason
    assert cell.names()[-1] == 'make_safe' and not cell.clamped
    if method != 'reset_models':
        assert records[-1].verdict == Verdict.FAULT and named in records[-1].verdict_detail


def test_a_bug_faults_the_campaign_naming_it_and_leaves_the_cell_safe() -> None:
    cell = FakeCell()
    cell.failures['pivot'] = [ZeroDivisionError('float division by zero')]
    procedure, statuses, records = run(cell, count=2)
    assert procedure.outcome == 'fault'
    assert statuses[-1].state == State.FAULT
    assert statuses[-1].fault_reason == 'internal error: ZeroDivisionError: float division by zero'
    assert cell.names()[-1] == 'make_safe' and not cell.clamped
    # The hole in progress is not recorded as faulted: a resumed campaign would go on with it.
    assert all(r.verdict != Verdict.FAULT for r in records) and len(records) < 2


def test_the_predict_failure_after_the_initial_phase_faults() -> None:
    cell = FakeCell()
    cell.failures['predict'] = [StepError('predict', 'timed out after 10 s')] * 5
    procedure, _, records = run(cell, count=5)
    assert procedure.outcome == 'fault' and 'predict with model 1 after 5 attempts' in procedure.fault_reason
    assert len(records) == 4 and records[-1].verdict == Verdict.FAULT


def test_features_that_do_not_come_make_the_cut_inspected_and_not_learnt() -> None:
    cell = FakeCell()
    cell.failures['features'] = [StepError('features', 'none within 10 s')] * 10
    procedure, _, records = run(cell, count=5)
    assert procedure.outcome == 'done'
    cuts = [cut for record in records for cut in record.cuts]
    assert all(cut.inspected and not cut.features_valid and not cut.added_to_dataset for cut in cuts[:10])
    assert procedure.dataset_size[1] == 0 or procedure.dataset_size[1] < 5


def test_an_invalid_inspection_is_retried_once_then_the_hole_goes_to_manual_inspection() -> None:
    cell = FakeCell()
    attempts: list[str] = []

    def measure(capture: str, depth: float) -> Measurement:
        attempts.append(capture)
        if capture.startswith('c1_p01_h01_c1'):
            return Measurement(False, reason='blurred')
        if capture == 'c1_p01_h02_c1':
            return Measurement(False, reason='no hole')  # the retry succeeds
        return Measurement(True, depth)

    cell.measure = measure
    procedure, _, records = run(cell, count=3)
    assert procedure.outcome == 'done'
    assert attempts[:3] == ['c1_p01_h01_c1', 'c1_p01_h01_c1_r1', 'c1_p01_h02_c1']
    first = records[0]
    assert first.verdict == Verdict.MANUAL_INSPECTION and 'blurred' in first.verdict_detail
    assert len(first.cuts) == 1 and not first.cuts[0].inspection_valid  # no second cut, nothing guessed
    assert records[1].verdict == Verdict.IN_TOLERANCE and records[1].cuts[0].inspected


def test_a_target_out_of_range_is_never_sent() -> None:
    cell = FakeCell()
    cell.measure = lambda capture, depth: Measurement(True, 0.3 if capture.endswith('_c1') else depth)
    _, _, records = run(cell, count=1, max_target_mm=3.5)  # E1 = -1.7 mm asks for T2 = 4.44 + P
    assert records[0].verdict == Verdict.MANUAL_INSPECTION and 'outside' in records[0].verdict_detail
    assert len([c for c in cell.calls if c[0] == 'cut']) == 1


def test_closed_loop_scoring_measurements_never_enter_decisions_or_datasets() -> None:
    unsure = {(1, 1), (2, 2)}

    def campaign(protocol: str) -> tuple[FakeCell, list[HoleResult]]:
        cell = FakeCell(std=lambda model, index: 0.08 if (model, index) in unsure else 0.02)
        # An evaluation capture that returned nonsense would show up in any decision that used it.
        cell.measure = lambda capture, depth: Measurement(True, 99.0 if capture.endswith('_eval') else depth)
        _, _, records = run(cell, count=7, protocol=protocol)
        return cell, records

    with_evaluation, records = campaign('closed-loop')
    without, plain = campaign('production')
    assert [c for c in with_evaluation.calls if c[0] in ('cut', 'train')] == \
        [c for c in without.calls if c[0] in ('cut', 'train')]
    predicted = [cut for record in records[3:] for cut in record.cuts]
    assert all(cut.evaluated for cut in predicted)
    assert all(cut.evaluation_depth_mm == 99.0 for cut in predicted if not cut.inspected)
    assert all(math.isnan(cut.measured_depth_mm) for cut in predicted if not cut.inspected)
    assert not any(cut.evaluated for record in plain[3:] for cut in record.cuts if not cut.inspected)


def test_the_paper_protocol_corrects_with_the_measured_error_and_learns_only_what_it_asked_for() -> None:
    unsure = {(1, 1), (2, 2)}

    def campaign(protocol: str) -> tuple[FakeCell, list[HoleResult]]:
        cell = FakeCell(std=lambda model, index: 0.08 if (model, index) in unsure else 0.02)
        cell.measure = lambda capture, depth: Measurement(True, depth + (0.03 if capture.endswith('_eval') else 0.0))
        _, _, records = run(cell, count=7, protocol=protocol)
        return cell, records

    paper_cell, paper = campaign('paper')
    production_cell, _ = campaign('production')
    # The same labels asked for and learnt: the scoring measurements enter no dataset.
    assert [c[2] for c in paper_cell.calls if c[0] == 'train'] == \
        [c[2] for c in production_cell.calls if c[0] == 'train']
    for record in paper[3:]:
        first, second = record.cuts[0], record.cuts[1]
        assert first.evaluated and not first.error_estimated
        measured = first.measured_depth_mm if first.inspected else first.evaluation_depth_mm
        assert first.error_mm == pytest.approx(measured - D1)
        # T2 = D2 - E1 + P with the measured E1, whatever the model decided.
        assert second.target_mm == pytest.approx(D2 - (measured - D1) + record.perturbation_mm)
        if not first.inspected:
            assert first.predicted and not first.added_to_dataset
            assert first.evaluation_depth_mm != pytest.approx(first.predicted_depth_mm)


def test_pause_holds_at_the_next_state_boundary_and_resume_goes_on() -> None:
    cell = FakeCell()
    control = Control()
    statuses: list[Status] = []
    procedure = Procedure(config(), cell, control=control, on_status=statuses.append)
    paused_at: list[int] = []

    def on_call(name: str) -> None:
        if name == 'cut' and not paused_at:
            control.request_pause()
            paused_at.append(len(cell.calls))

    cell.on_call = on_call
    worker = threading.Thread(target=procedure.run, args=('c1', holes(2)))
    worker.start()
    deadline = time.monotonic() + 5.0
    while not (statuses and statuses[-1].state == State.PAUSED) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert statuses[-1].state == State.PAUSED
    calls = len(cell.calls)
    time.sleep(0.2)
    assert len(cell.calls) == calls == paused_at[0]  # the cut ran to its end; nothing after it
    control.request_resume()
    worker.join(5.0)
    assert procedure.outcome == 'done'
    assert statuses[statuses.index(next(s for s in statuses if s.state == State.PAUSED)) + 1].state == State.CUT


def test_abort_while_paused_leaves_the_cell_safe_and_records_the_hole_aborted() -> None:
    cell = FakeCell()
    control = Control()
    records: list[HoleResult] = []
    statuses: list[Status] = []
    procedure = Procedure(config(), cell, control=control, on_hole=records.append, on_status=statuses.append)
    cell.on_call = lambda name: control.request_pause() if name == 'cut' else None
    worker = threading.Thread(target=procedure.run, args=('c1', holes(2)))
    worker.start()
    deadline = time.monotonic() + 5.0
    while not (statuses and statuses[-1].state == State.PAUSED) and time.monotonic() < deadline:
        time.sleep(0.01)
    control.request_abort()
    worker.join(5.0)
    assert procedure.outcome == 'aborted' and statuses[-1].state == State.ABORTED
    assert cell.names()[-1] == 'make_safe' and not cell.clamped
    assert records[-1].verdict == Verdict.ABORTED


def test_abort_inside_a_running_call_stops_at_once() -> None:
    cell = FakeCell()
    cell.failures['cut'] = [AbortRequestedError('abort requested during the cut')]
    procedure, _statuses, records = run(cell, count=2)
    assert procedure.outcome == 'aborted'
    assert cell.names()[-1] == 'make_safe'
    assert records == [] or records[-1].verdict == Verdict.ABORTED


def crash_at(cell: FakeCell, name: str, occurrence: int) -> None:
    seen = {'count': 0}

    def on_call(called: str) -> None:
        if called == name:
            seen['count'] += 1
            if seen['count'] == occurrence:
                raise CrashError(name)

    cell.on_call = on_call


class CutThenCrash(FakeCell):
    """The orchestrator dies while ``crash_in`` cuts: the tool went in, nobody heard the result."""

    crash_in = 'c1_p01_h02_c1'

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        super().cut(record_id, panel, hole, cut, target_mm)
        if record_id == self.crash_in:
            self.crash_in = ''
            raise CrashError('cut')


def test_a_restart_during_a_cut_never_cuts_that_hole_again(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = CutThenCrash()
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(4))
    resumed_records: list[HoleResult] = []
    procedure = Procedure(config(), cell, journal=journal, on_hole=resumed_records.append)
    assert procedure.run('c1', holes(4), resume=True) == 'done'
    cuts = [c[1] for c in cell.calls if c[0] == 'cut']
    assert len(cuts) == len(set(cuts))  # no cut of any hole twice
    assert [r.hole for r in procedure.results] == [1, 2, 3, 4]
    # Its depth is unknown to the cell: measured, not learnt, and the hole goes on from there.
    interrupted = procedure.results[1].cuts[0]
    assert interrupted.inspected and not interrupted.features_valid and not interrupted.added_to_dataset
    assert procedure.results[1].verdict == Verdict.IN_TOLERANCE and 'c1_p01_h02_c2' in cuts
    assert [r.hole for r in resumed_records] == [1, 2, 3, 4]  # hole 1 from the journal, handed out again
    assert resumed_records[0] == procedure.results[0]


def test_a_resume_hands_out_again_only_what_a_late_reader_of_the_records_would_get(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(procedure_module, 'HANDED_OUT_AGAIN', 2)  # the records topic's depth, made small
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = CutThenCrash()
    cell.crash_in = 'c1_p01_h04_c1'
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(5))
    resumed_records: list[HoleResult] = []
    procedure = Procedure(config(), cell, journal=journal, on_hole=resumed_records.append)
    assert procedure.run('c1', holes(5), resume=True) == 'done'
    assert [r.hole for r in resumed_records] == [2, 3, 4, 5]  # holes 1-3 finished; hole 1 reached a reader


def test_a_hole_journaled_by_an_orchestrator_that_died_before_it_published_it_is_published(
        tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')

    def die_on_the_second(result: HoleResult) -> None:
        if result.hole == 2:
            raise CrashError('publish')

    with pytest.raises(CrashError):
        Procedure(config(), FakeCell(), journal=journal, on_hole=die_on_the_second).run('c1', holes(3))
    records: list[HoleResult] = []
    assert Procedure(config(), FakeCell(), journal=journal, on_hole=records.append).run(
        'c1', holes(3), resume=True) == 'done'
    assert [r.hole for r in records] == [1, 2, 3]


class DriveDiesInCut(FakeCell):
    """The feed drive dies during one cut: the port says so with CutLostError."""

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        super().cut(record_id, panel, hole, cut, target_mm)
        if record_id == 'c1_p01_h02_c1':
            self.depth[panel, hole] -= 0.3  # the tool stopped short
            self.lost_depth = self.depth[panel, hole]
            raise CutLostError('the server of spindle_drive/countersink died during the call')


def test_a_cut_the_drive_died_in_is_measured_not_learnt_nor_repeated() -> None:
    cell = DriveDiesInCut()
    procedure = Procedure(config(), cell)
    assert procedure.run('c1', holes(3)) == 'done'
    cuts = [c[1] for c in cell.calls if c[0] == 'cut']
    assert len(cuts) == len(set(cuts)) and cuts.count('c1_p01_h02_c1') == 1
    lost = procedure.results[1].cuts[0]
    assert lost.inspected and not lost.features_valid and not lost.added_to_dataset
    assert lost.error_mm == pytest.approx(cell.lost_depth - D1)  # the camera's reading of where it stopped
    assert 'c1_p01_h02_c1' not in cell.datasets[1] and procedure.results[1].verdict == Verdict.IN_TOLERANCE


def test_a_row_journaled_but_never_sent_to_the_gpr_is_sent_on_resume(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = FakeCell()
    crash_at(cell, 'train', 2)  # the decision on hole 1's cut 2 journaled, its Train not sent
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(3))
    assert cell.datasets[2] == []
    cell.on_call = lambda name: None
    procedure = Procedure(config(), cell, journal=journal)
    assert procedure.run('c1', holes(3), resume=True) == 'done'
    for model in (1, 2):  # every row the records count as added, the model holds
        added = [c.record_id for r in procedure.results for c in r.cuts if c.cut == model and c.added_to_dataset]
        assert cell.datasets[model] == added and procedure.dataset_size[model] == len(added) == 3
    # A row the gpr holds already (model 1's) went again and changed nothing.
    assert [c[2] for c in cell.calls if c[0] == 'train' and c[1] == 1].count('c1_p01_h01_c1') == 2
    # The journal names a model's features once (the resumed orchestrator's first row included).
    rows = [e['train'] for e in journal.read() if 'train' in e]
    assert len(rows) == 6 and [r['model'] for r in rows if 'names' in r] == [1, 2]


def test_a_restart_after_the_first_cut_goes_on_with_the_second(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = FakeCell()
    crash_at(cell, 'clamp', 7)  # hole 2's second clamp: after cut 1 was decided
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(3))
    cell.on_call = lambda name: None
    procedure = Procedure(config(), cell, journal=journal)
    procedure.run('c1', holes(3), resume=True)
    cuts = [c[1] for c in cell.calls if c[0] == 'cut']
    assert len(cuts) == len(set(cuts)) == 6
    second = procedure.results[1]
    assert second.verdict == Verdict.IN_TOLERANCE and [c.cut for c in second.cuts] == [1, 2]
    assert second.cuts[1].target_mm == pytest.approx(D2 - second.cuts[0].error_mm + second.perturbation_mm)
    assert procedure.dataset_size == {1: 3, 2: 3}


def test_a_restart_between_a_cut_and_its_decision_inspects_without_learning(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = FakeCell()
    crash_at(cell, 'features', 2)  # hole 1, cut 2 is done; its features are lost with the process
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(2))
    cell.on_call = lambda name: None
    procedure = Procedure(config(), cell, journal=journal)
    procedure.run('c1', holes(2), resume=True)
    first = procedure.results[0]
    assert first.cuts[1].inspected and not first.cuts[1].features_valid and not first.cuts[1].added_to_dataset
    assert len([c for c in cell.calls if c[0] == 'cut' and c[1] == 'c1_p01_h01_c2']) == 1


def test_resume_refuses_a_journal_of_another_campaign(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    Procedure(config(), FakeCell(), journal=journal).run('c1', holes(1))
    procedure = Procedure(config(), FakeCell(), journal=journal)
    assert procedure.run('other', holes(1), resume=True) == 'fault'
    assert "holds campaign 'c1'" in procedure.fault_reason


def test_resume_faults_on_a_malformed_entry_naming_it(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    Procedure(config(), FakeCell(), journal=journal).run('c1', holes(1))
    journal.append({'event': 'cut_start', 'panel': 1})  # no hole, no cut: written by hand, or by another tool
    procedure = Procedure(config(), FakeCell(), journal=journal)
    assert procedure.run('c1', holes(2), resume=True) == 'fault'
    line = len(journal.read())
    assert procedure.fault_reason == f"resume: journal entry {line} ('cut_start') is malformed: KeyError: 'hole'"


def test_a_hole_result_survives_the_journal_with_its_nans() -> None:
    cell = FakeCell()
    _, _, records = run(cell, count=4)
    for record in records:
        again = HoleResult.from_dict(record.to_dict())
        assert again.verdict == record.verdict and len(again.cuts) == len(record.cuts)
        for a, b in zip(again.cuts, record.cuts, strict=True):
            assert (math.isnan(a.measured_depth_mm) and math.isnan(b.measured_depth_mm)) or \
                a.measured_depth_mm == b.measured_depth_mm


def test_bad_parameters_are_named() -> None:
    for changes, named in (({'d1_mm': 3.0}, 'd1_mm'), ({'delta_mm': 0.0}, 'delta_mm'),
                           ({'initial_dataset_size': 1}, 'initial_dataset_size'), ({'theta1_mm': -1.0}, 'theta1_mm')):
        with pytest.raises(ValueError, match=named):
            Procedure(config(**changes), FakeCell())


def test_the_states_are_cell_msgs_values() -> None:
    from cell_msgs.msg import CellState, HoleRecord  # noqa: PLC0415 (a message package, no rclpy)
    for state in State:
        assert getattr(CellState, state.name) == state.value
    for verdict in Verdict:
        assert getattr(HoleRecord, f'VERDICT_{verdict.name}') == verdict.value


def test_the_verdicts_are_the_hole_records_constants() -> None:
    for verdict in Verdict:
        assert getattr(HoleRecord, f'VERDICT_{verdict.name}') == verdict.value
    assert Verdict.OUT_OF_TOLERANCE_DEEP.label == 'out_of_tolerance_deep'


class DriveDiesInCuts2And3(FakeCell):
    """The feed drive dies in cut 2 and again in cut 3 of one hole, each time before the tool cut."""

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        before = self.depth.get((panel, hole), 0.0)
        super().cut(record_id, panel, hole, cut, target_mm)
        if record_id in ('c1_p01_h02_c2', 'c1_p01_h02_c3'):
            self.depth[panel, hole] = before
            raise CutLostError('the server of spindle_drive/countersink died during the call')


def test_a_hole_left_shallow_by_a_lost_last_cut_goes_to_manual_inspection() -> None:
    cell = DriveDiesInCuts2And3()
    procedure = Procedure(config(), cell)
    assert procedure.run('c1', holes(3)) == 'done'
    hole = procedure.results[1]
    assert [c.cut for c in hole.cuts] == [1, 2, 3] and hole.cuts[2].interrupted
    assert hole.verdict == Verdict.MANUAL_INSPECTION and 'shallow after an interrupted cut 3' in hole.verdict_detail
    assert procedure.results[0].verdict == procedure.results[2].verdict == Verdict.IN_TOLERANCE


class DriveDiesInCut2ThenCrash(DriveDiesInCuts2And3):
    """The drive dies in hole 2's cut 2 before the tool cut; the orchestrator dies in the release after."""

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        if record_id == 'c1_p01_h02_c3':  # the third cut goes through this time
            FakeCell.cut(self, record_id, panel, hole, cut, target_mm)
            return
        try:
            super().cut(record_id, panel, hole, cut, target_mm)
        except CutLostError:
            crash_at(self, 'clamp', 1)
            raise


def test_a_cut_the_drive_died_in_stays_interrupted_when_the_orchestrator_restarts(tmp_path: Path) -> None:
    # Seen in CI: resumed, the lost cut 2 counted as a whole cut, and the third cut, corrected by
    # E2 = the unchanged depth - D2, went 0.5 mm deep.
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = DriveDiesInCut2ThenCrash()
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(3))
    cell.on_call = lambda name: None
    procedure = Procedure(config(), cell, journal=journal)
    assert procedure.run('c1', holes(3), resume=True) == 'done'
    hole = procedure.results[1]
    assert [c.cut for c in hole.cuts] == [1, 2, 3] and hole.cuts[1].interrupted
    assert hole.cuts[2].target_mm == pytest.approx(hole.cuts[1].target_mm)  # finished to its own target
    assert hole.verdict == Verdict.IN_TOLERANCE, hole.verdict_detail
    cuts = [c[1] for c in cell.calls if c[0] == 'cut']
    assert len(cuts) == len(set(cuts))


class DrivePastItsRespawn(DriveDiesInCut):
    """The drive dies in a cut; the foot refuses the release while no drive reports (a respawn)."""

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        try:
            super().cut(record_id, panel, hole, cut, target_mm)
        except CutLostError:
            self.failures['clamp'] = [StepError('release', 'CUT_RUNNING: a cut is running') for _ in range(8)]
            raise


def test_after_a_lost_cut_the_release_waits_longer_for_the_drive_to_come_back() -> None:
    cell = DrivePastItsRespawn()
    procedure = Procedure(config(), cell)
    assert procedure.run('c1', holes(3)) == 'done', procedure.fault_reason
    assert not cell.failures['clamp']  # all 8 refusals were waited out (4 retries would have faulted)
    assert procedure.results[1].cuts[0].interrupted
    cell = DrivePastItsRespawn()
    procedure = Procedure(config(retries_after_a_lost_cut=4), cell)
    assert procedure.run('c1', holes(3)) == 'fault' and 'release the panel after 5 attempts' in procedure.fault_reason


@pytest.mark.parametrize('dies_in', ['prepare', 'reset_models'])
def test_an_orchestrator_that_dies_before_the_first_cut_resumes_from_the_top(tmp_path: Path, dies_in: str) -> None:
    # Seen in CI: killed while it still reached the servers, it had journaled no campaign to resume.
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = FakeCell()
    crash_at(cell, dies_in, 1)
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(3))
    cell.on_call = lambda name: None
    cell.calls.clear()
    procedure = Procedure(config(), cell, journal=journal)
    assert procedure.run('c1', holes(3), resume=True) == 'done'
    assert [c[0] for c in cell.calls[:2]] == ['prepare', 'reset_models']  # the reset it had not journaled
    assert [r.hole for r in procedure.results] == [1, 2, 3]


def test_a_resumed_campaign_keeps_the_models_it_has_trained(tmp_path: Path) -> None:
    journal = Journal(tmp_path / 'journal.jsonl')
    cell = FakeCell()
    crash_at(cell, 'clamp', 7)
    with pytest.raises(CrashError):
        Procedure(config(), cell, journal=journal).run('c1', holes(3))
    cell.on_call = lambda name: None
    cell.calls.clear()
    assert Procedure(config(), cell, journal=journal).run('c1', holes(3), resume=True) == 'done'
    assert 'reset_models' not in [c[0] for c in cell.calls]


def test_an_invalid_scoring_inspection_is_repeated_once_as_a_learning_one_is() -> None:
    cell = FakeCell()
    first_image = {'bad': True}
    measure = cell.measure

    def once_bad(capture: str, depth: float) -> Measurement:
        if '_eval' in capture and first_image.pop('bad', False):  # the first scoring capture of all
            return Measurement(False, reason='BLURRED')
        return measure(capture, depth)

    cell.measure = once_bad
    procedure, _, records = run(cell, count=5)
    assert procedure.outcome == 'done' and not first_image
    scored = [c for r in records for c in r.cuts if c.predicted and not c.inspected]
    assert scored and all(c.evaluated for c in scored)
