"""Redecide: the two-step procedure run offline on a recorded campaign whose every cut was measured.

A bag of protocol paper (``cell run``'s default) or closed-loop holds, for every cut of every hole,
the features (``feature_extractor/features``), the camera's measurement (``orchestrator/hole_records``: the
inspection the algorithm requested, or the evaluation measurement) and, from the simulator, the
depth really reached (``sim/hole_truth``, used only to judge). :class:`ReplayPort` serves those
to the *real* procedure (:class:`orchestrator.procedure.Procedure`) in place of the cell, and an
in-process :class:`gpr_service.model.GprModel` per model stands in for the gpr service. So the
same state machine decides again, hole by hole, under other parameters:

- theta per model, the initial dataset size, the GPR's minimum feature subset;
- the policy: ``active`` (inspect when the decision's std > theta, the paper's) or ``random``: the same
  number of inspections per model after the initial phase as the active policy at the same
  parameters, at holes drawn uniformly (seeded) from those where that model predicted.

What changes with a decision, and how (the only modelling in here):

- P and cut 1 are the recorded ones (cut 1's target never depends on a decision);
- cut 2's target T2' = D2 - E1' + P follows the new E1'; the depth it reaches moves with it:
  Y2' = Y2 + (T2' - T2), and so does its measurement. The features of cut 2 are the recorded
  ones (a target a few tenths of a millimetre away changes them little; what the models learn,
  Y - T, is unchanged by the shift);
- a third cut (E2 < -delta) reaches T3' plus cut 2's recorded error Y2 - T2 when the run made
  none, else its recorded depth moved with its target.

Judging uses the truth when the bag has it (else the evaluation measurements): prediction error
M = Y' - Y-hat (the report's convention), and final depth = the last cut's Y'.

At the recorded parameters (read from the records: thresholds, initial size, D1, D2, delta) the
replay makes the run's own decisions: the GPR is deterministic on one thread, fed the same rows
in the same order. ``replay_check`` compares them.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import dataclasses
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cell_bag.bag import BagError, BagReader
from cell_bringup.run_records import latest_per_hole
from cell_common.errors import CellError
from orchestrator.errors import StepError
from orchestrator.procedure import (
    MODEL_TARGETS,
    PAPER,
    CutRecord,
    Features,
    HoleResult,
    Measurement,
    Prediction,
    Procedure,
    ProcedureConfig,
)

POLICIES = ('active', 'random')
# The paper's operating point (section 4.2).
PAPER_THETA_MM, PAPER_INITIAL = PAPER.theta1_mm, PAPER.initial_dataset_size
# The sweep: thetas for both models together, then initial sizes and feature subsets at the paper's theta.
SWEEP_THETAS_MM = (0.045, 0.05, 0.055, 0.06, 0.07, 0.08)  # around the models' noise (std_y never falls below it)
SWEEP_INITIAL_SIZES = (20, 80)
SWEEP_FEATURE_SUBSETS = (10, 40)
_RECORD_ID = re.compile(r'^(?P<base>.*_p(?P<panel>\d+)_h(?P<hole>\d+)_c(?P<cut>\d+))(?:_eval|_r\d+)*$')


class RedecideError(CellError):
    """A bag that cannot be replayed, or a setting that makes no sense."""


# -- what the bag holds


@dataclasses.dataclass(frozen=True)
class RecordedCut:
    target_mm: float
    measured_mm: float  # the camera: the requested inspection, else the evaluation measurement (NaN: none)
    truth_mm: float  # the simulator's depth (NaN: not in the bag)
    features: Features | None
    record: Any  # cell_msgs/CutOutcome

    @property
    def reached_mm(self) -> float:
        """The depth the judging uses: truth, else the measurement."""
        return self.truth_mm if math.isfinite(self.truth_mm) else self.measured_mm


@dataclasses.dataclass(frozen=True)
class RecordedHole:
    panel: int
    hole: int
    perturbation_mm: float
    cuts: dict[int, RecordedCut]
    record: Any  # cell_msgs/HoleRecord


@dataclasses.dataclass
class RecordedCampaign:
    campaign_id: str
    holes: list[RecordedHole]
    config: ProcedureConfig  # the recorded parameters
    has_truth: bool

    def __post_init__(self) -> None:
        self._index = {(h.panel, h.hole): h for h in self.holes}

    def hole(self, panel: int, hole: int) -> RecordedHole:
        return self._index[panel, hole]


def _suffix_topic(topics: Iterable[str], suffix: str) -> str | None:
    found = sorted(t for t in topics if t.endswith(suffix))
    return found[0] if found else None


def load_campaign(bag: str | os.PathLike[str], *, holes: int = 0) -> RecordedCampaign:
    """The recorded campaign of a bag whose every cut was measured (its first ``holes`` holes if > 0)."""
    try:
        reader = BagReader(bag)
        wanted = {key: _suffix_topic(reader.topics, suffix) for key, suffix in (
            ('records', '/orchestrator/hole_records'), ('features', '/feature_extractor/features'),
            ('truths', '/sim/hole_truth'))}
        for key, topic in (('records', 'orchestrator/hole_records'), ('features', 'feature_extractor/features')):
            if wanted[key] is None:
                raise RedecideError(f'{bag}: no */{topic} topic: not a campaign bag')
        decoded = reader.decoded(name for name in wanted.values() if name is not None)
    except BagError as error:
        raise RedecideError(str(error)) from error
    found = {key: decoded[name] if name is not None else [] for key, name in wanted.items()}
    records = latest_per_hole(found['records'])
    if not records:
        raise RedecideError(f'{bag}: no hole records')
    if holes > 0:
        records = records[:holes]
    features = {f.record_id: Features(f.record_id, tuple(f.names), tuple(f.values), f.signal_valid,
                                      tuple(f.quality_issues)) for f in found['features']}
    truth = {(t.panel, t.hole, t.cut): float(t.depth_mm) for t in found['truths'] if not t.aborted}
    recorded = []
    for record in records:
        cuts = {}
        for cut in record.cuts:
            measured = (cut.measured_depth_mm if cut.inspected and cut.inspection_valid
                        else cut.evaluation_depth_mm if cut.evaluated else math.nan)
            cuts[cut.cut] = RecordedCut(float(cut.target_mm), float(measured),
                                        truth.get((record.panel, record.hole, cut.cut), math.nan),
                                        features.get(cut.record_id), cut)
        if 1 not in cuts or (2 not in cuts and record.verdict != record.VERDICT_MANUAL_INSPECTION):
            raise RedecideError(f'{bag}: panel {record.panel} hole {record.hole} is not a whole hole (cuts '
                                f'{sorted(cuts)})')
        recorded.append(RecordedHole(int(record.panel), int(record.hole), float(record.perturbation_mm), cuts, record))
    unmeasured = [(h.panel, h.hole, n) for h in recorded for n, c in h.cuts.items() if not c.record.inspected
                  and not c.record.evaluated]
    evaluated = sum(c.record.evaluated and not c.record.inspected for h in recorded for c in h.cuts.values())
    if unmeasured and not evaluated:
        raise RedecideError(f'{bag}: no cut was measured for evaluation: redecide needs a campaign whose '
                            'every cut was measured (cell run with --protocol paper or closed-loop)')
    # The few whose evaluation measurement failed stay unmeasured: inspecting them fails again.
    return RecordedCampaign(records[0].campaign_id, recorded, recorded_config(recorded), bool(truth))


def recorded_config(holes: Sequence[RecordedHole]) -> ProcedureConfig:
    """The procedure parameters a campaign ran with, as its records show them."""
    def first(values: Iterable[float], default: float) -> float:
        return next((v for v in values if math.isfinite(v)), default)

    defaults = ProcedureConfig()
    cut = {n: [h.cuts[n].record for h in holes if n in h.cuts] for n in (1, 2)}
    initial = [min((c.dataset_size for c in cut[n] if c.predicted), default=0) for n in (1, 2)]
    # The protocol shows in the cuts a model did not inspect: measured all the same and the error
    # measured (paper), or the error estimated from the prediction (closed-loop).
    skipped = [c for n in (1, 2) for c in cut[n] if c.predicted and not c.inspected]
    protocol = defaults.protocol
    if any(c.evaluated and not c.error_estimated for c in skipped):
        protocol = 'paper'
    elif skipped:
        protocol = 'closed-loop' if any(c.evaluated for c in skipped) else 'production'
    return dataclasses.replace(
        defaults, protocol=protocol,
        d1_mm=first((c.nominal_mm for c in cut[1]), defaults.d1_mm),
        d2_mm=first((c.nominal_mm for c in cut[2]), defaults.d2_mm),
        delta_mm=first((h.record.tolerance_mm for h in holes), defaults.delta_mm),
        theta1_mm=first((c.threshold_mm for c in cut[1]), defaults.theta1_mm),
        theta2_mm=first((c.threshold_mm for c in cut[2]), defaults.theta2_mm),
        initial_dataset_size=max(initial) or defaults.initial_dataset_size,
        # Offline nothing fails for want of a retry, and nothing waits.
        retry_delay_s=0.0)


# -- the port


class InProcessModels:
    """The half of a CellPort that runs offline: no motions, and GPR models in this process.

    A refused request is a StepError, as the gpr node's error answer is to the orchestrator.
    """

    def __init__(self, gpr_config: Any) -> None:
        self.gpr_config = gpr_config
        self.models: dict[int, Any] = {}
        self.reset_models()

    # The motions change nothing offline.
    def prepare(self) -> None: ...
    def move_to_hole(self, panel: int, hole: int) -> None: ...
    def clamp(self, clamped: bool) -> None: ...
    def pivot(self, camera: bool) -> None: ...
    def make_safe(self) -> None: ...

    def reset_models(self) -> None:
        from gpr_service.model import GprModel  # noqa: PLC0415 (torch: only when a replay runs)
        self.models = {n: GprModel(f'model{n}', self.gpr_config) for n in (1, 2)}

    def predict(self, model: int, features: Features) -> Prediction:
        from gpr_service.model import GprError  # noqa: PLC0415
        try:
            answer = self.models[model].predict(np.array(features.values), list(features.names))
        except GprError as error:
            raise StepError('predict', str(error), retryable=False) from error
        return Prediction(float(answer.mean[0]), float(answer.std_f[0]), float(answer.std_y[0]),
                          int(answer.dataset_size))

    def train(self, model: int, sample_id: str, features: Features, depth_mm: float, fit: bool) -> int:
        from gpr_service.model import GprError  # noqa: PLC0415
        try:
            self.models[model].train([sample_id], np.array(features.values), [depth_mm], list(features.names),
                                     defer_fit=not fit)
        except GprError as error:
            raise StepError('train', str(error), retryable=False) from error
        return int(self.models[model].size)


class ReplayPort(InProcessModels):
    """The cell of a recorded campaign, as a CellPort: recorded cuts, in-process GPR models."""

    def __init__(self, campaign: RecordedCampaign, gpr_config: Any) -> None:
        self.campaign = campaign
        self.targets: dict[tuple[int, int, int], float] = {}
        super().__init__(gpr_config)

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        self.targets[panel, hole, cut] = target_mm

    def _base(self, panel: int, hole: int, cut: int) -> RecordedCut:
        """The recorded cut that cut ``cut`` moves from: itself, or cut 2 for a third cut the run never made."""
        recorded = self.campaign.hole(panel, hole).cuts
        return recorded.get(cut) or recorded[2]

    def shift_mm(self, panel: int, hole: int, cut: int) -> float:
        """How much deeper than recorded cut ``cut`` goes at its new target (see the module)."""
        return self.targets[panel, hole, cut] - self._base(panel, hole, cut).target_mm

    def reached_mm(self, panel: int, hole: int, cut: int) -> float:
        return self._base(panel, hole, cut).reached_mm + self.shift_mm(panel, hole, cut)

    def _place(self, record_id: str) -> tuple[int, int, int]:
        match = _RECORD_ID.match(record_id)
        if match is None:
            raise StepError('replay', f'not a record id: {record_id!r}', retryable=False)
        return int(match['panel']), int(match['hole']), int(match['cut'])

    def features(self, record_id: str) -> Features:
        panel, hole, cut = self._place(record_id)
        recorded = self.campaign.hole(panel, hole).cuts.get(cut)
        if recorded is None or recorded.features is None:
            return Features(record_id, (), (), False, ('no features in the bag',))
        return recorded.features

    def inspect(self, capture_id: str) -> Measurement:
        panel, hole, cut = self._place(capture_id)
        base = self._base(panel, hole, cut)
        if not math.isfinite(base.measured_mm):
            return Measurement(False, reason='the recorded inspection was not valid')
        return Measurement(True, base.measured_mm + self.shift_mm(panel, hole, cut))


# -- a setting and its outcome


@dataclasses.dataclass(frozen=True)
class Setting:
    """What is decided differently; None: as recorded."""

    theta1_mm: float | None = None
    theta2_mm: float | None = None
    initial_dataset_size: int | None = None
    min_feature_subset: int = 20
    model_target: str | None = None
    policy: str = 'active'
    # The random policy's inspections per model after the initial phase (from the active run).
    budget: tuple[int, int] = (0, 0)
    seed: int = 0

    def _merged(self, recorded: ProcedureConfig) -> ProcedureConfig:
        changes: dict[str, Any] = {name: value for name, value in (
            ('theta1_mm', self.theta1_mm), ('theta2_mm', self.theta2_mm),
            ('initial_dataset_size', self.initial_dataset_size), ('model_target', self.model_target))
            if value is not None}
        return dataclasses.replace(recorded, **changes)

    def label(self, recorded: ProcedureConfig) -> str:
        config = self._merged(recorded)
        target = '' if self.model_target is None else f' target {self.model_target}'
        return (f'{self.policy} theta {config.theta1_mm:g}/{config.theta2_mm:g} initial '
                f'{config.initial_dataset_size} fs {self.min_feature_subset}{target}')

    def config(self, recorded: ProcedureConfig) -> ProcedureConfig:
        """The procedure's parameters of this setting, checked."""
        config = self._merged(recorded)
        try:
            config.check()
        except ValueError as error:
            raise RedecideError(str(error)) from error
        if self.policy not in POLICIES:
            raise RedecideError(f'unknown policy {self.policy!r} ({", ".join(POLICIES)})')
        return config


