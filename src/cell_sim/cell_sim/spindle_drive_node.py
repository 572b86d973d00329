"""spindle_drive: the external feed drive that performs a cut, and the world it cuts.

Interfaces (relative to the node's namespace), all timing in simulated time:

- action ``~/countersink`` (cell_msgs/Countersink): target depth -> feedback
  of tool position and thrust -> result. Interlocks, each refused with its
  code and message: a cut already running, the target outside the soft
  limits, robots moving, the panel not clamped, the slave not in contact, the
  pivot not in TOOL, a goal for another hole than the robots are at, a record
  id whose cut was started before (journaled: a restarted drive knows them);
- ``~/status`` (cell_msgs/RobotStatus, latched): ``cutting``;
- subscriptions ``master_robot/status`` and ``slave_robot/status``.

Simulator side (``sim/``, never read by the system under test):

- ``sim/cut_physics`` (cell_msgs/SimCutPhysics) when a cut starts, for the DAQ;
- ``sim/hole_truth`` (cell_msgs/HoleTruth, latched) after every cut: the hole's
  real geometry and error terms, for the camera and for evaluation.

The node owns the state of every hole (``process_model.CellWorld``); with the
``world_file`` parameter it journals every cut there and a restarted node
carries on in the same world (``world_journal``): the holes keep their depths,
a cut the drive died in ends where the tool stopped, and every hole's last
truth is latched again.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
from cell_msgs.action import Countersink
from cell_msgs.msg import HoleTruth, RobotStatus, SimCutPhysics
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.time import Time

from cell_common.journal import Journal
from cell_common.node_main import run_node, threaded_executor
from cell_common.parameters import descriptor
from cell_common.qos import LATCHED_QOS, RESULT_KEPT_S
from cell_sim.devices import TRUTH_QOS, WaitOutcome, declare_scenario, wait_sim
from cell_sim.interlocks import cut_interlock
from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import DEEPEST_TARGET_MM
from cell_sim.signals import Timeline, cutting_state, stroke_mm, timeline
from cell_sim.world_journal import InterruptedCut, interruption_fraction, restore, started_record_ids


class SpindleDrive(Node):
    """The feed drive's controller (and the simulated world's holes)."""

    def __init__(self) -> None:
        super().__init__('spindle_drive')
        self.scenario = declare_scenario(self)
        self.world = CellWorld(ProcessModel(self.scenario))
        self.declare_parameter(
            'min_target_depth_mm', 0.5,
            descriptor('Soft limit: shallowest target depth accepted, mm.', (0.0, 5.0)))
        self.declare_parameter(
            'max_target_depth_mm', DEEPEST_TARGET_MM,  # the scenario's camera field holds it
            descriptor('Soft limit: deepest target depth accepted, mm.', (0.5, 8.0)))
        self._lock = threading.Lock()
        self._cutting = False
        self._master: RobotStatus | None = None
        self._slave: RobotStatus | None = None
        group = ReentrantCallbackGroup()
        self.create_subscription(RobotStatus, 'master_robot/status', self._on_master, LATCHED_QOS)
        self.create_subscription(RobotStatus, 'slave_robot/status', self._on_slave, LATCHED_QOS)
        self._status = self.create_publisher(RobotStatus, '~/status', LATCHED_QOS)
        self._physics = self.create_publisher(SimCutPhysics, 'sim/cut_physics', 10)
        self._truth = self.create_publisher(HoleTruth, 'sim/hole_truth', TRUTH_QOS)
        self.declare_parameter('world_file', '', descriptor(
            'Journal of the cuts (JSON lines) a restarted drive rebuilds its world from (empty: none).',
            read_only=True))
        self._journal = Journal(str(self.get_parameter('world_file').value) or None)
        self._restore_world()
        self._countersink = ActionServer(
            self, Countersink, '~/countersink', self._execute, callback_group=group,
            goal_callback=lambda _: GoalResponse.ACCEPT, cancel_callback=lambda _: CancelResponse.ACCEPT,
            result_timeout=RESULT_KEPT_S)
        self._publish_status()

    def _restore_world(self) -> None:
        """Rebuild the world from the journal; end the cuts the drive died in; latch the truths again."""
        entries = self._journal.read()
        self._cut_ids = started_record_ids(entries)
        interrupted, truths = restore(self.world, entries)
        for cut in interrupted:
            truths[(cut.panel, cut.hole)] = self._end_interrupted(cut)
        fields = set(HoleTruth.get_fields_and_field_types()) - {'header'}
        for values in truths.values():
            truth = HoleTruth(**{k: v for k, v in values.items() if k in fields})
            truth.header.stamp = self.get_clock().now().to_msg()
            truth.header.frame_id = 'panel'
            self._truth.publish(truth)
        if truths:
            self.get_logger().info(f'world restored from {self._journal.path}: {len(truths)} holes, '
                                   f'{len(interrupted)} cut(s) interrupted by the restart')

    def _end_interrupted(self, cut: InterruptedCut) -> dict[str, object]:
        model = self.world.model
        outcome = model.cut(model.site(cut.panel, cut.hole), cut.cut, cut.target_mm,
                            engage_depth_mm=cut.engage_depth_mm, tool_cuts_before=cut.tool_cuts_before)
        phases = timeline(self.scenario, cut.target_mm)
        at_s = phases.clamp_end_s + interruption_fraction(self.scenario.seed, cut) * (
            phases.retract_end_s - phases.clamp_end_s)
        outcome = self._abort_cut(outcome, at_s)
        goal = Countersink.Goal(panel=cut.panel, hole=cut.hole, target_depth_mm=cut.target_mm,
                                record_id=cut.record_id)
        return self._journal_done(outcome, self._truth_message(goal, outcome, aborted=True))

    def _journal_done(self, outcome: CutOutcome, truth: HoleTruth) -> dict[str, object]:
        values = {name: getattr(truth, name) for name in HoleTruth.get_fields_and_field_types() if name != 'header'}
        self._journal.append({'event': 'cut_done', 'panel': outcome.site.panel, 'hole': outcome.site.hole,
                              'cut': outcome.cut, 'depth_mm': outcome.depth_mm, 'truth': values})
        return values

    def _on_master(self, status: RobotStatus) -> None:
        self._master = status

    def _on_slave(self, status: RobotStatus) -> None:
        self._slave = status

    def _publish_status(self) -> None:
        status = RobotStatus(robot=self.get_name(), cutting=self._cutting)
        status.header.stamp = self.get_clock().now().to_msg()
        self._status.publish(status)

    def interlock(self, goal: Countersink.Goal) -> tuple[int, str] | None:
        """Why this cut must not start (code, message), or None (see cell_sim.interlocks)."""
        limits = (float(self.get_parameter('min_target_depth_mm').value),
                  float(self.get_parameter('max_target_depth_mm').value))
        # (A goal sent again while its first runs is CUT_RUNNING, retried, then ALREADY_CUT.)
        if goal.record_id and goal.record_id in self._cut_ids and not self._cutting:
            return (Countersink.Result.ALREADY_CUT, f'cut {goal.record_id!r} was started before (by this drive '
                    'or the one it restarted from): a cut is never made twice')
        return cut_interlock(target_mm=goal.target_depth_mm, panel=goal.panel, hole=goal.hole, limits_mm=limits,
                             cutting=self._cutting, master=self._master, slave=self._slave)

    def _execute(self, goal_handle: ServerGoalHandle) -> Countersink.Result:
        goal = goal_handle.request
        with self._lock:
            refusal = self.interlock(goal)
            if refusal is None:
                self._cutting = True
        if refusal is not None:
            goal_handle.abort()
            return Countersink.Result(success=False, code=refusal[0], message=refusal[1])
        try:
            return self._cut(goal_handle, goal)
        finally:
            self._cutting = False
            self._publish_status()

    def _cut(self, goal_handle: ServerGoalHandle, goal: Countersink.Goal) -> Countersink.Result:
        self._publish_status()
        assert self._master is not None
        started = self.get_clock().now()
        state = self.world.state(goal.panel, goal.hole)
        self._journal.append({'event': 'cut_start', 'panel': goal.panel, 'hole': goal.hole, 'cut': state.cuts + 1,
                              'target_mm': goal.target_depth_mm, 'engage_depth_mm': state.depth_mm,
                              'tool_cuts_before': self.world.tool_cuts, 'record_id': goal.record_id})
        if goal.record_id:  # journaled as started: never cut again, by this drive or the next
            self._cut_ids.add(goal.record_id)
        outcome = self.world.cut(goal.panel, goal.hole, goal.target_depth_mm)
        phases = timeline(self.scenario, goal.target_depth_mm)
        # The record's time base puts the stroke where it really starts (now): its clamp segment
        # is the foot's seating just before (any pause between clamp and cut is not recorded).
        record_start = Time(nanoseconds=max(started.nanoseconds - round(phases.clamp_end_s * 1e9), 0),
                            clock_type=started.clock_type)
        physics = self._physics_message(goal, outcome, record_start)
        self._physics.publish(physics)

        def on_step(elapsed_s: float) -> None:
            t = np.array([phases.clamp_end_s + elapsed_s])
            _, thrust = cutting_state(self.scenario, outcome, t)
            goal_handle.publish_feedback(Countersink.Feedback(
                tool_position_mm=float(stroke_mm(self.scenario, goal.target_depth_mm, t)[0]),
                thrust_newton=float(thrust[0]), phase=_phase(phases, float(t[0]))))

        stroke_s = phases.retract_end_s - phases.clamp_end_s
        result_of_wait = wait_sim(self, stroke_s, goal_handle, on_step)
        aborted = result_of_wait != WaitOutcome.DONE
        if aborted:
            elapsed = (self.get_clock().now() - started).nanoseconds / 1e9
            outcome = self._abort_cut(outcome, phases.clamp_end_s + elapsed)
            physics.abort_after_s = phases.clamp_end_s + elapsed
            physics.depth_mm = outcome.depth_mm
            self._physics.publish(physics)
        truth = self._truth_message(goal, outcome, aborted)
        self._journal_done(outcome, truth)
        self._truth.publish(truth)
        duration_s = (self.get_clock().now() - started).nanoseconds / 1e9
        if aborted:
            message = f'cut {result_of_wait}: the drive retracted at {outcome.depth_mm:.3f} mm'
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return Countersink.Result(success=False, code=Countersink.Result.CANCELED, message=message,
                                      cut_duration_s=duration_s)
        goal_handle.succeed()
        return Countersink.Result(
            success=True, code=Countersink.Result.OK, message='cut complete',
            stroke_depth_mm=goal.target_depth_mm, cut_duration_s=duration_s)

    def _abort_cut(self, outcome: CutOutcome, at_s: float) -> CutOutcome:
        """A cut stopped at ``at_s`` of its record reached only the depth the tip had then."""
        tip = float(stroke_mm(self.scenario, outcome.target_mm, np.array([at_s]))[0]) + outcome.tip_offset_mm
        depth = min(outcome.depth_mm, max(tip - outcome.springback_mm, outcome.engage_depth_mm))
        state = self.world.state(outcome.site.panel, outcome.site.hole)
        state.depth_mm = depth
        return dataclasses.replace(outcome, depth_mm=depth)

    def _physics_message(self, goal: Countersink.Goal, outcome: CutOutcome, record_start: Time) -> SimCutPhysics:
        message = SimCutPhysics(
            record_id=goal.record_id, panel=goal.panel, hole=goal.hole, cut=outcome.cut,
            target_mm=outcome.target_mm, engage_depth_mm=outcome.engage_depth_mm, depth_mm=outcome.depth_mm,
            compliance_ratio=outcome.pose.compliance_ratio, mode_frequency_hz=outcome.pose.mode_frequency_hz,
            mode_damping_ratio=outcome.pose.mode_damping_ratio, energy_factor=outcome.energy_factor,
            ae_factor=outcome.ae_factor, bad_signal_kind=outcome.bad_signal_kind,
            bad_signal_channel=outcome.bad_signal_channel, signal_seed=outcome.signal_seed,
            contact_stroke_mm=outcome.contact_stroke_mm, springback_mm=outcome.springback_mm)
        message.header.stamp = record_start.to_msg()
        message.header.frame_id = 'spindle'
        return message

    def _truth_message(self, goal: Countersink.Goal, outcome: CutOutcome, aborted: bool) -> HoleTruth:
        model = self.world.model
        truth = HoleTruth(
            record_id=goal.record_id, panel=goal.panel, hole=goal.hole, cut=outcome.cut,
            target_mm=outcome.target_mm, engage_depth_mm=outcome.engage_depth_mm, depth_mm=outcome.depth_mm,
            top_diameter_mm=model.top_diameter_mm(outcome.depth_mm),
            hole_diameter_mm=self.scenario.tool.pilot_diameter_mm,
            systematic_mm=outcome.systematic_mm, load_mm=outcome.load_mm, random_mm=outcome.random_mm,
            reclamp_mm=outcome.reclamp_mm, aborted=aborted,
            bad_signal=bool(outcome.bad_signal_kind),
            bad_signal_kind=(f'{outcome.bad_signal_kind}:{outcome.bad_signal_channel}'
                             if outcome.bad_signal_kind else ''))
        truth.header.stamp = self.get_clock().now().to_msg()
        truth.header.frame_id = 'panel'
        return truth


def _phase(phases: Timeline, t: float) -> str:
    names = (('clamp_end_s', 'clamp'), ('feed_start_s', 'approach'), ('feed_end_s', 'feed'),
             ('dwell_end_s', 'dwell'), ('retract_end_s', 'retract'))
    for attribute, name in names:
        if t < getattr(phases, attribute):
            return name
    return 'home'


def main(args: list[str] | None = None) -> None:
    run_node(SpindleDrive, args, threaded_executor, exit_at_once=True)
