"""The committed Foxglove layout is the one cell_view.layout builds, and names only served channels."""

from __future__ import annotations

import json
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

from cell_view.channels import DERIVED
from cell_view.layout import classic_layout, layout_json


def test_the_committed_layout_is_the_built_one() -> None:
    committed = Path(__file__).resolve().parent.parent / 'layouts' / 'cell.json'
    assert committed.read_text() == layout_json(), 'run: python -m cell_view.layout (and commit layouts/cell.json)'
    installed = Path(get_package_share_directory('cell_view')) / 'layouts' / 'cell.json'
    assert installed.read_text() == committed.read_text()


def test_the_layout_shows_the_scene_the_image_and_the_plots_of_served_channels() -> None:
    layout = json.loads(layout_json())
    panels = {key.split('!')[0] for key in layout['configById']}
    assert panels == {'3D', 'Image', 'Plot', 'StateTransitions'}
    image = next(c for k, c in layout['configById'].items() if k.startswith('Image!'))
    assert image['imageMode']['imageTopic'] == '/cell/camera/image'
    paths = [p['value'] for c in layout['configById'].values() for p in c.get('paths', [])]
    assert paths and all(p.split('{')[0].split('.')[0] in DERIVED for p in paths)
    assert any('std_y_mm' in p for p in paths) and any('theta_mm' in p for p in paths)
    # Studio and Lichtblick draw a series only if it says it is enabled, a scene topic only if shown.
    plots = [c for k, c in layout['configById'].items() if k.startswith('Plot!')]
    assert all(p.get('enabled') is True for c in plots for p in c['paths'])
    scene = next(c for k, c in layout['configById'].items() if k.startswith('3D!'))
    assert scene['topics'] == {'/view/scene': {'visible': True}}

    def leaves(node: object) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node['first']) + leaves(node['second'])  # type: ignore[index]

    assert sorted(leaves(layout['layout'])) == sorted(layout['configById'])  # every panel placed once


def test_classic_layout_splits_n_items_into_a_binary_tree() -> None:
    panel = {'type': 'panel', 'panelType': 'Plot', 'config': {}, 'title': 'p'}
    items = [{'proportion': share, 'content': panel} for share in (1, 1, 2)]
    tree = classic_layout({'content': {'type': 'split', 'direction': 'row', 'items': items}})
    assert tree['layout']['splitPercentage'] == 25.0 and tree['layout']['second']['splitPercentage'] == 33.333
    assert all(c['foxglovePanelTitle'] == 'p' for c in tree['configById'].values())