@dataclasses.dataclass
class Outcome:
    """One setting replayed: its decisions and their figures."""

    setting: Setting
    label: str
    theta1_mm: float
    theta2_mm: float
    initial_dataset_size: int
    results: list[HoleResult]
    # Per model: inspections (initial phase included), those after it, predictions, the prediction
    # errors M = Y' - Y-hat of the non-inspected cuts, and the +-2 std_y coverage of all predictions.
    inspections: dict[int, int]
    later_inspections: dict[int, int]
    errors_noninspected: dict[int, list[float]]
    coverage2: dict[int, float]
    final_errors: list[float]
    delta_mm: float
    third_cuts: int
    manual: int
    outcome: str

    def row(self) -> dict[str, Any]:
        """One line of the sweep's table."""
        holes = len(self.results)
        row: dict[str, Any] = {
            'label': self.label, 'policy': self.setting.policy, 'theta1_mm': self.theta1_mm,
            'theta2_mm': self.theta2_mm, 'initial_dataset_size': self.initial_dataset_size,
            'min_feature_subset': self.setting.min_feature_subset, 'model_target': self.setting.model_target or '',
            'holes': holes}
        for n in (1, 2):
            errors = np.asarray(self.errors_noninspected[n])
            row[f'inspections_model{n}'] = self.inspections[n]
            row[f'reduction_pct_model{n}'] = round(100.0 * (1 - self.inspections[n] / holes), 2) if holes else None
            row[f'noninspected_model{n}'] = int(errors.size)
            row[f'error_min_mm_model{n}'] = round(float(errors.min()), 4) if errors.size else None
            row[f'error_max_mm_model{n}'] = round(float(errors.max()), 4) if errors.size else None
            row[f'max_abs_error_noninspected_mm_model{n}'] = (round(float(np.abs(errors).max()), 4)
                                                              if errors.size else None)
            row[f'coverage2_pct_model{n}'] = (round(100 * self.coverage2[n], 2)
                                              if math.isfinite(self.coverage2[n]) else None)
        finals = np.asarray(self.final_errors)
        row['final_in_tol_pct'] = (round(100.0 * float(np.mean(np.abs(finals) <= self.delta_mm + 1e-12)), 2)
                                   if finals.size else None)
        row['final_max_abs_error_mm'] = round(float(np.abs(finals).max()), 4) if finals.size else None
        row['third_cuts'], row['manual_inspections'], row['outcome'] = self.third_cuts, self.manual, self.outcome
        return row


