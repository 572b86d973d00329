"""The two-step active-learning procedure of the paper's table 2, hole after hole (no rclpy).

Per hole (states as cell_msgs/CellState)::

    MOVE_TO_HOLE -> CLAMP -> CUT(1) -> UNCLAMP -> FEATURES -> PREDICT -> [INSPECT] -> LEARN
      -> CORRECT_TARGET (T2 = D2 - E1 + P) -> CLAMP -> CUT(2) -> UNCLAMP -> FEATURES -> PREDICT
      -> [INSPECT] -> LEARN -> TOLERANCE_CHECK -> [THIRD_CUT when E2 < -delta] -> NEXT_HOLE

For cut n (Model n, its own dataset): while the model's dataset is smaller than the initial
size, every cut is inspected and added (table 2 lines 4-8; the rows are added without a fit
until the initial size is reached, then the model is fitted). Afterwards the model predicts;
the cut is inspected when the prediction's standard deviation (``decision_std``, below) exceeds
theta (lines 15-17), and every inspected cut with valid signals is added and the model refitted
before its next prediction (lines 11-13, 18): the gpr service's Train refits before it answers,
and the procedure waits for that answer before the model's next Predict or Train (and at the
campaign's end), not at once: the cell moves on to its next cut while the model fits (the wait
is the ``train_answer`` step of the timings; a lost answer sends the Train again, which a
model that holds the row answers without a change). Otherwise the error is estimated from the
prediction (line 20). A cut whose signals are not valid cannot be predicted: it is inspected
and never added. A third cut (T3 = T2 - E2) is offered when the hole is shallow by more than
delta; it has no model and is always inspected.

What a model predicts is the depth its cut reaches, in mm, with the commanded target as its
prior mean (``model_target='offset'``): it learns Y_n - T_n (the systematic error B_i plus the
load, random and spring-back terms) and a prediction is T_n plus it. ``model_target='depth'``
learns the depth with a constant mean, as the paper's section 5 words it; on the simulated cell it
predicts worse from the initial 43 rows (an SE kernel must learn the one-for-one dependence on the
target from them: held-out rmse 0.07-0.09 mm against 0.05 mm) and overspends Model 1's inspections,
so the offset parametrisation is the default. Either way the predictive std is that of the depth.
The decision compares theta with the std of a new measurement (``decision_std='y'``: what the
prediction is likely to be off by, the quantity whose +-2 std coverage the report checks, and
what MATLAB's fitrgp returns as the prediction's std); ``decision_std='f'`` uses the latent
function's, which a threshold near the noise level never reaches.

The protocol (``PROTOCOLS``) says what happens to the cuts the procedure did not inspect:

- ``paper`` (section 5, 5.2): every cut is measured all the same and cut 2 is corrected with
  the measured E1, as the paper's experiment did; the procedure's decisions run beside it and
  the models learn only the labels they requested; the other measurements only score them;
- ``closed-loop``: the error of such a cut is estimated from the prediction (line 20) and
  corrects the next target; every cut is still measured, for scoring only;
- ``production``: no measurement beyond those requested.

The procedure talks to the cell through a ``CellPort`` (the node's adapter, or fakes in the
tests). Every port call is bounded by the port; a failure the port calls retryable is retried
``retries`` times, then the campaign goes to FAULT with the failure named. An invalid inspection
is retried once; if it is still invalid the hole is flagged for manual inspection, never guessed.
A scoring inspection is retried alike; if it stays invalid the cut is left unscored (and under the
paper's protocol cut 2 is corrected by the predicted E1).
Pause takes effect at the next state boundary; Abort at the next boundary or inside a running
call (the port cancels it), and leaves the cell safe (``CellPort.make_safe``).

The journal (orchestrator.journal) is written before each cut, so a restarted orchestrator
resumes at the right step and never cuts a hole's cut twice.

One module on purpose (about 900 lines): the state machine, its records and its journal replay
share one state (the hole in progress, the datasets' sizes), and the node, redecide and the
benches all drive this one class.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np

from cell_common.capture_ids import capture_id, record_id
from orchestrator.errors import AbortRequestedError, CutLostError, FaultError, JournalError, StepError
from orchestrator.journal import Journal


class State(enum.IntEnum):
    """The cell's states (the values of cell_msgs/CellState)."""

    IDLE = 0
    MOVE_TO_HOLE = 1
    CLAMP = 2
    CUT = 3
    UNCLAMP = 4
    FEATURES = 5
    PREDICT = 6
    INSPECT = 7
    LEARN = 8
    CORRECT_TARGET = 9
    TOLERANCE_CHECK = 10
    THIRD_CUT = 11
    NEXT_HOLE = 12
    DONE = 13
    PAUSED = 14
    FAULT = 15
    ABORTED = 16


# The states a campaign ends in: nothing more happens after one.
FINAL_STATES = frozenset((State.DONE, State.FAULT, State.ABORTED))

PROTOCOLS = ('paper', 'closed-loop', 'production')
MODEL_TARGETS = ('depth', 'offset')
DECISION_STDS = ('y', 'f')


