"""orchestrator: runs the two-step active-learning procedure (paper table 2) on the cell.

Interfaces (relative to the node's namespace):

- ``~/state`` (cell_msgs/CellState, latched, on every change) and ``~/hole_records``
  (cell_msgs/HoleRecord, reliable, one per finished hole); ``/diagnostics`` once a wall second
  and before a final state (the step totals of the report);
- services ``~/start`` (cell_msgs/StartCampaign), ``~/pause``, ``~/resume`` and ``~/abort``
  (std_srvs/Trigger);
- clients of ``master_robot/move_to_hole``, ``slave_robot/move_to_hole``, ``master_robot/clamp``,
  ``master_robot/set_pivot``, ``spindle_drive/countersink``, ``inspector/inspect`` (actions) and
  ``gpr/predict``, ``gpr/train``, ``gpr/reset`` (services); a subscription to
  ``feature_extractor/features``. It never reads the simulator's ``sim/`` topics.

The procedure (orchestrator.procedure) runs in a worker thread and calls the cell through
``RosCellPort``, whose calls block with a deadline (wall time) while the node's executor spins;
goals are sent from the executor's thread (cell_common.calls). Start refuses while a campaign
runs; Pause holds at the next state boundary; Abort cancels what runs and leaves the cell safe.

One module (about 520 lines): the node and its port (``RosCellPort``) are one adapter; the port
calls the node's clients, timeouts and feature cache, and the node owns the port's lifetime.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from cell_msgs.action import Clamp, Countersink, Inspect, MoveToHole, SetPivot
from cell_msgs.msg import CellState, CutFeatures, CutOutcome, HoleRecord
from cell_msgs.srv import GprPredict, GprReset, GprTrain, StartCampaign
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from std_srvs.srv import Trigger

from cell_common.calls import BlockingCalls, CallInterruptedError, PeerLostError
from cell_common.errors import GraphTimeoutError
from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_common.qos import HOLE_RECORD_QOS, LATCHED_QOS, RECORD_QOS
from orchestrator.errors import AbortRequestedError, CutLostError, StepError
from orchestrator.journal import Journal
from orchestrator.procedure import (
    DECISION_STDS,
    FINAL_STATES,
    HOLES_PER_PANEL,
    MODEL_TARGETS,
    PAPER,
    PROTOCOLS,
    Control,
    Features,
    HoleResult,
    Measurement,
    Prediction,
    Procedure,
    ProcedureConfig,
    RunOutcome,
    State,
    Status,
)

MODEL_NAMES = {1: 'model1', 2: 'model2'}
# Feature vectors kept for cuts whose features arrived before the procedure asked for them.
FEATURES_KEPT = 64

# (name, description, low, high): the procedure's parameters, mm unless stated; their defaults are
# ProcedureConfig's, the paper's.
PROCEDURE_PARAMETERS = (
    ('d1_mm', 'Nominal depth D1 of the first cut, mm.', 0.5, 4.0),
    ('d2_mm', 'Nominal final depth D2, mm.', 0.5, 4.0),
    ('sigma_p_mm', 'Standard deviation of the perturbation P, mm.', 0.0, 1.0),
    ('perturbation_limit_sigma', 'P is redrawn beyond this many sigma_p (0: never).', 0.0, 10.0),
    ('theta1_mm', 'Uncertainty threshold of Model 1 on the decision std (decision_std), mm.', 0.0, 10.0),
    ('theta2_mm', 'Uncertainty threshold of Model 2 on the decision std (decision_std), mm.', 0.0, 10.0),
    ('delta_mm', 'Depth tolerance delta of the final depth, mm.', 0.01, 1.0),
    ('min_target_mm', 'Shallowest target the orchestrator sends, mm.', 0.0, 10.0),
    ('max_target_mm', 'Deepest target the orchestrator sends, mm.', 0.1, 10.0),
)
# (name, default, description, low, high): where the holes are, for the records, mm.
PITCH_PARAMETERS = (
    ('pitch_x_mm', 25.0, 'Hole spacing along x on the panel (for the records), mm.', 0.1, 1000.0),
    ('pitch_y_mm', 45.0, 'Hole spacing along y on the panel (for the records), mm.', 0.1, 1000.0),
)
# (name, default, description): wall-time bounds of the calls, s.
TIMEOUT_PARAMETERS = (
    ('prepare_timeout_s', 120.0, 'Longest wait for every server to answer before a campaign, s (wall).'),
    ('move_timeout_s', 120.0, 'Longest wait for a robot move, s (wall).'),
    ('clamp_timeout_s', 60.0, 'Longest wait for a clamp, release or pivot, s (wall).'),
    ('cut_timeout_s', 120.0, 'Longest wait for a cut, s (wall).'),
    ('features_timeout_s', 30.0, "Longest wait for a cut's features after the cut, s (wall)."),
    ('inspect_timeout_s', 60.0, 'Longest wait for an inspection, s (wall).'),
    ('gpr_timeout_s', 120.0, 'Longest wait for a GPR train, predict or reset, s (wall).'),
)


# After a peer's restart: time for its first latched status to reach the others, s.
RESTART_SETTLE_S = 1.0
# Longest wait for a campaign's worker to return once its final state is set, s (wall).
FINISHING_S = 10.0
# Longest wait, before the final state goes out, for every reader to acknowledge the hole records, s.
RECORDS_ACKED_WAIT_S = 5.0


class RosCellPort:
    """The cell through its ROS interfaces, for the procedure's worker thread (see CellPort)."""

    def __init__(self, node: Orchestrator, calls: BlockingCalls, control: Control) -> None:
        self.node, self.calls, self.control = node, calls, control
        self._cut_handle: Any = None

    def _timeout(self, name: str) -> float:
        return float(self.node.get_parameter(name).value)

    def _action(self, step: str, action_type: Any, name: str, goal: Any, timeout: str) -> Any:
        """Run a goal to its end; a refusal or absence before it started is retryable."""
        return self._result(step, action_type, name, self._send(step, action_type, name, goal, timeout), timeout)

    def _send(self, step: str, action_type: Any, name: str, goal: Any, timeout: str) -> Any:
        """Send a goal; its accepted handle (for ``_result``)."""
        try:
            return self.calls.send_goal(action_type, name, goal, self._timeout(timeout),
                                        interrupted=lambda: self.control.abort_requested)
        except CallInterruptedError as error:
            raise AbortRequestedError(str(error)) from error
        except GraphTimeoutError as error:
            raise StepError(step, str(error), retryable=True) from error

    def _result(self, step: str, action_type: Any, name: str, handle: Any, timeout: str) -> Any:
        """Wait for an accepted goal's result; canceled by an abort or when it runs out of time."""
        if action_type is Countersink:
            self._cut_handle = handle
        try:
            return self.calls.action_result(handle, self._timeout(timeout),
                                            interrupted=lambda: self.control.abort_requested)
        except CallInterruptedError as error:
            self._cancel(handle)
            raise AbortRequestedError(f'{step}: canceled by the abort') from error
        except PeerLostError as error:
            if action_type is Countersink:
                # The panel is released next, which the master refuses while the drive it last
                # heard of was cutting: wait (bounded) for the new drive and its first status.
                back = self.calls.wait_for_action_server(Countersink, name, self._timeout(timeout))
                time.sleep(RESTART_SETTLE_S)
                raise CutLostError(f'{error}' + ('' if back else '; the drive is not back')) from error
            raise StepError(step, f'{error}; trying again once it is back', retryable=True) from error
        except GraphTimeoutError as error:
            # A goal that ran out of time was canceled; moves, clamps and pivots can be repeated.
            raise StepError(step, str(error), retryable=action_type is not Countersink) from error
        finally:
            self._cut_handle = None

    def _cancel(self, handle: Any) -> None:
        """Cancel a goal and wait (bounded) until the server has finished it."""
        try:
            self.calls.cancel_goal(handle, 10.0)
            self.calls.action_result(handle, 30.0)
        except GraphTimeoutError as error:
            self.node.get_logger().error(f'a canceled goal did not end: {error}')

    @staticmethod
    def _check(step: str, result: Any, codes: type, retryable: tuple[int, ...] = ()) -> None:
        """StepError naming the result's code unless it succeeded; ``retryable``: codes of a refusal
        before anything moved, which a later attempt can pass."""
        if not result.success:
            names = {getattr(codes, k): k for k in dir(codes) if k.isupper() and isinstance(getattr(codes, k), int)}
            code = names.get(result.code, str(result.code))
            raise StepError(step, f'{code}: {result.message}', retryable=result.code in retryable)

    def prepare(self) -> None:
        """Reach every server once with a harmless request, repeated until it is answered.

        A new client's first request can go unanswered while discovery is still under way (the
        server then logs "failed to send response"): each of these is refused or does nothing, so
        it can be sent again safely, and the campaign's real requests find matched clients.
        """
        deadline = time.monotonic() + self._timeout('prepare_timeout_s')
        harmless: list[tuple[str, Any, str, Any]] = [
            ('action', MoveToHole, 'slave_robot/move_to_hole', MoveToHole.Goal(panel=0, hole=0)),
            ('action', MoveToHole, 'master_robot/move_to_hole', MoveToHole.Goal(panel=0, hole=0)),
            ('action', Clamp, 'master_robot/clamp', Clamp.Goal(clamp=False)),
            ('action', SetPivot, 'master_robot/set_pivot', SetPivot.Goal(position=SetPivot.Goal.TOOL)),
            ('action', Countersink, 'spindle_drive/countersink', Countersink.Goal(target_depth_mm=0.0)),
            ('action', Inspect, 'inspector/inspect', Inspect.Goal(record_id='prepare', timeout_s=5.0)),
            ('service', GprPredict, 'gpr/predict', GprPredict.Request(model_name='-')),
            ('service', GprTrain, 'gpr/train', GprTrain.Request(model_name='-')),
            ('service', GprReset, 'gpr/reset', GprReset.Request(model_name='-')),
        ]
        self.calls.make_clients([(i, n) for kind, i, n, _ in harmless if kind == 'service'],
                                [(i, n) for kind, i, n, _ in harmless if kind == 'action'],
                                min(10.0, max(deadline - time.monotonic(), 0.1)))
        for kind, interface, name, request in harmless:
            while True:
                attempt_s = min(10.0, max(deadline - time.monotonic(), 0.1))
                try:
                    if kind == 'action':
                        self.calls.run_action(interface, name, request, attempt_s,
                                              interrupted=lambda: self.control.abort_requested)
                    else:  # an answer lost to discovery is asked for again after 1 s, not 10
                        self.calls.call(interface, name, request, attempt_s, resend_after_s=1.0,
                                        interrupted=lambda: self.control.abort_requested)
                    break
                except CallInterruptedError as error:
                    raise AbortRequestedError(str(error)) from error
                except GraphTimeoutError as error:
                    if time.monotonic() >= deadline:
                        raise StepError('prepare', f'{name}: {error}', retryable=False) from error
                    self.node.get_logger().info(f'{name} did not answer yet ({error}); again')

    def move_to_hole(self, panel: int, hole: int) -> None:
        # Both robots travel at once, as a cell's do: neither move waits on the other (the clamp
        # checks that the slave is in contact). A goal still running when the other fails is canceled.
        sent: list[tuple[str, Any]] = []
        try:
            for robot, contact in (('slave_robot', True), ('master_robot', False)):
                sent.append((robot, self._send(f'{robot} move', MoveToHole, f'{robot}/move_to_hole',
                                               MoveToHole.Goal(panel=panel, hole=hole, contact=contact),
                                               'move_timeout_s')))
            results: list[tuple[str, Any]] = []
            while sent:  # a goal whose wait failed was canceled there, if it still ran
                robot, handle = sent.pop(0)
                results.append((robot, self._result(f'{robot} move', MoveToHole, f'{robot}/move_to_hole', handle,
                                                    'move_timeout_s')))
        finally:
            for _, handle in sent:
                self._cancel(handle)
        for robot, result in results:
            self._check(f'{robot} move', result, MoveToHole.Result, (MoveToHole.Result.BUSY, MoveToHole.Result.CLAMPED))

    def clamp(self, clamped: bool) -> None:
        step = 'clamp' if clamped else 'release'
        result = self._action(step, Clamp, 'master_robot/clamp', Clamp.Goal(clamp=clamped), 'clamp_timeout_s')
        self._check(step, result, Clamp.Result, (Clamp.Result.BUSY, Clamp.Result.CUT_RUNNING,
                                                 Clamp.Result.SLAVE_NOT_IN_CONTACT, Clamp.Result.PIVOT_NOT_IN_TOOL))

    def pivot(self, camera: bool) -> None:
        position = SetPivot.Goal.CAMERA if camera else SetPivot.Goal.TOOL
        result = self._action('pivot', SetPivot, 'master_robot/set_pivot', SetPivot.Goal(position=position),
                              'clamp_timeout_s')
        self._check('pivot', result, SetPivot.Result, (SetPivot.Result.CUT_RUNNING, SetPivot.Result.CLAMPED))

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        goal = Countersink.Goal(record_id=record_id, panel=panel, hole=hole, cut=cut, target_depth_mm=target_mm)
        result = self._action('cut', Countersink, 'spindle_drive/countersink', goal, 'cut_timeout_s')
        # The interlocks refuse before the tool moves; they judge from the robots' latest status,
        # which can trail the robots by a moment (seen: ROBOTS_MOVING right after the clamp, and
        # WRONG_HOLE from a respawned slave's status not yet heard of).
        codes = Countersink.Result
        if result.code == codes.ALREADY_CUT:  # a goal sent again, whose first went in before its drive died
            raise CutLostError(f'ALREADY_CUT: {result.message}')
        self._check('cut', result, codes, (codes.NOT_CLAMPED, codes.SLAVE_NOT_IN_CONTACT, codes.PIVOT_NOT_IN_TOOL,
                                           codes.ROBOTS_MOVING, codes.CUT_RUNNING, codes.WRONG_HOLE))

    def features(self, record_id: str) -> Features:
        message = self.node.wait_features(record_id, self._timeout('features_timeout_s'))
        if message is None:
            raise StepError('features', f'no features of {record_id} within '
                                        f'{self._timeout("features_timeout_s"):g} s')
        return Features(message.record_id, tuple(message.names), tuple(message.values), message.signal_valid,
                        tuple(message.quality_issues))

    def inspect(self, capture_id: str) -> Measurement:
        result = self._action('inspect', Inspect, 'inspector/inspect', Inspect.Goal(record_id=capture_id),
                              'inspect_timeout_s')
        measurement = result.measurement
        if not result.success or not measurement.valid:
            return Measurement(False, reason=measurement.reason or result.message)
        return Measurement(True, float(measurement.depth_mm))

    def _gpr(self, step: str, service_type: Any, name: str, request: Any, *, retryable: bool) -> Callable[[], Any]:
        """Send a GPR request now; the returned function waits for its (successful) response."""
        with self._gpr_errors(step):
            wait = self.calls.send(service_type, name, request, self._timeout('gpr_timeout_s'),
                                   interrupted=lambda: self.control.abort_requested)

        def answer() -> Any:
            with self._gpr_errors(step):
                response = wait()
            if not response.success:
                raise StepError(step, response.message, retryable=retryable)
            return response
        return answer

    @staticmethod
    @contextlib.contextmanager
    def _gpr_errors(step: str) -> Iterator[None]:
        try:
            yield
        except CallInterruptedError as error:
            raise AbortRequestedError(str(error)) from error
        except GraphTimeoutError as error:
            raise StepError(step, str(error), retryable=True) from error

    def predict(self, model: int, features: Features) -> Prediction:
        request = GprPredict.Request(model_name=MODEL_NAMES[model], num_features=len(features.values),
                                     features=list(features.values), feature_names=list(features.names))
        response = self._gpr('predict', GprPredict, 'gpr/predict', request, retryable=True)()
        return Prediction(float(response.mean[0]), float(response.std_f[0]), float(response.std_y[0]),
                          int(response.dataset_size))

    def train(self, model: int, sample_id: str, features: Features, depth_mm: float, fit: bool) -> Callable[[], int]:
        request = GprTrain.Request(model_name=MODEL_NAMES[model], sample_ids=[sample_id],
                                   num_features=len(features.values), features=list(features.values),
                                   targets=[depth_mm], feature_names=list(features.names), defer_fit=not fit)
        answer = self._gpr('train', GprTrain, 'gpr/train', request, retryable=False)
        return lambda: int(answer().dataset_size)

    def reset_models(self) -> None:
        for name in MODEL_NAMES.values():
            self._gpr('reset', GprReset, 'gpr/reset', GprReset.Request(model_name=name), retryable=True)()

    def make_safe(self) -> None:
        """Spindle home (a running cut canceled), pressure foot released, pivot at the tool."""
        if self._cut_handle is not None:
            self._cancel(self._cut_handle)
        for step, action_type, name, goal in (
                ('release', Clamp, 'master_robot/clamp', Clamp.Goal(clamp=False)),
                ('pivot', SetPivot, 'master_robot/set_pivot', SetPivot.Goal(position=SetPivot.Goal.TOOL))):
            try:
                result = self.calls.run_action(action_type, name, goal, self._timeout('clamp_timeout_s'))
                if not result.success:
                    self.node.get_logger().warning(f'leaving the cell safe: {step}: {result.message}')
            except GraphTimeoutError as error:
                self.node.get_logger().error(f'leaving the cell safe: {step}: {error}')