def replay(campaign: RecordedCampaign, setting: Setting = Setting(), *,
           log: Callable[[str], None] | None = None) -> Outcome:
    """Run the procedure on the recorded campaign under ``setting``."""
    from gpr_service.model import GprConfig, GprError, limit_threads  # noqa: PLC0415
    limit_threads(1)  # the gpr node's default: one thread, so the same rows give the same fit
    config = setting.config(campaign.config)
    try:
        gpr_config = GprConfig(min_feature_subset=setting.min_feature_subset,
                               max_feature_subset=max(GprConfig().max_feature_subset, setting.min_feature_subset))
    except GprError as error:
        raise RedecideError(str(error)) from error
    port = ReplayPort(campaign, gpr_config)
    # The active policy is the procedure's own threshold rule; the random one skips all but its picks.
    skip_inspection = None
    if setting.policy == 'random':
        chosen = _random_choice(campaign, setting)

        def skip_inspection(panel: int, hole: int, record: CutRecord) -> bool:
            return (panel, hole) not in chosen[record.cut]

    recorded_p = {(h.panel, h.hole): h.perturbation_mm for h in campaign.holes}
    procedure = Procedure(config, port, perturbation=lambda panel, hole: recorded_p[panel, hole],
                          skip_inspection=skip_inspection, log=log)
    outcome = procedure.run(campaign.campaign_id, [(h.panel, h.hole) for h in campaign.holes])
    if outcome != 'done':
        raise RedecideError(f'the replay of {setting.label(campaign.config)} ended in {outcome}: '
                            f'{procedure.fault_reason}')
    return _judge(campaign, setting, config, port, results=procedure.results, outcome=outcome)


