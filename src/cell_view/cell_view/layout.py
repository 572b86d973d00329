"""The cell's Foxglove layout, built with foxglove-sdk's layout types (foxglove.layouts).

Left: the 3D scene (the panel's holes by state, the tool, the anvil, the frames) above the camera
image. Right: each cut's predicted std against theta (Model 1, Model 2), the depths after cut 1
against D1 and after cut 2 against D2 and the tolerance band, the cell's state over time and the
inspections so far. Every path is a channel the live view serves; for a recorded campaign, open its
bag with the ``view.mcap`` that ``cell view BAG`` writes from it (the ``/view/`` channels).

The layout is built with the SDK's types, and written in the layout format the Foxglove app's
"Import from file" reads (and Lichtblick, its open-source fork): ``configById`` (each panel's config
under ``<type>!<id>``) and ``layout``, the panels' binary split tree (``first``, ``second``,
``splitPercentage``). The SDK's own JSON (``version`` 1, ``content``) is the same panels and configs
in a nested form; ``classic_layout`` turns one into the other.

The committed file is ``layouts/cell.json``; ``python -m cell_view.layout [FILE]`` writes it again
(test_layout checks that the two agree).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import foxglove.layouts as fl

from cell_view.channels import SCENE_TOPIC
from cell_view.scene import CELL_FRAME, PANEL_FRAME

NAMESPACE = '/cell'
LAYOUT_FILE = Path(__file__).resolve().parent.parent / 'layouts' / 'cell.json'


def _series(path: str, label: str, color: str, *, dashed: bool = False) -> fl.PlotSeries:
    # ``enabled`` said: Studio and Lichtblick skip a series without it.
    return fl.PlotSeries(value=path, label=label, color=color, enabled=True, timestamp_method='receiveTime',
                         line_style='dashed' if dashed else 'solid')


def cell_layout(namespace: str = NAMESPACE) -> fl.Layout:
    cuts = '/view/cuts'
    std = fl.PlotPanel(title='Predicted std_y against theta', config=fl.PlotConfig(paths=[
        _series(f'{cuts}{{model==1}}.std_y_mm', 'Model 1 std_y (mm)', '#1f77b4'),
        _series(f'{cuts}{{model==1}}.theta_mm', 'theta 1 (mm)', '#1f77b4', dashed=True),
        _series(f'{cuts}{{model==2}}.std_y_mm', 'Model 2 std_y (mm)', '#ff7f0e'),
        _series(f'{cuts}{{model==2}}.theta_mm', 'theta 2 (mm)', '#ff7f0e', dashed=True),
    ], show_legend=True, y_axis_label='mm'))
    depths = fl.PlotPanel(title='Depth after each cut (measured or predicted)', config=fl.PlotConfig(paths=[
        _series(f'{cuts}{{cut==1}}.depth_mm', 'after cut 1 (mm)', '#2ca02c'),
        _series(f'{cuts}{{cut==1}}.nominal_mm', 'D1', '#2ca02c', dashed=True),
        _series(f'{cuts}{{cut==2}}.depth_mm', 'after cut 2 (mm)', '#9467bd'),
        _series(f'{cuts}{{cut==2}}.nominal_mm', 'D2', '#9467bd', dashed=True),
        _series(f'{cuts}{{cut==2}}.tolerance_low_mm', 'D2 - delta', '#d62728', dashed=True),
        _series(f'{cuts}{{cut==2}}.tolerance_high_mm', 'D2 + delta', '#d62728', dashed=True),
    ], show_legend=True, y_axis_label='mm'))
    inspections = fl.PlotPanel(title='Inspections so far', config=fl.PlotConfig(paths=[
        _series('/view/cell.inspections_model1', 'Model 1', '#1f77b4'),
        _series('/view/cell.inspections_model2', 'Model 2', '#ff7f0e'),
        _series('/view/cell.holes_done', 'holes done', '#7f7f7f', dashed=True),
    ], show_legend=True))
    state = fl.StateTransitionsPanel(title='Cell state', config=fl.StateTransitionsConfig(paths=[
        fl.StateTransitionsSeries(value='/view/cell.state', label='state', timestamp_method='receiveTime')]))
    scene = fl.ThreeDeePanel(title='The cell', config=fl.ThreeDeeConfig(
        fixed_frame=CELL_FRAME, follow_tf=PANEL_FRAME,
        # A SceneUpdate topic starts hidden in the 3D panel unless the layout shows it.
        topics={SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)},
        camera_state=fl.ThreeDeeCameraState(distance=1.6, perspective=True, phi=70.0, theta_offset=-120.0,
                                            target_offset=(0.12, 0.07, 0.0))))
    image = fl.ImagePanel(title='Telecentric camera', config=fl.ImageConfig(
        image_mode=fl.ImageModeConfig(image_topic=f'{namespace}/camera/image',
                                      calibration_topic=f'{namespace}/camera/camera_info')))
    left = fl.SplitContainer(direction='column', items=[fl.SplitItem(content=scene, proportion=3),
                                                        fl.SplitItem(content=image, proportion=2)])
    right = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(content=std, proportion=3), fl.SplitItem(content=depths, proportion=3),
        fl.SplitItem(content=inspections, proportion=2), fl.SplitItem(content=state, proportion=1)])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[fl.SplitItem(content=left, proportion=1),
                                                                        fl.SplitItem(content=right, proportion=1)]))


# The app's panel type names where the SDK's differ.
CLASSIC_PANEL_TYPES = {'ThreeDee': '3D'}


def classic_layout(sdk: dict[str, Any]) -> dict[str, Any]:
    """The SDK's layout JSON (version 1) in the app's import format (configById and a split tree)."""
    config_by_id: dict[str, Any] = {}

    def node(content: dict[str, Any]) -> Any:
        if content['type'] == 'panel':
            panel_id = f'{CLASSIC_PANEL_TYPES.get(content["panelType"], content["panelType"])}!cell{len(config_by_id)}'
            config = dict(content.get('config', {}))
            if content.get('title'):
                config['foxglovePanelTitle'] = content['title']
            config_by_id[panel_id] = config
            return panel_id
        if content['type'] != 'split':
            raise ValueError(f'layout container {content["type"]!r} has no classic form here')
        items = content['items']
        if len(items) == 1:
            return node(items[0]['content'])
        first, rest = items[0], items[1:]
        total = sum(float(item.get('proportion', 1)) for item in items)
        first_node = node(first['content'])  # numbered in reading order
        rest_node = node({'type': 'split', 'direction': content['direction'], 'items': rest})
        return {'direction': content['direction'], 'first': first_node, 'second': rest_node,
                'splitPercentage': round(100.0 * float(first.get('proportion', 1)) / total, 3)}

    tree = node(sdk['content'])
    return {'configById': config_by_id, 'globalVariables': sdk.get('variables') or {}, 'userNodes': {},
            'playbackConfig': {'speed': 1.0}, 'layout': tree}


def layout_json() -> str:
    """The layout as the committed file holds it (the app's import format, indented for a reader)."""
    return json.dumps(classic_layout(json.loads(cell_layout().to_json())), indent=2) + '\n'


def main(argv: list[str] | None = None) -> None:
    arguments = sys.argv[1:] if argv is None else argv
    target = Path(arguments[0]) if arguments else LAYOUT_FILE
    target.write_text(layout_json(), encoding='utf-8')
    print(f'wrote {target}')


if __name__ == '__main__':
    main()