class Verdict(enum.IntEnum):
    """A hole's verdict (the values of cell_msgs/HoleRecord)."""

    IN_TOLERANCE = 0
    OUT_OF_TOLERANCE_DEEP = 1
    OUT_OF_TOLERANCE_SHALLOW = 2
    MANUAL_INSPECTION = 3
    FAULT = 4
    ABORTED = 5

    @property
    def label(self) -> str:
        """The verdict as holes.csv and the report write it, e.g. ``out_of_tolerance_deep``."""
        return self.name.lower()


class RunOutcome(enum.StrEnum):
    """How :meth:`Procedure.run` ended (a string: logs, replay tables and JSON write it as is)."""

    IDLE = 'idle'  # not run yet
    DONE = 'done'
    ABORTED = 'aborted'
    FAULT = 'fault'


# Finished holes whose records a resumed campaign publishes again: the depth of the records
# topic's latched history (cell_common.qos.HOLE_RECORD_QOS).
HANDED_OUT_AGAIN = 100


@dataclasses.dataclass(frozen=True)
class ProcedureConfig:
    """The procedure's parameters; the defaults are the paper's (mm unless stated)."""

    d1_mm: float = 2.0
    d2_mm: float = 2.74
    sigma_p_mm: float = 0.25
    # P is redrawn beyond this many sigma_p (0: never); see perturbation_mm.
    perturbation_limit_sigma: float = 2.0
    theta1_mm: float = 0.06
    theta2_mm: float = 0.06
    delta_mm: float = 0.2
    initial_dataset_size: int = 43
    third_cut: bool = True
    protocol: str = 'paper'
    model_target: str = 'offset'
    decision_std: str = 'y'
    seed: int = 0
    # Targets outside these limits are never sent: the hole goes to manual inspection.
    min_target_mm: float = 0.5
    max_target_mm: float = 4.0
    # How often a retryable failure is retried before the campaign faults.
    # Four, 0.5-2 s apart: time for a respawned peer to learn the others' latched status (a new
    # master_robot refused the clamp three times in 1.5 s, not knowing the slave was in contact).
    retries: int = 4
    retry_delay_s: float = 0.5
    # After the drive died in a cut the foot stays clamped until a drive says no cut runs: the
    # release is retried this often (0.5-6 s apart, 39 s in all) for the respawned drive to come up.
    retries_after_a_lost_cut: int = 12
    # How often an invalid inspection is repeated before the hole goes to manual inspection.
    inspection_retries: int = 1

    def theta_mm(self, model: int) -> float:
        return self.theta1_mm if model == 1 else self.theta2_mm

    @property
    def scored(self) -> bool:
        """Whether the cuts the procedure did not inspect are measured too."""
        return self.protocol != 'production'

    def check(self) -> None:
        """ValueError naming the first parameter that makes no sense."""
        if not 0 < self.d1_mm < self.d2_mm:
            raise ValueError(f'need 0 < d1_mm < d2_mm, got {self.d1_mm} and {self.d2_mm}')
        for name in ('sigma_p_mm', 'theta1_mm', 'theta2_mm'):
            if not 0 <= getattr(self, name) < math.inf:
                raise ValueError(f'{name} must be finite and >= 0, got {getattr(self, name)}')
        if not self.delta_mm > 0:
            raise ValueError(f'delta_mm must be > 0, got {self.delta_mm}')
        if self.initial_dataset_size < 2:
            raise ValueError(f'initial_dataset_size must be >= 2, got {self.initial_dataset_size}')
        if not self.min_target_mm < self.max_target_mm:
            raise ValueError('min_target_mm must be below max_target_mm')
        if min(self.retries, self.inspection_retries, self.retries_after_a_lost_cut) < 0:
            raise ValueError('retries, inspection_retries and retries_after_a_lost_cut must be >= 0')
        for name, allowed in (('protocol', PROTOCOLS), ('model_target', MODEL_TARGETS),
                              ('decision_std', DECISION_STDS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f'{name} must be one of {", ".join(allowed)}, got {getattr(self, name)!r}')


# The paper's parameters (section 4.2): the one place the node, the CLI and the report take them from.
PAPER = ProcedureConfig()
# The paper's panels (section 4.2): 4 rows of 11 pre-drilled holes.
HOLES_PER_PANEL = 44
# The paper's minimum feature subset (section 4.2); the gpr service's own default is the same.
MIN_FEATURE_SUBSET = 20


def perturbation_mm(seed: int, panel: int, hole: int, sigma_p_mm: float, limit_sigma: float = 2.0) -> float:
    """P of a hole: normal(0, sigma_p) truncated at +-``limit_sigma`` sigma_p (redrawn; 0: not
    truncated), the same for every cut and for a resumed campaign.

    The truncation keeps a first cut short of the final depth: with sigma_p = 0.25 mm and a tool
    that cuts 0.16 mm deep (the cell's calibration error), a 3.6-sigma P (seen in a 308-hole
    campaign) cuts the hole past D2 + delta before any correction can act.
    """
    rng = np.random.default_rng([seed, panel, hole])
    while True:
        value = float(rng.normal(0.0, sigma_p_mm))
        if limit_sigma <= 0 or abs(value) <= limit_sigma * sigma_p_mm:
            return value


def decision_std_mm(config: ProcedureConfig, record: CutRecord) -> float:
    """The predictive std that the threshold rule compares with theta (NaN: no prediction)."""
    return record.predicted_std_y_mm if config.decision_std == 'y' else record.predicted_std_f_mm


# -- what the procedure gets from the cell


@dataclasses.dataclass(frozen=True)
class Features:
    record_id: str
    names: tuple[str, ...]
    values: tuple[float, ...]
    valid: bool
    issues: tuple[str, ...] = ()


# A Train's arguments: model, sample id, features, label, whether to fit.
TrainRow = tuple[int, str, Features, float, bool]


@dataclasses.dataclass(frozen=True)
class Measurement:
    valid: bool
    depth_mm: float = math.nan
    reason: str = ''


@dataclasses.dataclass(frozen=True)
class Prediction:
    mean_mm: float
    std_f_mm: float
    std_y_mm: float
    dataset_size: int


class CellPort(Protocol):
    """The cell as the procedure uses it. Every call is bounded; failures raise StepError, an abort
    requested during a call raises AbortRequestedError (after the call canceled what it started)."""

    def prepare(self) -> None: ...
    def move_to_hole(self, panel: int, hole: int) -> None: ...
    def clamp(self, clamped: bool) -> None: ...
    def pivot(self, camera: bool) -> None: ...
    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None: ...
    def features(self, record_id: str) -> Features: ...
    def inspect(self, capture_id: str) -> Measurement: ...
    def predict(self, model: int, features: Features) -> Prediction: ...
    def train(self, model: int, sample_id: str, features: Features, depth_mm: float,
              fit: bool) -> Callable[[], int]:
        """Send a Train; the returned function waits for its answer and returns the dataset size."""
        ...

    def reset_models(self) -> None: ...
    def make_safe(self) -> None: ...


# -- what the procedure records


@dataclasses.dataclass
class CutRecord:
    """One cut: the quantities of the paper's table 1 (cell_msgs/CutOutcome)."""

    cut: int
    target_mm: float
    nominal_mm: float
    record_id: str
    features_valid: bool = False
    predicted: bool = False
    predicted_depth_mm: float = math.nan
    predicted_std_f_mm: float = math.nan
    predicted_std_y_mm: float = math.nan
    threshold_mm: float = math.nan
    dataset_size: int = 0
    inspected: bool = False
    inspection_valid: bool = False
    measured_depth_mm: float = math.nan
    added_to_dataset: bool = False
    evaluated: bool = False
    evaluation_depth_mm: float = math.nan
    error_mm: float = math.nan
    error_estimated: bool = False
    # The cut stopped at an unknown moment (its drive, or the orchestrator, died during it): its
    # measured error is no estimate of the systematic error that a later cut's target corrects.
    interrupted: bool = False


@dataclasses.dataclass
class HoleResult:
    """One finished hole (cell_msgs/HoleRecord)."""

    campaign_id: str
    panel: int
    hole: int
    perturbation_mm: float
    cuts: list[CutRecord] = dataclasses.field(default_factory=list)
    third_cut: bool = False
    final_error_mm: float = math.nan
    final_error_estimated: bool = False
    tolerance_mm: float = 0.2
    verdict: Verdict = Verdict.IN_TOLERANCE
    verdict_detail: str = ''

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data['verdict'] = int(self.verdict)
        return _finite(data)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> HoleResult:
        data = _nan_back(dict(data))
        cuts = [CutRecord(**cut) for cut in data.pop('cuts')]
        verdict = Verdict(data.pop('verdict'))
        return cls(cuts=cuts, verdict=verdict, **data)


def _finite(value: Any) -> Any:
    """NaN as None, so that the journal is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _finite(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_finite(item) for item in value]
    return value


def _nan_back(data: dict[str, Any]) -> dict[str, Any]:
    float_fields = {f.name for f in dataclasses.fields(CutRecord) if f.type == 'float'}
    float_fields |= {f.name for f in dataclasses.fields(HoleResult) if f.type == 'float'}
    out: dict[str, Any] = {}
    for key, value in data.items():
        if key == 'cuts':
            out[key] = [_nan_back(cut) for cut in value]
        elif key in float_fields and value is None:
            out[key] = math.nan
        else:
            out[key] = value
    return out


@dataclasses.dataclass(frozen=True)
class Status:
    """What the node publishes as CellState."""

    state: State
    campaign_id: str = ''
    panel: int = 0
    hole: int = 0
    cut: int = 0
    holes_done: int = 0
    holes_total: int = 0
    inspections_model1: int = 0
    inspections_model2: int = 0
    fault_reason: str = ''


class Control:
    """Pause, resume and abort requests from the operator (thread-safe)."""

    def __init__(self) -> None:
        self._condition = threading.Condition()
        self._pause = False
        self._abort = False

    def request_pause(self) -> None:
        with self._condition:
            self._pause = True

    def request_resume(self) -> None:
        with self._condition:
            self._pause = False
            self._condition.notify_all()

    def request_abort(self) -> None:
        with self._condition:
            self._abort = True
            self._condition.notify_all()

    @property
    def abort_requested(self) -> bool:
        with self._condition:
            return self._abort

    @property
    def pause_requested(self) -> bool:
        with self._condition:
            return self._pause

    def wait_while_paused(self) -> None:
        """Block while a pause is requested; AbortRequestedError if an abort comes."""
        with self._condition:
            while self._pause and not self._abort:
                self._condition.wait()
            if self._abort:
                raise AbortRequestedError('abort requested')


@dataclasses.dataclass(frozen=True)
class _Training:
    """A Train sent and not yet answered: the wait for its answer, and its arguments to send it again."""

    answer: Callable[[], int]
    train: TrainRow


class _ManualInspectionError(Exception):
    """The hole cannot go on without a person (the detail names why)."""


@dataclasses.dataclass
class _HoleProgress:
    """What the journal says about a hole in progress."""

    started: set[int] = dataclasses.field(default_factory=set)
    done: set[int] = dataclasses.field(default_factory=set)
    lost: dict[int, str] = dataclasses.field(default_factory=dict)  # done, its end unknown: why
    decided: dict[int, CutRecord] = dataclasses.field(default_factory=dict)


def _train_entry(train: TrainRow, names_before: tuple[str, ...] | None
                 ) -> dict[str, Any]:
    """A Train's row for the journal; the feature names only where they differ from the model's last."""
    model, sample_id, features, label, fit = train
    entry = {'model': model, 'sample_id': sample_id, 'values': list(features.values), 'label': label, 'fit': fit}
    return entry if features.names == names_before else {**entry, 'names': list(features.names)}


def _train_from_entry(entry: dict[str, Any], names_before: tuple[str, ...] | None
                      ) -> TrainRow:
    names = tuple(entry['names']) if 'names' in entry else names_before or ()
    features = Features(str(entry['sample_id']), names, tuple(float(v) for v in entry['values']), True)
    return int(entry['model']), str(entry['sample_id']), features, float(entry['label']), bool(entry['fit'])


class Procedure:
    """Runs a campaign: ``run`` returns when it is done, aborted or faulted (see ``outcome``)."""

    def __init__(self, config: ProcedureConfig, port: CellPort, *, control: Control | None = None,
                 journal: Journal | None = None, on_status: Callable[[Status], None] | None = None,
                 on_hole: Callable[[HoleResult], None] | None = None,
                 log: Callable[[str], None] | None = None,
                 perturbation: Callable[[int, int], float] | None = None,
                 skip_inspection: Callable[[int, int, CutRecord], bool] | None = None) -> None:
        """``perturbation(panel, hole)`` replaces P's draw, and ``skip_inspection(panel, hole, record)``
        (the record holding its prediction) the threshold rule: both for offline studies (redecide)."""
        config.check()
        self.config, self.port = config, port
        self.control = control or Control()
        self.journal = journal or Journal(None)
        self._on_status = on_status or (lambda status: None)
        self._on_hole = on_hole or (lambda hole: None)
        self._log = log or (lambda text: None)
        self._perturbation = perturbation or (lambda panel, hole: perturbation_mm(
            config.seed, panel, hole, config.sigma_p_mm, config.perturbation_limit_sigma))
        self._skip_inspection = skip_inspection or (
            lambda panel, hole, record: decision_std_mm(config, record) <= record.threshold_mm)  # NaN: not confident
        self.campaign_id = ''
        self.holes: list[tuple[int, int]] = []
        self.results: list[HoleResult] = []
        self.dataset_size = {1: 0, 2: 0}
        self.inspections = {1: 0, 2: 0}
        self.outcome = RunOutcome.IDLE
        self.fault_reason = ''
        # Wall time spent in each port call: step -> (calls, seconds).
        self.timings: dict[str, tuple[int, float]] = {}
        self._status = Status(State.IDLE)
        self._current: HoleResult | None = None  # the hole in progress
        self._training: dict[int, _Training] = {}  # each model's Train not answered yet
        self._to_train: TrainRow | None = None  # the cut's row, once decided
        self._last_trains: dict[int, TrainRow] = {}  # each model's last row

    # -- the campaign

    def run(self, campaign_id: str, holes: Sequence[tuple[int, int]], *, resume: bool = False) -> RunOutcome:
        """Machine ``holes`` ((panel, hole), in order); DONE, ABORTED or FAULT."""
        self.campaign_id, self.holes = campaign_id, [(int(p), int(h)) for p, h in holes]
        try:
            # The campaign is journaled first: an orchestrator that dies while the servers are
            # reached, or the models reset, is resumed from the top, the reset done if not journaled.
            progress: dict[tuple[int, int], _HoleProgress] = {}
            if resume:
                progress, models_reset = self._restore()
                self._hand_out_again()
            else:
                self.journal.start_new({'event': 'campaign', 'campaign_id': campaign_id, 'holes': self.holes,
                                        'config': dataclasses.asdict(self.config)})
                models_reset = False
            self._call('reach every server of the cell', self.port.prepare)
            if not models_reset:
                self._call('reset the models', self.port.reset_models)
                self.journal.append({'event': 'models_reset'})
            # Each model's last row may never have reached the gpr, or the gpr died before it saved
            # it (the orchestrator, dead too, never heard): sent again, a row held changes nothing.
            for train in self._last_trains.values():
                self._log(f'resume: the last row of model {train[0]} ({train[1]}) sent again')
                self._send_train(train)
            finished = {(r.panel, r.hole) for r in self.results}
            for panel, hole in self.holes:
                if (panel, hole) in finished:
                    continue
                result = self._hole(panel, hole, progress.get((panel, hole), _HoleProgress()), resumed=resume)
                self._finish_hole(result)
            for model in list(self._training):
                self._trained(model)
            self.outcome = RunOutcome.DONE
            self._set(State.DONE, panel=0, hole=0, cut=0)
        except AbortRequestedError:
            self.outcome = RunOutcome.ABORTED
            self._stop_safely(Verdict.ABORTED, 'aborted by the operator')
            self._set(State.ABORTED)
        except (FaultError, JournalError) as error:
            reason = error.reason if isinstance(error, FaultError) else str(error)
            self.outcome, self.fault_reason = RunOutcome.FAULT, reason
            self._log(f'FAULT: {reason}')
            self._stop_safely(Verdict.FAULT, reason)
            self._set(State.FAULT, fault_reason=reason)
        except Exception as error:  # noqa: BLE001 - a bug: left unnamed, no final state would ever come
            # The hole in progress is not journaled as faulted (the error may be the node's
            # shutdown under the worker): a resumed campaign goes on with it.
            reason = f'internal error: {type(error).__name__}: {error}'
            self.outcome, self.fault_reason = RunOutcome.FAULT, reason
            self._log(f'FAULT: {reason}\n{traceback.format_exc()}')
            self._current = None
            self._stop_safely(Verdict.FAULT, reason)
            self._set(State.FAULT, fault_reason=reason)
        self._log(f'campaign {campaign_id} {self.outcome}; wall time per step: {self.timing_text()}')
        return self.outcome

    def _restore(self) -> tuple[dict[tuple[int, int], _HoleProgress], bool]:
        """What the journal says: each hole's progress, and whether the models were reset."""
        entries = self.journal.read()
        campaigns = [e for e in entries if e['event'] == 'campaign']
        if not campaigns or campaigns[-1].get('campaign_id') != self.campaign_id:
            found = campaigns[-1].get('campaign_id') if campaigns else None
            raise FaultError(f'resume: the journal holds campaign {found!r}, not {self.campaign_id!r}')
        progress: dict[tuple[int, int], _HoleProgress] = {}
        for number, entry in enumerate(entries, start=1):
            try:
                self._restore_entry(entry, progress)
            except (KeyError, TypeError, ValueError, AttributeError) as error:  # a hand-edited or foreign line
                raise JournalError(f'resume: journal entry {number} ({entry["event"]!r}) is malformed: '
                                   f'{type(error).__name__}: {error}') from error
        self._log(f'resumed campaign {self.campaign_id}: {len(self.results)} holes done')
        # A journal written before the models_reset entry existed has cuts only after the reset.
        models_reset = any(e['event'] in ('models_reset', 'cut_start', 'hole_done') for e in entries)
        return progress, models_reset

    def _restore_entry(self, entry: dict[str, Any], progress: dict[tuple[int, int], _HoleProgress]) -> None:
        """One journal entry into the campaign's state: a finished hole, or a step of one in progress."""
        event = entry['event']
        if event == 'hole_done':
            result = HoleResult.from_dict(entry['record'])
            self.results.append(result)
            self._count(result)
        elif event in ('cut_start', 'cut_done', 'cut_decided'):
            hole = progress.setdefault((entry['panel'], entry['hole']), _HoleProgress())
            cut = int(entry['cut'])
            if event == 'cut_start':
                hole.started.add(cut)
            elif event == 'cut_done':
                hole.done.add(cut)
                if entry.get('lost'):
                    hole.lost[cut] = str(entry['lost'])
            else:
                hole.decided[cut] = CutRecord(**_nan_back(entry['outcome']))
                if 'train' in entry:
                    before = self._last_trains.get(int(entry['train']['model']))
                    train = _train_from_entry(entry['train'], before[2].names if before else None)
                    self._last_trains[train[0]] = train
        if event in ('cut_decided', 'hole_done') and 'dataset_size' in entry:
            self.dataset_size = {int(k): int(v) for k, v in entry['dataset_size'].items()}

    def _count(self, result: HoleResult) -> None:
        for cut in result.cuts:
            if cut.cut in (1, 2) and cut.inspected:
                self.inspections[cut.cut] += 1

    def _finish_hole(self, result: HoleResult) -> None:
        self._set(State.NEXT_HOLE, panel=result.panel, hole=result.hole, cut=0)
        self._record_hole(result)
        self._set(State.NEXT_HOLE)

    def _record_hole(self, result: HoleResult) -> None:
        """Count a finished hole, journal it and hand it out."""
        self.results.append(result)
        self._count(result)
        self.journal.append({'event': 'hole_done', 'panel': result.panel, 'hole': result.hole,
                             'record': result.to_dict(), 'dataset_size': self.dataset_size})
        self._on_hole(result)
        if len(self.results) % 10 == 0:
            self._log(f'{len(self.results)} holes; wall time per step: {self.timing_text()}')

    def _hand_out_again(self) -> None:
        """Hand out the journal's finished holes again, so that every one reaches a bag.

        One journaled by an orchestrator that died before it published it, or published while no
        recorder listened (the recorder down, and the latched history gone with the orchestrator),
        would be in none; the reports keep one record per hole. The last ``HANDED_OUT_AGAIN``: as
        many as the records topic keeps for a late reader (older ones reached the recorders then).
        """
        again = self.results[-HANDED_OUT_AGAIN:]
        if again:
            self._log(f'resume: the records of the last {len(again)} finished holes handed out again')
        for result in again:
            self._on_hole(result)

    def _stop_safely(self, verdict: Verdict, detail: str) -> None:
        """Leave the cell safe; the hole in progress (if any) is recorded with ``verdict``."""
        if self._training:  # sent, so the gpr learns them all the same; their answers are not awaited
            self._log(f'stopping before the answer of the Train of model(s) {sorted(self._training)}')
            self._training.clear()
        try:
            self.port.make_safe()
        except (StepError, AbortRequestedError) as error:
            self._log(f'could not leave the cell safe: {error}')
        result, self._current = self._current, None
        if result is not None:
            result.verdict, result.verdict_detail = verdict, detail
            try:
                self._record_hole(result)
            except JournalError as error:  # the campaign is stopping: hand the record out all the same
                self._log(str(error))
                self._on_hole(result)

    # -- states and calls

    def _set(self, state: State, **changes: Any) -> None:
        fields = dataclasses.asdict(self._status) | changes
        fields.update(state=state, campaign_id=self.campaign_id, holes_done=len(self.results),
                      holes_total=len(self.holes), inspections_model1=self.inspections[1],
                      inspections_model2=self.inspections[2])
        self._status = Status(**fields)
        self._on_status(self._status)

    def _enter(self, state: State, **changes: Any) -> None:
        """A state boundary: honour pause and abort, then enter ``state``."""
        if self.control.abort_requested:
            raise AbortRequestedError('abort requested')
        if self.control.pause_requested:
            resume_to = self._status
            self._set(State.PAUSED)
            self.control.wait_while_paused()
            self._set(resume_to.state)
        self._set(state, **changes)

    def _call(self, what: str, function: Callable[..., Any], *args: Any, retries: int | None = None) -> Any:
        """``function(*args)``, retrying retryable failures; FaultError naming ``what`` when they persist."""
        retries = self.config.retries if retries is None else retries
        for attempt in range(retries + 1):
            began = time.monotonic()
            try:
                return function(*args)
            except StepError as error:
                if not error.retryable or attempt == retries:
                    tries = f' after {attempt + 1} attempts' if attempt else ''
                    raise FaultError(f'{what}{tries}: {error}') from error
                self._log(f'{what}: {error}; retrying')
                if self.control.abort_requested:
                    raise AbortRequestedError('abort requested') from error
                time.sleep(self.config.retry_delay_s * (attempt + 1))
            finally:
                self._account(getattr(function, '__name__', what), began)
        raise AssertionError('not reached')

    def _account(self, step: str, began: float) -> None:
        count, total = self.timings.get(step, (0, 0.0))
        self.timings[step] = (count + 1, total + time.monotonic() - began)

    def timing_text(self) -> str:
        """Where the wall time went: calls, count, total and mean per step, the slowest first."""
        rows = sorted(self.timings.items(), key=lambda item: -item[1][1])
        return ', '.join(f'{step} {count}x {total:.1f} s ({1000 * total / count:.0f} ms)'
                         for step, (count, total) in rows)

    # -- one hole

    def _hole(self, panel: int, hole: int, progress: _HoleProgress, *, resumed: bool) -> HoleResult:
        config = self.config
        perturbation = self._perturbation(panel, hole)
        result = HoleResult(self.campaign_id, panel, hole, perturbation, tolerance_mm=config.delta_mm)
        self._current = result
        try:
            self._enter(State.MOVE_TO_HOLE, panel=panel, hole=hole, cut=0)
            if progress.started:
                self._log(f'panel {panel} hole {hole}: resuming after cuts {sorted(progress.started)}')
                self._call('release the panel', self.port.clamp, False)
                self._call('pivot to the tool', self.port.pivot, False)
            self._call(f'move to panel {panel} hole {hole}', self.port.move_to_hole, panel, hole)

            first = self._cut(result, progress, 1, config.d1_mm + perturbation, config.d1_mm, model=1)
            self._enter(State.CORRECT_TARGET, cut=2)
            # An interrupted cut 1 says nothing of the systematic error: it is taken as none (E1 = P).
            error1 = first.target_mm - first.nominal_mm if first.interrupted else first.error_mm
            target2 = config.d2_mm - error1 + perturbation
            second = self._cut(result, progress, 2, target2, config.d2_mm, model=2)
            self._enter(State.TOLERANCE_CHECK)
            final = second
            if second.error_mm < -config.delta_mm and config.third_cut:
                self._enter(State.THIRD_CUT, cut=3)
                result.third_cut = True
                # An interrupted cut 2 is finished by cutting to its own target again.
                target3 = second.target_mm - (0.0 if second.interrupted else second.error_mm)
                final = self._cut(result, progress, 3, target3, config.d2_mm, model=0)
            result.final_error_mm, result.final_error_estimated = final.error_mm, final.error_estimated
            if abs(final.error_mm) <= config.delta_mm:
                result.verdict = Verdict.IN_TOLERANCE
            elif final.error_mm > 0:
                result.verdict = Verdict.OUT_OF_TOLERANCE_DEEP
            else:
                result.verdict = Verdict.OUT_OF_TOLERANCE_SHALLOW
            result.verdict_detail = f'E{final.cut} = {final.error_mm:+.3f} mm' + (
                ' (estimated)' if final.error_estimated else ' (measured)')
            if result.verdict == Verdict.OUT_OF_TOLERANCE_SHALLOW and final.interrupted:
                # Its last cut was lost (the drive or the orchestrator died in it) and is never
                # repeated blind: the measured, still shallow hole is left for rework by hand.
                result.verdict = Verdict.MANUAL_INSPECTION
                result.verdict_detail = f'shallow after an interrupted cut {final.cut} ({result.verdict_detail})'
                self._log(f'panel {panel} hole {hole}: manual inspection: {result.verdict_detail}')
        except _ManualInspectionError as reason:
            result.verdict, result.verdict_detail = Verdict.MANUAL_INSPECTION, str(reason)
            self._log(f'panel {panel} hole {hole}: manual inspection: {reason}')
            self._call('release the panel', self.port.clamp, False)
        self._current = None
        return result

    def _cut(self, result: HoleResult, progress: _HoleProgress, n: int, target_mm: float, nominal_mm: float,
             *, model: int) -> CutRecord:
        """Cut n to ``target_mm`` and decide its error (model 0: no model, always measured)."""
        if n in progress.decided:
            result.cuts.append(progress.decided[n])
            return progress.decided[n]
        rid = record_id(self.campaign_id, result.panel, result.hole, n)
        record = CutRecord(cut=n, target_mm=target_mm, nominal_mm=nominal_mm, record_id=rid)
        result.cuts.append(record)
        lost: str | None = None
        if n in progress.started and n not in progress.done:
            # The tool may have gone in: the cut is never repeated; the camera says how deep it got.
            lost = f'cut {n} was under way when the orchestrator restarted: its end is unknown, it is not repeated'
            self._log(f'{rid}: {lost}')
            self.journal.append({'event': 'cut_done', 'panel': result.panel, 'hole': result.hole, 'cut': n,
                                 'lost': lost})
        elif n not in progress.done:
            lost = self._machine(result, record)
        else:  # done before the restart; the journal says whether the drive died in it
            lost = progress.lost.get(n)
        features = self._features(rid, lost, done_before=n in progress.done)
        record.features_valid, record.interrupted = features.valid, lost is not None
        if not features.valid:
            self._log(f'{rid}: signals not valid ({"; ".join(features.issues)}): inspected, not learnt')
        if self._confident(record, features, model):
            record.error_mm, record.error_estimated = record.predicted_depth_mm - nominal_mm, True
            if self.config.scored:
                self._enter(State.INSPECT)
                # Repeated as a learning inspection is: under the paper's protocol it corrects cut 2.
                evaluation = self._inspect(rid, attempts=1 + self.config.inspection_retries, evaluation=True)
                record.evaluated = evaluation.valid
                record.evaluation_depth_mm = evaluation.depth_mm if evaluation.valid else math.nan
                if evaluation.valid and self.config.protocol == 'paper':  # the measured error corrects
                    record.error_mm, record.error_estimated = evaluation.depth_mm - nominal_mm, False
        else:
            self._measure_and_learn(record, features, model)
        train, self._to_train = self._to_train, None
        # The row goes into the journal before it goes to the gpr: an orchestrator that dies
        # between the two, or whose gpr dies before it saved the row, sends it again on resume.
        self.journal.append({'event': 'cut_decided', 'panel': result.panel, 'hole': result.hole, 'cut': n,
                             'outcome': _finite(dataclasses.asdict(record)), 'dataset_size': self.dataset_size,
                             **({'train': self._journaled_train(train)} if train else {})})
        if train:
            self._send_train(train)
        return record

    def _features(self, rid: str, lost: str | None, *, done_before: bool) -> Features:
        """FEATURES: the cut's features, or invalid ones saying why they cannot be learnt."""
        if done_before:  # cut before a restart: its features went out while nobody listened
            return Features(rid, (), (), False, ('features lost in a restart',))
        if lost is not None:
            return Features(rid, (), (), False, (lost,))
        self._enter(State.FEATURES)
        began = time.monotonic()
        try:
            return self.port.features(rid)
        except StepError as error:  # the extractor is late or down: the cut is inspected instead
            return Features(rid, (), (), False, (str(error),))
        finally:
            self._account('features', began)

    def _machine(self, result: HoleResult, record: CutRecord) -> str | None:
        """CLAMP, CUT, UNCLAMP; the journal says a cut started before it does.

        Returns None, or why the cut's end is unknown (the drive died during it: the hole is then
        measured, never cut again by this cut, and its signals are not learnt).
        """
        config, n = self.config, record.cut
        if not (config.min_target_mm <= record.target_mm <= config.max_target_mm):
            raise _ManualInspectionError(
                f'cut {n} target {record.target_mm:.3f} mm is outside [{config.min_target_mm}, '
                f'{config.max_target_mm}] mm')
        self._enter(State.CLAMP, cut=n)
        self._call('clamp the panel', self.port.clamp, True)
        self._enter(State.CUT)
        place = {'panel': result.panel, 'hole': result.hole, 'cut': n}
        self.journal.append({'event': 'cut_start', **place, 'target_mm': record.target_mm,
                             'record_id': record.record_id})
        lost = None
        try:
            self._call(f'cut {n}', self.port.cut, record.record_id, result.panel, result.hole, n, record.target_mm)
        except FaultError as error:
            if not isinstance(error.__cause__, CutLostError):
                raise
            lost = f'the end of cut {n} is unknown (its drive died, or it was sent again): {error.__cause__.reason}'
            self._log(f'{record.record_id}: {lost}')
        self.journal.append({'event': 'cut_done', **place, **({'lost': lost} if lost else {})})
        self._enter(State.UNCLAMP)
        self._call('release the panel', self.port.clamp, False,
                   retries=config.retries_after_a_lost_cut if lost else None)
        return lost

    def _confident(self, record: CutRecord, features: Features, model: int) -> bool:
        """PREDICT (table 2 line 15-16): True when the model is sure enough to skip the inspection."""
        if not model:
            return False
        self._trained(model)  # the prediction comes from the fit of every label so far
        record.threshold_mm = self.config.theta_mm(model)
        record.dataset_size = self.dataset_size[model]
        if self.dataset_size[model] < self.config.initial_dataset_size or not features.valid:
            return False
        self._enter(State.PREDICT)
        prediction = self._call(f'predict with model {model}', self.port.predict, model, features)
        record.predicted = True
        record.predicted_depth_mm = prediction.mean_mm + (record.target_mm if self.config.model_target == 'offset'
                                                          else 0.0)
        record.predicted_std_f_mm = prediction.std_f_mm
        record.predicted_std_y_mm = prediction.std_y_mm
        record.dataset_size = prediction.dataset_size
        assert self._current is not None
        return self._skip_inspection(self._current.panel, self._current.hole, record)

    def _measure_and_learn(self, record: CutRecord, features: Features, model: int) -> None:
        """INSPECT and LEARN (table 2 lines 5-6 and 17-18)."""
        self._enter(State.INSPECT)
        measurement = self._inspect(record.record_id, attempts=1 + self.config.inspection_retries,
                                    evaluation=False)
        record.inspected = True
        record.inspection_valid = measurement.valid
        if not measurement.valid:
            raise _ManualInspectionError(f'cut {record.cut}: no valid inspection ({measurement.reason})')
        record.measured_depth_mm = measurement.depth_mm
        record.evaluated, record.evaluation_depth_mm = True, measurement.depth_mm
        record.error_mm = measurement.depth_mm - record.nominal_mm
        if model and features.valid:
            self._enter(State.LEARN)
            self._trained(model)
            fit = self.dataset_size[model] + 1 >= self.config.initial_dataset_size
            label = measurement.depth_mm - (record.target_mm if self.config.model_target == 'offset' else 0.0)
            # Sent once the decision is journaled with it (see _cut).
            self._to_train = (model, record.record_id, features, label, fit)
            self.dataset_size[model] += 1
            record.added_to_dataset = True

    def _journaled_train(self, train: TrainRow) -> dict[str, Any]:
        before = self._last_trains.get(train[0])
        self._last_trains[train[0]] = train
        return _train_entry(train, before[2].names if before else None)

    def _send_train(self, train: TrainRow) -> None:
        """Send a Train; the cell moves on while the model fits, its answer awaited when it is next used."""
        model = train[0]
        answer = self._call(f'train model {model}', self.port.train, *train)
        self._training[model] = _Training(answer, train)

    def _trained(self, model: int) -> None:
        """Wait for the answer of the model's Train in flight, if any (sent again if it was lost)."""
        training = self._training.pop(model, None)
        if training is None:
            return
        began = time.monotonic()
        try:
            size = training.answer()
        except StepError as error:
            if not error.retryable:
                raise FaultError(f'train model {model}: {error}') from error
            self._log(f'train model {model}: {error}; retrying')

            def train(*args: Any) -> int:  # sent again and answered: a Train of rows held changes nothing
                return self.port.train(*args)()
            size = self._call(f'train model {model}', train, *training.train)
        finally:
            self._account('train_answer', began)
        if size != self.dataset_size[model]:
            self._log(f'model {model} holds {size} rows where {self.dataset_size[model]} were counted')
            self.dataset_size[model] = size

    def _inspect(self, record_id: str, *, attempts: int, evaluation: bool) -> Measurement:
        """Pivot to the camera, measure (repeating an invalid one), pivot back."""
        self._call('pivot to the camera', self.port.pivot, True)
        measurement = Measurement(False, reason='not measured')
        for attempt in range(attempts):
            measurement = self._call('inspect', self.port.inspect,
                                     capture_id(record_id, attempt=attempt, evaluation=evaluation))
            if measurement.valid and math.isfinite(measurement.depth_mm):
                break
            self._log(f'{record_id}: invalid inspection ({measurement.reason})')
            measurement = Measurement(False, reason=measurement.reason or 'not a finite depth')
        self._call('pivot to the tool', self.port.pivot, False)
        return measurement
