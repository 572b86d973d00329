"""Replay: the two-step procedure run offline on a recorded campaign whose every cut was measured.

Pure (no rclpy): the bag is read by cell_bag's reader.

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

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from cell_campaign.redecide.recorded import RecordedCampaign, RecordedCut, RedecideError
from cell_common.capture_ids import cut_place
from orchestrator.errors import StepError
from orchestrator.procedure import (
    MIN_FEATURE_SUBSET,
    PAPER,
    CutRecord,
    Features,
    HoleResult,
    Measurement,
    Prediction,
    Procedure,
    ProcedureConfig,
    RunOutcome,
    Verdict,
)

POLICIES = ('active', 'random')
# The paper's operating point (section 4.2).
PAPER_THETA_MM, PAPER_INITIAL = PAPER.theta1_mm, PAPER.initial_dataset_size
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

    def train(self, model: int, sample_id: str, features: Features, depth_mm: float,
              fit: bool) -> Callable[[], int]:
        """Train at once (in this process); the answer is the dataset size."""
        from gpr_service.model import GprError  # noqa: PLC0415
        try:
            self.models[model].train([sample_id], np.array(features.values), [depth_mm], list(features.names),
                                     defer_fit=not fit)
        except GprError as error:
            raise StepError('train', str(error), retryable=False) from error
        size = int(self.models[model].size)
        return lambda: size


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
        place = cut_place(record_id)
        if place is None:
            raise StepError('replay', f'not a record id: {record_id!r}', retryable=False)
        return place[1:]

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
    min_feature_subset: int = MIN_FEATURE_SUBSET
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
        draw = f' draw {self.seed}' if self.policy == 'random' else ''
        return (f'{self.policy} theta {config.theta1_mm:g}/{config.theta2_mm:g} initial '
                f'{config.initial_dataset_size} fs {self.min_feature_subset}{target}{draw}')

    def config(self, recorded: ProcedureConfig) -> ProcedureConfig:
        """The procedure's parameters of this setting, checked."""
        config = self._merged(recorded)
        try:
            config.check()
        except ValueError as error:
            raise RedecideError(str(error)) from error
        if self.policy not in POLICIES:
            raise RedecideError(f'unknown policy {self.policy!r} ({", ".join(POLICIES)})')
        if self.seed < 0:
            raise RedecideError(f'seed must be >= 0, got {self.seed}')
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
            'random_seed': self.setting.seed if self.setting.policy == 'random' else '', 'holes': holes}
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
    check_feature_subset(campaign, setting.min_feature_subset)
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
    if outcome != RunOutcome.DONE:
        raise RedecideError(f'the replay of {setting.label(campaign.config)} ended in {outcome}: '
                            f'{procedure.fault_reason}')
    return _judge(campaign, setting, config, port, results=procedure.results, outcome=outcome)


def check_feature_subset(campaign: RecordedCampaign, min_feature_subset: int) -> None:
    """RedecideError if the subset asks for more features than the records' cuts have: the GPR
    would fit on every feature, for minutes, not on the subset asked for."""
    if min_feature_subset > campaign.feature_count:
        raise RedecideError(f'a feature subset (--min-feature-subset) must be at most the {campaign.feature_count} '
                            f"features of the bag's records, got {min_feature_subset}")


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
        if result.cuts and result.verdict != Verdict.MANUAL_INSPECTION:
            last = result.cuts[-1]
            finals.append(port.reached_mm(result.panel, result.hole, last.cut) - config.d2_mm)
    return Outcome(
        setting, setting.label(campaign.config), config.theta1_mm, config.theta2_mm, config.initial_dataset_size,
        results, inspections, later, errors,
        {n: float(np.mean(covered[n])) if covered[n] else math.nan for n in (1, 2)}, finals, config.delta_mm,
        sum(r.third_cut for r in results), sum(r.verdict == Verdict.MANUAL_INSPECTION for r in results), outcome)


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
