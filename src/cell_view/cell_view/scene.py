"""What the live view shows, from the cell's own records: no rclpy, no network.

- ``PanelScene`` keeps each hole of the panel being machined in one of the states of ``HoleState``
  (from the orchestrator's CellState and HoleRecord messages, never the simulator's truth) and
  draws the panel, its holes, the tool with its pressure foot, the camera and the anvil as a
  Foxglove ``SceneUpdate``;
- ``frame_transforms`` gives the cell's frames (cell, panel, the two robots' flanges, the tool
  tip, the camera) as Foxglove ``FrameTransforms`` from the robots' TCP positions;
- ``cut_points`` and ``cell_summary`` are the derived plot channels: each cut's predicted std
  against theta and its depth against D1/D2 and the tolerance band; the inspections so far and
  the cell's state.

Frames: ``cell`` is the robots' frame (their PoseStamped's frame_id, metres). The panel stands in
the plane x = fixture_x with hole 1 at (fixture_y, fixture_z) and its holes along +y (columns) and
+z (rows), as cell_sim's kinematics put them; the master works from -x, the slave from +x.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from cell_sim.scenario import Layout, load_scenario

CELL_FRAME = 'cell'
PANEL_FRAME = 'panel'
MASTER_FLANGE = 'master_flange'
TOOL_TIP = 'tool_tip'
CAMERA_FRAME = 'camera'
SLAVE_FLANGE = 'slave_flange'

# The end-effector, m: the spindle's tool tip ahead of the master's flange, the camera beside it
# (the pivot swings one or the other over the hole), the anvil's face ahead of the slave's flange.
TOOL_LENGTH_M = 0.20
CAMERA_OFFSET_M = (-0.12, 0.0, 0.15)
ANVIL_LENGTH_M = 0.15
PRESSURE_FOOT_DIAMETER_M = 0.060
HOLE_MARK_DIAMETER_M = 0.012
PANEL_MARGIN_M = 0.030

# CellState's and HoleRecord's numbers (cell_msgs), so that this module needs no message import.
VERDICT_IN_TOLERANCE = 0
CELL_DONE_STATES = {'DONE', 'ABORTED', 'IDLE'}
# The states of a cut's number once that cut is done (the next cut's number comes with CORRECT_TARGET).
AFTER_A_CUT = {'UNCLAMP', 'FEATURES', 'PREDICT', 'INSPECT', 'LEARN', 'CORRECT_TARGET', 'TOLERANCE_CHECK'}


class HoleState(enum.Enum):
    """What the scene shows of a hole, with its colour (RGBA)."""

    NOT_CUT = (0.55, 0.55, 0.55, 1.0)           # grey
    IN_WORK = (1.00, 0.85, 0.10, 1.0)           # yellow: clamped, cut 1 under way
    CUT_1 = (1.00, 0.55, 0.00, 1.0)             # orange: cut 1 done, cut 2 to come
    IN_TOLERANCE_PREDICTED = (0.10, 0.75, 0.25, 1.0)   # green: final depth within +-delta, no label asked
    IN_TOLERANCE_INSPECTED = (0.15, 0.45, 0.95, 1.0)   # blue: within +-delta, an inspection asked for
    OUT_OF_TOLERANCE = (0.90, 0.10, 0.10, 1.0)  # red: out of tolerance, manual inspection, fault or aborted

    @property
    def color(self) -> Color:
        r, g, b, a = self.value
        return Color(r=r, g=g, b=b, a=a)


def record_state(record: Any) -> HoleState:
    """A finished hole's state from its HoleRecord: its verdict, and whether a model asked for a label."""
    if int(record.verdict) != VERDICT_IN_TOLERANCE:
        return HoleState.OUT_OF_TOLERANCE
    if any(cut.inspected for cut in record.cuts):
        return HoleState.IN_TOLERANCE_INSPECTED
    return HoleState.IN_TOLERANCE_PREDICTED


def hole_in_panel_m(layout: Layout, hole: int) -> tuple[float, float]:
    """Hole ``hole`` (1-based, row by row) in the panel frame (y along the columns, z the rows), m."""
    row, column = divmod(hole - 1, layout.columns)
    return column * layout.pitch_x_mm / 1000.0, row * layout.pitch_y_mm / 1000.0


def panel_origin_m(layout: Layout) -> tuple[float, float, float]:
    """Hole 1 (the panel frame's origin) in the cell frame, m."""
    return layout.fixture_x_mm / 1000.0, layout.fixture_y_mm / 1000.0, layout.fixture_z_mm / 1000.0