class Orchestrator(Node):
    """The cell controller of the two-step procedure."""

    def __init__(self) -> None:
        super().__init__('orchestrator')
        for name, description, low, high in PROCEDURE_PARAMETERS:
            self.declare_parameter(name, float(getattr(PAPER, name)), descriptor(description, (low, high)))
        for name, default, description, low, high in PITCH_PARAMETERS:
            self.declare_parameter(name, default, descriptor(description, (low, high)))
        for name, default, description in TIMEOUT_PARAMETERS:
            self.declare_parameter(name, default, descriptor(description, (0.1, 3600.0)))
        integers = (
            ('initial_dataset_size', PAPER.initial_dataset_size,
             'Cuts inspected for every model before it starts predicting.', 2, 100000),
            ('seed', PAPER.seed, 'Seed of the perturbations P (per panel and hole).', 0, 2**31 - 1),
            ('first_panel', 1, 'First panel of a campaign whose Start names none.', 1, 1000),
            ('last_panel', 7, 'Last panel of a campaign whose Start names none.', 1, 1000),
            ('holes_per_panel', HOLES_PER_PANEL, 'Holes per panel.', 1, 10000),
            ('columns', 11, 'Hole columns per panel (holes are numbered row by row).', 1, 10000),
            ('retries', PAPER.retries, 'Retries of a call that failed without effect before the campaign faults.',
             0, 20),
        )
        for name, default, description, low, high in integers:
            self.declare_parameter(name, default, descriptor(description, (low, high), integer=True))
        strings = (
            ('protocol', PAPER.protocol,
             f'What becomes of the cuts the procedure does not inspect ({", ".join(PROTOCOLS)}): '
             'paper = measured all the same, the measured E1 corrects cut 2, only scoring otherwise; '
             'closed-loop = the predicted error corrects, measured for scoring; production = not measured.'),
            ('model_target', PAPER.model_target,
             f'What the models learn ({", ".join(MODEL_TARGETS)}): the depth of the cut, '
             'mm, or its offset from the commanded target.'),
            ('decision_std', PAPER.decision_std,
             f'The predictive std compared with theta ({", ".join(DECISION_STDS)}): '
             'y = of a new measurement, f = of the latent function.'),
        )
        for name, text, description in strings:
            self.declare_parameter(name, text, descriptor(description))
        self.declare_parameter('third_cut', PAPER.third_cut,
                               descriptor('Offer a third cut to a hole shallow by more than delta.'))
        self.declare_parameter('journal_path', '', descriptor(
            'File of the campaign journal, written before each cut (empty: $ROS_HOME/cell_orchestrator/journal.jsonl).',
            read_only=True))

        self._lock = threading.Lock()
        self._features: OrderedDict[str, CutFeatures] = OrderedDict()
        self._features_arrived = threading.Condition(self._lock)
        self._status = Status(State.IDLE)
        self._control = Control()
        self._worker: threading.Thread | None = None
        self._procedure: Procedure | None = None
        self._calls: BlockingCalls | None = None
        self._late_features = 0

        self._state_publisher = self.create_publisher(CellState, '~/state', LATCHED_QOS)
        self._hole_records = self.create_publisher(HoleRecord, '~/hole_records', HOLE_RECORD_QOS)
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(CutFeatures, 'feature_extractor/features', self._on_features, RECORD_QOS)
        self.create_service(StartCampaign, '~/start', self._on_start)
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)
        self.create_service(Trigger, '~/abort', self._on_abort)
        self._publish_status(self._status)
        # Once a wall second, whatever the real-time factor.
        self.create_timer(1.0, self._publish_diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # -- features

    def _on_features(self, features: CutFeatures) -> None:
        with self._lock:
            self._features[features.record_id] = features
            while len(self._features) > FEATURES_KEPT:
                self._features.popitem(last=False)
            self._features_arrived.notify_all()

    def wait_features(self, record_id: str, timeout_s: float) -> CutFeatures | None:
        deadline = time.monotonic() + timeout_s
        with self._lock:
            while record_id not in self._features:
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._control.abort_requested:
                    self._late_features += 1
                    return None
                self._features_arrived.wait(min(remaining, 0.1))
            return self._features.pop(record_id)

    # -- state and records

    def _publish_status(self, status: Status) -> None:
        self._status = status
        if status.state in FINAL_STATES:
            # The final step totals go out before the final state that ends a `cell run`, not up
            # to a second later with the timer's next reading, which the stopped graph would miss.
            self._publish_diagnostics()
            # And every reader (the recorder) has every hole record before it: `cell run` stops the
            # graph on this state, and a recorder's last drain writes only what has reached it.
            if not self._hole_records.wait_for_all_acked(Duration(seconds=RECORDS_ACKED_WAIT_S)):
                self.get_logger().warning(f'a reader of the hole records has not acknowledged them all within '
                                          f'{RECORDS_ACKED_WAIT_S:g} s')
        message = CellState(
            state=int(status.state), state_name=status.state.name, campaign_id=status.campaign_id,
            panel=status.panel, hole=status.hole, cut=status.cut, holes_done=status.holes_done,
            holes_total=status.holes_total, inspections_model1=status.inspections_model1,
            inspections_model2=status.inspections_model2, fault_reason=status.fault_reason)
        message.header.stamp = self.get_clock().now().to_msg()
        self._state_publisher.publish(message)

    def _publish_hole(self, result: HoleResult) -> None:
        columns = int(self.get_parameter('columns').value)
        row, column = divmod(result.hole - 1, columns)
        message = HoleRecord(
            campaign_id=result.campaign_id, panel=result.panel, hole=result.hole,
            x_mm=column * float(self.get_parameter('pitch_x_mm').value),
            y_mm=row * float(self.get_parameter('pitch_y_mm').value),
            perturbation_mm=result.perturbation_mm, third_cut=result.third_cut,
            final_error_mm=result.final_error_mm, final_error_estimated=result.final_error_estimated,
            tolerance_mm=result.tolerance_mm, verdict=int(result.verdict), verdict_detail=result.verdict_detail)
        message.cuts = [CutOutcome(**vars(cut)) for cut in result.cuts]
        message.header.stamp = self.get_clock().now().to_msg()
        self._hole_records.publish(message)

    def _publish_diagnostics(self) -> None:
        status = self._status
        level = {State.FAULT: DiagnosticStatus.ERROR, State.PAUSED: DiagnosticStatus.WARN}.get(
            status.state, DiagnosticStatus.OK)
        message = status.fault_reason or status.state.name
        values = {'state': status.state.name, 'campaign_id': status.campaign_id,
                  'holes_done': str(status.holes_done), 'holes_total': str(status.holes_total),
                  'inspections_model1': str(status.inspections_model1),
                  'inspections_model2': str(status.inspections_model2),
                  'features_not_received': str(self._late_features)}
        # Where the campaign's wall time went, per step: "<calls> <seconds>" (read into the report).
        procedure = self._procedure
        for step, (count, total) in sorted(dict(procedure.timings if procedure else {}).items()):
            values[f'step {step}'] = f'{count} {total:.3f}'
        array = DiagnosticArray(status=[DiagnosticStatus(
            level=level, name=self.get_fully_qualified_name(), message=message, hardware_id='cell',
            values=[KeyValue(key=k, value=v) for k, v in values.items()])])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    # -- services

    def _running(self) -> bool:
        worker, procedure = self._worker, self._procedure
        if worker is None or not worker.is_alive():
            return False
        if procedure is not None and procedure.outcome is not RunOutcome.IDLE:
            # The final state is published a few lines before the worker returns: a start that
            # follows it at once must not be refused for a campaign that is over.
            worker.join(timeout=FINISHING_S)
        return worker.is_alive()

    def _config(self) -> ProcedureConfig:
        value = self.get_parameter
        return ProcedureConfig(
            d1_mm=value('d1_mm').value, d2_mm=value('d2_mm').value, sigma_p_mm=value('sigma_p_mm').value,
            perturbation_limit_sigma=value('perturbation_limit_sigma').value,
            theta1_mm=value('theta1_mm').value, theta2_mm=value('theta2_mm').value,
            delta_mm=value('delta_mm').value, initial_dataset_size=value('initial_dataset_size').value,
            third_cut=value('third_cut').value, protocol=value('protocol').value,
            model_target=value('model_target').value, decision_std=value('decision_std').value,
            seed=value('seed').value, min_target_mm=value('min_target_mm').value,
            max_target_mm=value('max_target_mm').value, retries=value('retries').value)

    def _journal(self) -> Journal:
        configured = str(self.get_parameter('journal_path').value)
        if configured:
            return Journal(configured)
        home = Path(os.environ.get('ROS_HOME') or Path.home() / '.ros')
        return Journal(home / 'cell_orchestrator' / 'journal.jsonl')

    def _on_start(self, request: StartCampaign.Request,
                  response: StartCampaign.Response) -> StartCampaign.Response:
        response.success = False
        if self._running():
            response.message = f'a campaign is running ({self._status.campaign_id}, {self._status.state.name})'
            return response
        first = request.first_panel or int(self.get_parameter('first_panel').value)
        last = request.last_panel or int(self.get_parameter('last_panel').value)
        if not 1 <= first <= last:
            response.message = f'panels {first}..{last}: need 1 <= first_panel <= last_panel'
            return response
        journal = self._journal()
        chosen = self._campaign_to_run(request, journal, first, last)
        if isinstance(chosen, str):
            response.message = chosen
            return response
        campaign_id, holes, resume = chosen
        try:
            config = self._config()
            config.check()
        except ValueError as error:
            response.message = f'bad parameters: {error}'
            return response
        if self._calls is None:
            executor = self.executor
            if executor is None:
                response.message = 'the node is not spinning'
                return response
            self._calls = BlockingCalls(self, executor)
        self._control = Control()
        self._procedure = Procedure(
            config, RosCellPort(self, self._calls, self._control), control=self._control, journal=journal,
            on_status=self._publish_status, on_hole=self._publish_hole,
            log=lambda text: self.get_logger().info(text))
        procedure = self._procedure
        self._worker = threading.Thread(
            target=procedure.run, args=(campaign_id, holes), kwargs={'resume': resume},
            name='campaign', daemon=True)
        self._worker.start()
        response.success, response.campaign_id = True, campaign_id
        response.message = (f'{"resumed" if resume else "started"} campaign {campaign_id}: '
                            f'{len(holes)} holes')
        if resume and journal.cut_short:
            response.message += (f'; the journal\'s last line, cut short by a crash, was ignored '
                                 f'({len(journal.cut_short)} bytes)')
        self.get_logger().info(response.message)
        return response

    def _campaign_to_run(self, request: StartCampaign.Request, journal: Journal, first: int,
                         last: int) -> tuple[str, list[tuple[int, int]], bool] | str:
        """(campaign id, holes, resume) for a start request, or why it is refused."""
        campaign_id, resume = request.campaign_id, request.resume
        started: list[dict[str, Any]] = []
        if resume:
            try:
                started = [e for e in journal.read() if e['event'] == 'campaign']
            except Exception as error:  # noqa: BLE001 - JournalError or a malformed entry: named
                return f'cannot resume: {error}'
            if not started and not campaign_id:
                return f'cannot resume: the journal {journal.path} holds no campaign'
            if not started:  # nothing is cut before the campaign is journaled: start it afresh
                self.get_logger().info(f'{campaign_id}: the journal {journal.path} holds no campaign (an '
                                       'orchestrator died before it began one): starting it from the top')
                resume = False
        if resume:
            campaign_id = campaign_id or started[-1]['campaign_id']
            if started[-1]['campaign_id'] != campaign_id:
                return f'cannot resume {campaign_id!r}: the journal holds {started[-1]["campaign_id"]!r}'
            return campaign_id, [(int(p), int(h)) for p, h in started[-1]['holes']], True
        if campaign_id and not all(c.isalnum() or c in '_-' for c in campaign_id):
            return f'campaign_id {campaign_id!r}: letters, digits, "_" and "-" only'
        campaign_id = campaign_id or time.strftime('c%Y%m%d_%H%M%S')
        per_panel = int(self.get_parameter('holes_per_panel').value)
        holes = [(panel, hole) for panel in range(first, last + 1) for hole in range(1, per_panel + 1)]
        return campaign_id, holes, False

    def _on_pause(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self._running()
        if response.success:
            self._control.request_pause()
            response.message = 'pausing at the next state boundary'
        else:
            response.message = f'no campaign is running (state {self._status.state.name})'
        return response

    def _on_resume(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self._running() and self._control.pause_requested
        if response.success:
            self._control.request_resume()
            response.message = 'resumed'
        else:
            response.message = f'not paused (state {self._status.state.name})'
        return response

    def _on_abort(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self._running()
        if response.success:
            self._control.request_abort()
            response.message = 'aborting: the running step is canceled and the cell left safe'
        else:
            response.message = f'no campaign is running (state {self._status.state.name})'
        return response


def main(args: list[str] | None = None) -> None:
    run_node(Orchestrator, args, exit_at_once=True)
