"""A recorded campaign as the replay needs it: each hole's cuts (features, measurement, truth) and
the parameters the run was made with, read from its bag (cell_bag's reader, no rclpy)."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Iterable, Sequence
from typing import Any

from cell_bag.errors import BagError
from cell_bag.reader import BagReader
from cell_campaign.run_records import latest_per_hole
from cell_common.errors import CellError
from orchestrator.procedure import (
    Features,
    ProcedureConfig,
    Verdict,
)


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

    @property
    def feature_count(self) -> int:
        """How many features the records' cuts have (the most any cut has; 0: none)."""
        return max((len(c.features.names) for h in self.holes for c in h.cuts.values() if c.features is not None),
                   default=0)


def _suffix_topic(topics: Iterable[str], suffix: str) -> str | None:
    found = sorted(t for t in topics if t.endswith(suffix))
    return found[0] if found else None


def load_campaign(bag: str | os.PathLike[str], *, holes: int = 0) -> RecordedCampaign:
    """The recorded campaign of a bag whose every cut was measured (its first ``holes`` holes if > 0)."""
    if holes < 0:
        raise RedecideError(f'holes must be >= 0 (0: all), got {holes}')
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
    for index, record in enumerate(records):
        cuts = {}
        for cut in record.cuts:
            measured = (cut.measured_depth_mm if cut.inspected and cut.inspection_valid
                        else cut.evaluation_depth_mm if cut.evaluated else math.nan)
            cuts[cut.cut] = RecordedCut(float(cut.target_mm), float(measured),
                                        truth.get((record.panel, record.hole, cut.cut), math.nan),
                                        features.get(cut.record_id), cut)
        if 1 not in cuts or (2 not in cuts and record.verdict != Verdict.MANUAL_INSPECTION):
            # Typically the hole a campaign was stopped in (verdict aborted), its last.
            before = f'; --holes {index} replays the {index} whole holes before it' if index else ''
            raise RedecideError(f'{bag}: panel {record.panel} hole {record.hole} is not a whole hole (cuts '
                                f'{sorted(cuts)}, verdict {_verdict_label(record.verdict)}){before}')
        recorded.append(RecordedHole(int(record.panel), int(record.hole), float(record.perturbation_mm), cuts, record))
    unmeasured = [(h.panel, h.hole, n) for h in recorded for n, c in h.cuts.items() if not c.record.inspected
                  and not c.record.evaluated]
    evaluated = sum(c.record.evaluated and not c.record.inspected for h in recorded for c in h.cuts.values())
    if unmeasured and not evaluated:
        raise RedecideError(f'{bag}: no cut was measured for evaluation: redecide needs a campaign whose '
                            'every cut was measured (cell run with --protocol paper or closed-loop)')
    # The few whose evaluation measurement failed stay unmeasured: inspecting them fails again.
    return RecordedCampaign(records[0].campaign_id, recorded, recorded_config(recorded), bool(truth))


def _verdict_label(value: int) -> str:
    try:
        return Verdict(value).label
    except ValueError:
        return str(value)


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