def _timestamp(time_ns: int) -> Timestamp:
    return Timestamp(sec=time_ns // 1_000_000_000, nsec=time_ns % 1_000_000_000)


# A cylinder's axis is its z; the tool, the foot and the holes point along x (at the panel).
_ALONG_X = Quaternion(x=0.0, y=math.sqrt(0.5), z=0.0, w=math.sqrt(0.5))
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def _pose(x: float, y: float, z: float, orientation: Quaternion = _IDENTITY) -> Pose:
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=orientation)


@dataclass
class PanelScene:
    """The holes of the panel being machined, in the states the cell's records give them."""

    geometry: Layout = field(default_factory=lambda: load_scenario().layout)
    panel: int = 0
    holes: dict[int, HoleState] = field(default_factory=dict)
    cell_state: str = 'IDLE'
    current: tuple[int, int] | None = None  # (hole, cut) in work

    def on_state(self, state: Any) -> None:
        """A CellState: a new panel starts afresh; the hole in work shows its cut."""
        self._enter_panel(int(state.panel))
        self.cell_state = str(state.state_name)
        hole, cut = int(state.hole), int(state.cut)
        if self.cell_state in CELL_DONE_STATES or hole == 0:
            self.current = None
            return
        self.current = (hole, cut)
        if self.holes.get(hole, HoleState.NOT_CUT) in (HoleState.NOT_CUT, HoleState.IN_WORK, HoleState.CUT_1):
            after_cut_1 = cut >= 2 or (cut == 1 and self.cell_state in AFTER_A_CUT)
            self.holes[hole] = HoleState.CUT_1 if after_cut_1 else HoleState.IN_WORK

    def on_record(self, record: Any) -> None:
        """A HoleRecord: the hole is finished, in tolerance or not, inspected or predicted."""
        self._enter_panel(int(record.panel))
        self.holes[int(record.hole)] = record_state(record)

    def _enter_panel(self, panel: int) -> None:
        if panel and panel != self.panel:
            self.panel, self.holes, self.current = panel, {}, None

    def state_of(self, hole: int) -> HoleState:
        return self.holes.get(hole, HoleState.NOT_CUT)

    def counts(self) -> dict[str, int]:
        """How many holes of the panel are in each state."""
        counts = dict.fromkeys((s.name for s in HoleState), 0)
        for hole in range(1, self.geometry.holes_per_panel + 1):
            counts[self.state_of(hole).name] += 1
        return counts

    def scene_update(self, time_ns: int) -> SceneUpdate:
        """The panel with its holes (frame ``panel``) and the tool, foot and anvil (their flanges)."""
        stamp = _timestamp(time_ns)
        g = self.geometry
        width = (g.columns - 1) * g.pitch_x_mm / 1000.0 + 2 * PANEL_MARGIN_M
        height = (g.rows - 1) * g.pitch_y_mm / 1000.0 + 2 * PANEL_MARGIN_M
        thickness = g.thickness_mm / 1000.0
        board = CubePrimitive(
            pose=_pose(thickness / 2, width / 2 - PANEL_MARGIN_M, height / 2 - PANEL_MARGIN_M),
            size=Vector3(x=thickness, y=width, z=height), color=Color(r=0.18, g=0.18, b=0.20, a=1.0))
        marks = []
        for hole in range(1, g.holes_per_panel + 1):
            y, z = hole_in_panel_m(g, hole)
            marks.append(CylinderPrimitive(
                pose=_pose(-0.001, y, z, _ALONG_X),
                size=Vector3(x=HOLE_MARK_DIAMETER_M, y=HOLE_MARK_DIAMETER_M, z=0.002),
                bottom_scale=1.0, top_scale=1.0, color=self.state_of(hole).color))
        label = TextPrimitive(
            pose=_pose(-0.01, width / 2 - PANEL_MARGIN_M, height - PANEL_MARGIN_M + 0.03), billboard=True,
            font_size=14.0, scale_invariant=True, color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
            text=f'panel {self.panel}: {self.cell_state}' + (f' hole {self.current[0]} cut {self.current[1]}'
                                                             if self.current else ''))
        panel = SceneEntity(timestamp=stamp, frame_id=PANEL_FRAME, id='panel', cubes=[board], cylinders=marks,
                            texts=[label])
        # On the moving frames, locked: drawn where the frame is now, not where it was at the stamp.
        tool = SceneEntity(timestamp=stamp, frame_id=MASTER_FLANGE, frame_locked=True, id='tool', cylinders=[
            CylinderPrimitive(pose=_pose(TOOL_LENGTH_M / 2, 0.0, 0.0, _ALONG_X),
                              size=Vector3(x=0.008, y=0.008, z=TOOL_LENGTH_M), bottom_scale=1.0, top_scale=0.3,
                              color=Color(r=0.8, g=0.8, b=0.85, a=1.0)),
            CylinderPrimitive(pose=_pose(TOOL_LENGTH_M - 0.01, 0.0, 0.0, _ALONG_X),  # the pressure foot
                              size=Vector3(x=PRESSURE_FOOT_DIAMETER_M, y=PRESSURE_FOOT_DIAMETER_M, z=0.02),
                              bottom_scale=1.0, top_scale=1.0, color=Color(r=0.3, g=0.5, b=0.9, a=0.5))])
        camera = SceneEntity(timestamp=stamp, frame_id=CAMERA_FRAME, frame_locked=True, id='camera', cubes=[
            CubePrimitive(pose=_pose(0.0, 0.0, 0.0), size=Vector3(x=0.08, y=0.05, z=0.05),
                          color=Color(r=0.1, g=0.1, b=0.1, a=1.0))])
        anvil = SceneEntity(timestamp=stamp, frame_id=SLAVE_FLANGE, frame_locked=True, id='anvil', cylinders=[
            CylinderPrimitive(pose=_pose(-ANVIL_LENGTH_M / 2, 0.0, 0.0, _ALONG_X),
                              size=Vector3(x=0.04, y=0.04, z=ANVIL_LENGTH_M), bottom_scale=1.0, top_scale=1.0,
                              color=Color(r=0.6, g=0.45, b=0.2, a=1.0))])
        return SceneUpdate(entities=[panel, tool, camera, anvil])