def _random_choice(campaign: RecordedCampaign, setting: Setting) -> dict[int, set[tuple[int, int]]]:
    """Holes at which the random policy inspects each model: ``budget`` of those where it predicts."""
    rng = np.random.default_rng([setting.seed, 8])
    # Where a model predicts does not depend on the policy: after its initial phase, every cut
    # with valid features. Drawn here from the recorded features and the initial size.
    initial = setting.config(campaign.config).initial_dataset_size
    chosen: dict[int, set[tuple[int, int]]] = {}
    for n, budget in zip((1, 2), setting.budget, strict=True):
        valid = [(h.panel, h.hole) for h in campaign.holes if n in h.cuts and _valid(h.cuts[n].features)]
        candidates = valid[initial:]
        if budget > len(candidates):
            raise RedecideError(f'a budget of {budget} inspections for model {n} exceeds its {len(candidates)} '
                                'predicted cuts')
        picks = rng.choice(len(candidates), size=budget, replace=False)
        chosen[n] = {candidates[int(i)] for i in picks}
    return chosen


def _valid(features: Features | None) -> bool:
    return features is not None and features.valid


def _judge(campaign: RecordedCampaign, setting: Setting, config: ProcedureConfig, port: ReplayPort, *,
           results: list[HoleResult], outcome: str) -> Outcome:
    inspections = {1: 0, 2: 0}
    later = {1: 0, 2: 0}
    errors: dict[int, list[float]] = {1: [], 2: []}
    covered: dict[int, list[bool]] = {1: [], 2: []}
    finals: list[float] = []
    for result in results:
        for record in result.cuts:
            n = record.cut
            if n not in (1, 2):
                continue
            inspections[n] += record.inspected
            if not record.predicted:
                continue
            later[n] += record.inspected
            error = port.reached_mm(result.panel, result.hole, n) - record.predicted_depth_mm
            covered[n].append(abs(error) <= 2 * record.predicted_std_y_mm)
            if not record.inspected:
                errors[n].append(error)
        if result.cuts and result.verdict.name != 'MANUAL_INSPECTION':
            last = result.cuts[-1]
            finals.append(port.reached_mm(result.panel, result.hole, last.cut) - config.d2_mm)
    return Outcome(
        setting, setting.label(campaign.config), config.theta1_mm, config.theta2_mm, config.initial_dataset_size,
        results, inspections, later, errors,
        {n: float(np.mean(covered[n])) if covered[n] else math.nan for n in (1, 2)}, finals, config.delta_mm,
        sum(r.third_cut for r in results), sum(r.verdict.name == 'MANUAL_INSPECTION' for r in results), outcome)


