"""The live view's scene, frames and plot points from the cell's records (no graph)."""

from __future__ import annotations

import math
from typing import Any

from cell_msgs.msg import CellState, CutOutcome, HoleRecord
from foxglove.messages import FrameTransforms, SceneUpdate

from cell_sim.scenario import load_scenario
from cell_view.scene import (
    CAMERA_FRAME,
    CELL_FRAME,
    MASTER_FLANGE,
    PANEL_FRAME,
    SLAVE_FLANGE,
    TOOL_TIP,
    HoleState,
    PanelScene,
    cut_points,
    frame_transforms,
    hole_in_panel_m,
    record_state,
)
from cell_view.ws_client import protobuf_decoder


def decoded(message: Any, kind: Any) -> Any:
    """A foxglove-sdk message read back through its own protobuf schema (the SDK's are write-only)."""
    schema = kind.get_schema()
    return protobuf_decoder(schema.name, schema.data)(message.encode())


def state(panel: int, hole: int, cut: int, name: str) -> CellState:
    return CellState(panel=panel, hole=hole, cut=cut, state_name=name)


def record(panel: int, hole: int, *, verdict: int = HoleRecord.VERDICT_IN_TOLERANCE,
           inspected: tuple[bool, bool] = (False, False)) -> HoleRecord:
    cuts = [CutOutcome(cut=n, target_mm=2.0 + n, nominal_mm=nominal, predicted=True, predicted_depth_mm=nominal + 0.01,
                       predicted_std_f_mm=0.02, predicted_std_y_mm=0.05, threshold_mm=0.06, inspected=asked,
                       inspection_valid=asked, measured_depth_mm=nominal - 0.02, evaluated=True,
                       evaluation_depth_mm=nominal - 0.03)
            for n, nominal, asked in ((1, 2.0, inspected[0]), (2, 2.74, inspected[1]))]
    return HoleRecord(panel=panel, hole=hole, cuts=cuts, tolerance_mm=0.2, verdict=verdict)


def test_holes_sit_where_the_scenarios_layout_puts_them() -> None:
    layout = load_scenario().layout
    assert PanelScene().geometry == layout and layout.holes_per_panel == 44
    assert hole_in_panel_m(layout, 1) == (0.0, 0.0)
    assert hole_in_panel_m(layout, 12) == (0.0, layout.pitch_y_mm / 1000.0)  # row 2, column 1
    assert hole_in_panel_m(layout, 11) == (10 * layout.pitch_x_mm / 1000.0, 0.0)


def test_holes_go_from_not_cut_through_their_cuts_to_their_verdict() -> None:
    scene = PanelScene()
    assert scene.state_of(5) is HoleState.NOT_CUT
    scene.on_state(state(1, 5, 1, 'CUT'))
    assert scene.state_of(5) is HoleState.IN_WORK
    scene.on_state(state(1, 5, 2, 'CLAMP'))
    assert scene.state_of(5) is HoleState.CUT_1
    scene.on_record(record(1, 5))
    assert scene.state_of(5) is HoleState.IN_TOLERANCE_PREDICTED
    scene.on_state(state(1, 5, 2, 'NEXT_HOLE'))  # a late state of a finished hole keeps its verdict
    assert scene.state_of(5) is HoleState.IN_TOLERANCE_PREDICTED
    scene.on_record(record(1, 6, inspected=(False, True)))
    scene.on_record(record(1, 7, verdict=HoleRecord.VERDICT_OUT_OF_TOLERANCE_DEEP, inspected=(True, True)))
    assert scene.state_of(6) is HoleState.IN_TOLERANCE_INSPECTED
    assert scene.state_of(7) is HoleState.OUT_OF_TOLERANCE
    counts = scene.counts()
    assert counts['NOT_CUT'] == 41 and sum(counts.values()) == 44
    scene.on_state(state(2, 1, 1, 'MOVE_TO_HOLE'))  # a new panel: all its holes uncut
    assert scene.panel == 2 and scene.state_of(5) is HoleState.NOT_CUT and scene.state_of(1) is HoleState.IN_WORK