def frame_transforms(geometry: Layout, time_ns: int, master_m: tuple[float, float, float] | None,
                     slave_m: tuple[float, float, float] | None) -> FrameTransforms:
    """The cell's frames: the panel (fixed), and the robots' flanges, tool tip and camera where their
    TCP positions (cell frame, m) put them. The master's TCP is its tool tip at the panel's surface,
    the slave's its anvil's face behind it."""
    stamp = _timestamp(time_ns)

    def transform(parent: str, child: str, xyz: tuple[float, float, float]) -> FrameTransform:
        return FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                              translation=Vector3(x=xyz[0], y=xyz[1], z=xyz[2]), rotation=_IDENTITY)

    transforms = [transform(CELL_FRAME, PANEL_FRAME, panel_origin_m(geometry))]
    if master_m is not None:
        transforms += [transform(CELL_FRAME, MASTER_FLANGE, (master_m[0] - TOOL_LENGTH_M, master_m[1], master_m[2])),
                       transform(MASTER_FLANGE, TOOL_TIP, (TOOL_LENGTH_M, 0.0, 0.0)),
                       transform(MASTER_FLANGE, CAMERA_FRAME, CAMERA_OFFSET_M)]
    if slave_m is not None:
        transforms.append(transform(CELL_FRAME, SLAVE_FLANGE, (slave_m[0] + ANVIL_LENGTH_M, slave_m[1], slave_m[2])))
    return FrameTransforms(transforms=transforms)


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def cut_points(record: Any) -> list[dict[str, Any]]:
    """One point per cut of a finished hole, for the std-vs-theta and the depth plots.

    The depth is what the cell knows of it: measured when a model asked for the inspection, else
    the model's prediction (a cut neither predicted nor inspected has none); the evaluation
    measurement of the paper protocol is beside it, as the score.
    """
    points = []
    for cut in record.cuts:
        n = int(cut.cut)
        if cut.inspected and cut.inspection_valid:
            depth, source = cut.measured_depth_mm, 'measured'
        elif cut.predicted:
            depth, source = cut.predicted_depth_mm, 'predicted'
        else:
            depth, source = math.nan, 'none'
        final = n == len(record.cuts)
        points.append({
            'panel': int(record.panel), 'hole': int(record.hole), 'cut': n, 'model': min(n, 2),
            'std_y_mm': _finite(cut.predicted_std_y_mm) if cut.predicted else None,
            'std_f_mm': _finite(cut.predicted_std_f_mm) if cut.predicted else None,
            'theta_mm': _finite(cut.threshold_mm), 'inspected': bool(cut.inspected),
            'depth_mm': _finite(depth), 'depth_source': source,
            'evaluation_depth_mm': _finite(cut.evaluation_depth_mm) if cut.evaluated else None,
            'target_mm': _finite(cut.target_mm), 'nominal_mm': _finite(cut.nominal_mm),
            'tolerance_low_mm': _finite(cut.nominal_mm - record.tolerance_mm) if final else None,
            'tolerance_high_mm': _finite(cut.nominal_mm + record.tolerance_mm) if final else None,
        })
    return points


def cell_summary(state: Any) -> dict[str, Any]:
    """The cell's state and the inspections so far, from a CellState."""
    return {'state': str(state.state_name), 'panel': int(state.panel), 'hole': int(state.hole), 'cut': int(state.cut),
            'holes_done': int(state.holes_done), 'holes_total': int(state.holes_total),
            'inspections_model1': int(state.inspections_model1), 'inspections_model2': int(state.inspections_model2),
            'fault_reason': str(state.fault_reason)}