def replay_check(campaign: RecordedCampaign, outcome: Outcome) -> list[str]:
    """Where the replay's decisions differ from the recorded ones (empty: the same)."""
    differences = []
    for result in outcome.results:
        recorded = campaign.hole(result.panel, result.hole)
        for record in result.cuts:
            original = recorded.cuts.get(record.cut)
            if original is None:
                differences.append(f'p{result.panel} h{result.hole}: cut {record.cut} was not made')
                continue
            was = original.record
            for field in ('inspected', 'predicted', 'added_to_dataset'):
                if bool(getattr(was, field)) != bool(getattr(record, field)):
                    differences.append(f'p{result.panel} h{result.hole} c{record.cut}: {field} '
                                       f'{bool(getattr(was, field))} -> {bool(getattr(record, field))}')
            if not math.isclose(was.target_mm, record.target_mm, abs_tol=1e-9):
                differences.append(f'p{result.panel} h{result.hole} c{record.cut}: target {was.target_mm:.6f} -> '
                                   f'{record.target_mm:.6f}')
    return differences


# -- the sweep


def sweep_settings(recorded: ProcedureConfig) -> list[Setting]:
    """The active settings of the sweep (the random ones follow from their budgets)."""
    settings = [Setting(theta1_mm=t, theta2_mm=t, initial_dataset_size=PAPER_INITIAL) for t in SWEEP_THETAS_MM]
    settings += [Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=n)
                 for n in SWEEP_INITIAL_SIZES]
    settings += [Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=PAPER_INITIAL,
                         min_feature_subset=k) for k in SWEEP_FEATURE_SUBSETS]
    # The other parametrisation of the models, side by side with the default at the paper's point.
    other = next(t for t in MODEL_TARGETS if t != recorded.model_target)
    settings.append(Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=PAPER_INITIAL,
                            model_target=other))
    return settings