def test_the_scene_colours_each_hole_by_its_state() -> None:
    scene = PanelScene()
    scene.on_record(record(1, 1))
    scene.on_record(record(1, 2, inspected=(True, False)))
    scene.on_state(state(1, 3, 1, 'CUT'))
    update = decoded(scene.scene_update(1_500_000_000), SceneUpdate)
    entities = {e.id: e for e in update.entities}
    assert set(entities) == {'panel', 'tool', 'camera', 'anvil'}
    panel = entities['panel']
    assert panel.frame_id == PANEL_FRAME and len(panel.cylinders) == 44
    colours = [(c.color.r, c.color.g, c.color.b, c.color.a) for c in panel.cylinders]
    assert colours[0] == HoleState.IN_TOLERANCE_PREDICTED.value
    assert colours[1] == HoleState.IN_TOLERANCE_INSPECTED.value
    assert colours[2] == HoleState.IN_WORK.value
    assert colours[3:] == [HoleState.NOT_CUT.value] * 41
    assert (panel.cylinders[12].pose.position.y, panel.cylinders[12].pose.position.z) == (0.025, 0.045)
    assert 'hole 3 cut 1' in panel.texts[0].text
    assert entities['tool'].frame_id == MASTER_FLANGE and entities['anvil'].frame_id == SLAVE_FLANGE
    assert entities['camera'].frame_id == CAMERA_FRAME
    # What rides on the robots follows their frames between scene updates.
    assert [entities[e].frame_locked for e in ('tool', 'camera', 'anvil')] == [True, True, True]


def test_record_state_needs_a_label_asked_for_to_count_as_inspected() -> None:
    assert record_state(record(1, 1)) is HoleState.IN_TOLERANCE_PREDICTED
    assert record_state(record(1, 1, verdict=HoleRecord.VERDICT_MANUAL_INSPECTION)) is HoleState.OUT_OF_TOLERANCE


def test_frames_follow_the_robots_tcp() -> None:
    geometry = load_scenario().layout
    transforms = decoded(frame_transforms(geometry, 2_000_000_000, (1.2, -0.25, 0.945), (1.55, -0.25, 0.945)),
                         FrameTransforms).transforms
    by_child = {t.child_frame_id: t for t in transforms}
    assert set(by_child) == {PANEL_FRAME, MASTER_FLANGE, TOOL_TIP, CAMERA_FRAME, SLAVE_FLANGE}
    assert by_child[PANEL_FRAME].parent_frame_id == CELL_FRAME
    assert (by_child[PANEL_FRAME].translation.x, by_child[PANEL_FRAME].translation.y) == (1.2, -0.3)
    flange = by_child[MASTER_FLANGE].translation
    tip = by_child[TOOL_TIP].translation
    assert by_child[TOOL_TIP].parent_frame_id == MASTER_FLANGE
    assert math.isclose(flange.x + tip.x, 1.2) and (flange.y, flange.z) == (-0.25, 0.945)  # the tip at the TCP
    assert by_child[SLAVE_FLANGE].translation.x > 1.55
    assert {t.child_frame_id for t in decoded(frame_transforms(geometry, 0, None, None), FrameTransforms).transforms} \
        == {PANEL_FRAME}


def test_cut_points_say_what_the_cell_knew_of_each_cut() -> None:
    points = cut_points(record(1, 9, inspected=(True, False)))
    assert [p['cut'] for p in points] == [1, 2] and [p['model'] for p in points] == [1, 2]
    first, second = points
    assert first['depth_source'] == 'measured' and math.isclose(first['depth_mm'], 1.98)
    assert second['depth_source'] == 'predicted' and math.isclose(second['depth_mm'], 2.75)
    assert first['std_y_mm'] == 0.05 and first['theta_mm'] == 0.06 and first['inspected']
    assert first['tolerance_low_mm'] is None  # the band is the final depth's
    assert math.isclose(second['tolerance_low_mm'], 2.54) and math.isclose(second['tolerance_high_mm'], 2.94)
    assert math.isclose(second['evaluation_depth_mm'], 2.71)
