"""The view's derived channels on a foxglove-sdk Context, fed by the cell's records: no rclpy.

The live view (live_view_node) feeds them from the running graph to its WebSocket server; ``cell
view BAG`` (offline) feeds them from a recorded bag into an MCAP file beside it, so that the same
layout shows a recorded campaign. Each ``on_*`` takes the message and the log time to give what it
sends (wall time live, the bag's log time offline). A channel nobody listens to is not fed.

- ``/view/scene`` foxglove.SceneUpdate: the panel with its holes by state, tool, camera, anvil
- ``/view/tf`` foxglove.FrameTransforms: cell, panel, the flanges, tool tip, camera
- ``/view/cuts`` JSON: one message per cut of a finished hole (std against theta, depths)
- ``/view/cell`` JSON: the cell's state and the inspections so far
"""

from __future__ import annotations

from typing import Any

import foxglove
from foxglove.channels import FrameTransformsChannel, SceneUpdateChannel

from cell_sim.scenario import Layout
from cell_view.scene import PanelScene, cell_summary, cut_points, frame_transforms

SCENE_TOPIC = '/view/scene'
TF_TOPIC = '/view/tf'
CUTS_TOPIC = '/view/cuts'
CELL_TOPIC = '/view/cell'
DERIVED = (SCENE_TOPIC, TF_TOPIC, CUTS_TOPIC, CELL_TOPIC)
# Transforms are sent at most this often, s (of the caller's log time).
TF_PERIOD_S = 0.05

_NUMBER = {'type': ['number', 'null']}
CUTS_SCHEMA = {'type': 'object', 'title': 'cell_view.Cut', 'properties': {
    'panel': {'type': 'integer'}, 'hole': {'type': 'integer'}, 'cut': {'type': 'integer'},
    'model': {'type': 'integer'}, 'std_y_mm': _NUMBER, 'std_f_mm': _NUMBER, 'theta_mm': _NUMBER,
    'inspected': {'type': 'boolean'}, 'depth_mm': _NUMBER, 'depth_source': {'type': 'string'},
    'evaluation_depth_mm': _NUMBER, 'target_mm': _NUMBER, 'nominal_mm': _NUMBER,
    'tolerance_low_mm': _NUMBER, 'tolerance_high_mm': _NUMBER}}
CELL_SCHEMA = {'type': 'object', 'title': 'cell_view.Cell', 'properties': {
    'state': {'type': 'string'}, 'panel': {'type': 'integer'}, 'hole': {'type': 'integer'}, 'cut': {'type': 'integer'},
    'holes_done': {'type': 'integer'}, 'holes_total': {'type': 'integer'},
    'inspections_model1': {'type': 'integer'}, 'inspections_model2': {'type': 'integer'},
    'fault_reason': {'type': 'string'}}}


class ViewChannels:
    def __init__(self, context: foxglove.Context, layout: Layout) -> None:
        self.scene = PanelScene(layout)
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC, context=context)
        self.tf_channel = FrameTransformsChannel(TF_TOPIC, context=context)
        self.cuts_channel = foxglove.Channel(CUTS_TOPIC, schema=CUTS_SCHEMA, context=context)
        self.cell_channel = foxglove.Channel(CELL_TOPIC, schema=CELL_SCHEMA, context=context)
        self.master: tuple[float, float, float] | None = None
        self.slave: tuple[float, float, float] | None = None
        self._last_tf_ns: int | None = None
        self._state: Any = None
        self._plotted: set[tuple[str, int, int]] = set()  # the holes whose cuts went out on /view/cuts

    def send_again(self, topic: str, time_ns: int) -> None:
        """What a derived channel holds now, for a client that just came (the cuts are a history)."""
        if topic == CELL_TOPIC and self._state is not None and self.cell_channel.has_sinks():
            self.cell_channel.log(cell_summary(self._state), log_time=time_ns)
        elif topic == SCENE_TOPIC:
            self.send_scene(time_ns)
        elif topic == TF_TOPIC:
            self.send_frames(time_ns)

    def on_state(self, state: Any, time_ns: int) -> None:
        self.scene.on_state(state)
        self._state = state
        if self.cell_channel.has_sinks():
            self.cell_channel.log(cell_summary(state), log_time=time_ns)
        self.send_scene(time_ns)

    def on_record(self, record: Any, time_ns: int) -> None:
        self.scene.on_record(record)
        # A resumed orchestrator publishes its finished holes' records again: plotted once.
        hole = (record.campaign_id, record.panel, record.hole)
        if self.cuts_channel.has_sinks() and hole not in self._plotted:
            for point in cut_points(record):
                self.cuts_channel.log(point, log_time=time_ns)
        self._plotted.add(hole)
        self.send_scene(time_ns)

    def on_pose(self, master: bool, position: tuple[float, float, float], time_ns: int) -> None:
        """A robot's TCP position (cell frame, m): the frames follow, at most every ``TF_PERIOD_S``."""
        if master:
            self.master = position
        else:
            self.slave = position
        if self._last_tf_ns is None or time_ns - self._last_tf_ns >= TF_PERIOD_S * 1e9:
            self.send_frames(time_ns)

    def send_scene(self, time_ns: int) -> None:
        if self.scene_channel.has_sinks():
            self.scene_channel.log(self.scene.scene_update(time_ns), log_time=time_ns)

    def send_frames(self, time_ns: int) -> None:
        if self.tf_channel.has_sinks() and (self.master is not None or self.slave is not None):
            self._last_tf_ns = time_ns
            self.tf_channel.log(frame_transforms(self.scene.geometry, time_ns, self.master, self.slave),
                                log_time=time_ns)