def _replay_in_worker(bag: str, holes: int, setting: Setting) -> dict[str, Any]:
    campaign = _worker_campaign(bag, holes)
    outcome = replay(campaign, setting)
    return {'row': outcome.row(), 'budget': (outcome.later_inspections[1], outcome.later_inspections[2])}


_CAMPAIGNS: dict[tuple[str, int], RecordedCampaign] = {}


def _worker_campaign(bag: str, holes: int) -> RecordedCampaign:
    key = (bag, holes)
    if key not in _CAMPAIGNS:
        _CAMPAIGNS[key] = load_campaign(bag, holes=holes)
    return _CAMPAIGNS[key]


def sweep(bag: str | os.PathLike[str], *, holes: int = 0, jobs: int = 0, settings: Sequence[Setting] | None = None,
          progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """Every active setting, then the random policy at each theta's budget; rows of the table.

    Settings run in ``jobs`` processes (0: one per CPU) that each read the bag once.
    """
    campaign = load_campaign(bag, holes=holes)
    active = list(settings) if settings is not None else sweep_settings(campaign.config)
    jobs = jobs or os.cpu_count() or 1
    say = progress or (lambda text: None)
    rows: list[dict[str, Any]] = []
    # The random policy beside each theta of the paper's initial size and feature subset.
    with_random = [s for s in active if s.min_feature_subset == 20 and s.initial_dataset_size == PAPER_INITIAL
                   and s.model_target is None]
    total = len(active) + len(with_random)
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        def run(batch: list[Setting]) -> list[dict[str, Any]]:
            futures = {pool.submit(_replay_in_worker, str(bag), holes, s): s for s in batch}
            done: dict[Setting, dict[str, Any]] = {}
            for future in concurrent.futures.as_completed(futures):
                done[futures[future]] = future.result()
                rows_done = len(rows) + len(done)
                say(f'[{rows_done}/{total}] {futures[future].label(campaign.config)}')
            return [done[s] for s in batch]

        first = run(active)
        rows += [r['row'] for r in first]
        budgets = {s: r['budget'] for s, r in zip(active, first, strict=True)}
        rows += [r['row'] for r in run([dataclasses.replace(s, policy='random', budget=budgets[s], seed=1)
                                        for s in with_random])]
    return rows


def write_table(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    columns = list(rows[0]) if rows else []
    with path.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: '' if v is None else v for k, v in row.items()})


def write_plots(directory: Path, rows: Sequence[dict[str, Any]]) -> list[Path]:
    """inspections vs theta; max non-inspected error vs inspections (active and random); coverage."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    from matplotlib.figure import Figure  # noqa: PLC0415

    def theta_rows(policy: str) -> list[dict[str, Any]]:
        chosen = [r for r in rows if r['policy'] == policy and r['min_feature_subset'] == 20
                  and r['initial_dataset_size'] == PAPER_INITIAL and r['theta1_mm'] == r['theta2_mm']
                  and not r.get('model_target')]
        return sorted(chosen, key=lambda r: r['theta1_mm'])

    def number(value: Any) -> float:
        return math.nan if value is None or value == '' else float(value)

    paths = []
    active, random_rows = theta_rows('active'), theta_rows('random')
    figure = Figure(figsize=(11, 3.6), layout='constrained')
    axes = figure.subplots(1, 3)
    for n, style in ((1, 'o-'), (2, 's-')):
        thetas = [r['theta1_mm'] for r in active]
        axes[0].plot(thetas, [r[f'inspections_model{n}'] for r in active], style, label=f'Model {n}')
        for policy_rows, marker, name in ((active, style, 'active'), (random_rows, 'x--', 'random')):
            by_budget = sorted(policy_rows, key=lambda r: r[f'inspections_model{n}'])
            axes[1].plot([r[f'inspections_model{n}'] for r in by_budget],
                         [number(r[f'max_abs_error_noninspected_mm_model{n}']) for r in by_budget],
                         marker, label=f'Model {n} {name}')
        axes[2].plot(thetas, [number(r[f'coverage2_pct_model{n}']) for r in active], style, label=f'Model {n}')
    for ax in axes[[0, 2]]:
        ax.axvline(PAPER_THETA_MM, color='grey', ls=':', label='paper theta')
    axes[0].set(xlabel='theta (mm)', ylabel='inspections', title='inspections vs theta')
    for ax in axes[[0, 2]]:
        ax.set_xscale('log')
        ax.set_xticks([r['theta1_mm'] for r in active], [f'{r["theta1_mm"]:g}' for r in active], fontsize=7)
        ax.minorticks_off()
    axes[1].axhline(0.2, color='red', ls=':', label='delta')
    axes[1].set(xlabel='inspections', ylabel='max |error| non-inspected (mm)',
                title='risk vs inspections (same budget)')
    axes[2].axhline(95.4, color='grey', ls='--', label='calibrated')
    axes[2].set(xlabel='theta (mm)', ylabel='% within +-2 std_y', title='coverage of +-2 std_y')
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    path = directory / 'redecide_tradeoff.png'
    figure.savefig(path, dpi=110)
    paths.append(path)
    return paths


def _fmt(value: Any, spec: str) -> str:
    return '-' if value is None or value == '' else format(value, spec)


def table_text(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep's table for a terminal."""
    lines = [f'{"setting":44s} {"insp M1":>7s} {"insp M2":>7s} {"max|e| M1":>9s} {"max|e| M2":>9s} '
             f'{"cov2 M1":>7s} {"cov2 M2":>7s} {"final ok":>8s}']
    for r in rows:
        lines.append(
            f'{r["label"]:44s} {r["inspections_model1"]:7d} {r["inspections_model2"]:7d} '
            f'{_fmt(r["max_abs_error_noninspected_mm_model1"], "9.3f")} '
            f'{_fmt(r["max_abs_error_noninspected_mm_model2"], "9.3f")} '
            f'{_fmt(r["coverage2_pct_model1"], "6.1f")}% {_fmt(r["coverage2_pct_model2"], "6.1f")}% '
            f'{_fmt(r["final_in_tol_pct"], "7.1f")}%')
    return '\n'.join(lines)


# -- the command


def _compare_text(outcome: Outcome, recorded: dict[str, Any]) -> str:
    new = outcome.row()
    lines = [f'{"":40s} {"recorded run":>16s} {"redecided":>16s}']
    for key, label, spec in (
            ('inspections_model1', 'inspections, Model 1', 'd'), ('inspections_model2', 'inspections, Model 2', 'd'),
            ('max_abs_error_noninspected_mm_model1', 'max |error| non-inspected, M1 (mm)', '.3f'),
            ('max_abs_error_noninspected_mm_model2', 'max |error| non-inspected, M2 (mm)', '.3f'),
            ('coverage2_pct_model1', 'coverage of +-2 std_y, M1 (%)', '.1f'),
            ('coverage2_pct_model2', 'coverage of +-2 std_y, M2 (%)', '.1f'),
            ('final_in_tol_pct', 'final depths within +-delta (%)', '.1f'),
            ('third_cuts', 'third cuts', 'd'), ('manual_inspections', 'manual inspections', 'd')):
        lines.append(f'{label:40s} {_fmt(recorded.get(key), spec):>16s} {_fmt(new.get(key), spec):>16s}')
    return '\n'.join(lines)


def redecide_main(argv: Sequence[str] | None = None) -> int:
    """``cell redecide BAG [options]``; exit codes 0 done, 2 a bad bag or option."""
    parser = argparse.ArgumentParser(
        prog='cell redecide', description='Run the two-step active-learning procedure offline on a campaign bag '
        'whose every cut was measured, with other parameters, and report what they would have done.')
    parser.add_argument('bag', help='a campaign bag whose every cut was measured (cell run --protocol paper or '
                        'closed-loop)')
    parser.add_argument('--theta', type=float, help='theta of both models, mm')
    parser.add_argument('--theta1', type=float, help='theta of Model 1, mm (default: as recorded)')
    parser.add_argument('--theta2', type=float, help='theta of Model 2, mm (default: as recorded)')
    parser.add_argument('--initial-dataset-size', type=int, help='cuts per model before predicting (default: as '
                        'recorded)')
    parser.add_argument('--min-feature-subset', type=int, default=20, help='the GPR\'s minimum feature subset '
                        '(default 20, the cell\'s)')
    parser.add_argument('--model-target', choices=MODEL_TARGETS,
                        help='what the models learn: offset (Y - T, the default) or depth (default: as recorded)')
    parser.add_argument('--policy', choices=POLICIES, default='active',
                        help='active (inspect when the predictive std > theta, the paper\'s) or random: the same '
                        'budget at random holes')
    parser.add_argument('--seed', type=int, default=1, help='seed of the random policy (default 1)')
    parser.add_argument('--holes', type=int, default=0, help='only the first N holes (default all)')
    parser.add_argument('--sweep', action='store_true',
                        help='the sweep: thetas, initial sizes, feature subsets and the random policy beside; writes '
                        'redecide.csv and redecide_tradeoff.png')
    parser.add_argument('--jobs', type=int, default=0, help='processes of the sweep (default: one per CPU)')
    parser.add_argument('-o', '--output', type=Path, help='folder of the sweep\'s table and plots (default: '
                        'redecide/ beside the bag)')
    args = parser.parse_args(argv)
    began = time.monotonic()
    try:
        if args.sweep:
            output = args.output or Path(args.bag).resolve().parent / 'redecide'
            output.mkdir(parents=True, exist_ok=True)
            rows = sweep(args.bag, holes=args.holes, jobs=args.jobs,
                         progress=lambda text: print(f'[cell redecide] {text}', flush=True))
            write_table(output / 'redecide.csv', rows)
            plots = write_plots(output, rows)
            print(table_text(rows))
            print(f'[cell redecide] {len(rows)} settings in {time.monotonic() - began:.0f} s: '
                  f'{output / "redecide.csv"}, {", ".join(str(p) for p in plots)}', flush=True)
            return 0
        campaign = load_campaign(args.bag, holes=args.holes)
        theta1 = args.theta1 if args.theta1 is not None else args.theta
        theta2 = args.theta2 if args.theta2 is not None else args.theta
        setting = Setting(theta1_mm=theta1, theta2_mm=theta2, initial_dataset_size=args.initial_dataset_size,
                          min_feature_subset=args.min_feature_subset, model_target=args.model_target)
        recorded_outcome = replay(campaign, Setting())
        active = recorded_outcome if setting == Setting() else replay(campaign, setting)
        outcome = active
        if args.policy == 'random':
            outcome = replay(campaign, dataclasses.replace(
                setting, policy='random', seed=args.seed,
                budget=(active.later_inspections[1], active.later_inspections[2])))
        differences = replay_check(campaign, recorded_outcome)
        judged = 'the truth' if campaign.has_truth else 'the evaluation measurements'
        print(f'{len(campaign.holes)} holes of {campaign.campaign_id}; recorded parameters: theta '
              f'{campaign.config.theta1_mm:g}/{campaign.config.theta2_mm:g} mm, initial dataset '
              f'{campaign.config.initial_dataset_size}; judged on {judged}')
        same = ('the same decisions as the run' if not differences else
                f'{len(differences)} decisions differ, e.g. ' + '; '.join(differences[:3]))
        print(f'replay at the recorded parameters: {same}')
        print(f'redecided: {outcome.label}')
        print(_compare_text(outcome, recorded_outcome.row()))
        print(json.dumps(outcome.row()))
        return 0
    except (RedecideError, CellError) as error:
        print(f'cell redecide: error: {error}', file=sys.stderr, flush=True)
        return 2
