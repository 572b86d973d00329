"""Scenarios: the shipped default, merging a user file, and a clear error for every bad value."""

from __future__ import annotations

import pathlib
import re

import pytest

from cell_sim.scenario import ScenarioError, check_camera_field, load_scenario


def test_default_scenario_has_the_papers_cell() -> None:
    scenario = load_scenario()
    assert (scenario.layout.panels, scenario.layout.rows, scenario.layout.columns) == (7, 4, 11)
    assert scenario.tool.pilot_diameter_mm == 4.8 and scenario.tool.included_angle_deg == 100.0
    assert scenario.tool.flutes == 2
    assert scenario.process.spindle_speed_rpm == 4978.0
    assert scenario.process.feed_rate_mm_per_min == 298.0
    assert scenario.process.clamp_force_newton == 500.0
    # The image: at least 1.5 Mpx, at most 10 um per pixel.
    assert scenario.camera.width_px * scenario.camera.height_px >= 1.5e6
    assert scenario.camera.mm_per_pixel <= 0.010
    assert scenario.condition(5).energy_factor != 1.0
    assert scenario.condition(2).energy_factor == 1.0


def test_user_scenario_and_overrides_merge_over_the_default(tmp_path: pathlib.Path) -> None:
    path = tmp_path / 'mine.yaml'
    path.write_text('layout: {panels: 2}\nerrors: {random_std_mm: 0.0}\n')
    scenario = load_scenario(path, overrides={'seed': 7})
    assert scenario.layout.panels == 2 and scenario.layout.columns == 11
    assert scenario.errors.random_std_mm == 0.0 and scenario.seed == 7


@pytest.mark.parametrize(('text', 'expected'), [
    ('layout: {panel: 2}\n', 'layout.panel: unknown key'),
    ('errors: {random_std_mm: 3.0}\n', 'errors.random_std_mm: 3.0 is outside'),
    ('layout: {panels: 2.5}\n', 'layout.panels: expected an integer'),
    ('tool: {flutes: two}\n', 'tool.flutes: expected a number'),
    ('panel_conditions: [{panel: 2, colour: red}]\n', 'panel_conditions[0]: unknown key'),
    ('panel_conditions: [{panel: 2}, {panel: 2}]\n', 'a panel is named twice'),
    ('[1, 2]\n', 'is not a mapping'),
    ('layout: {panels: [\n', 'is not valid YAML'),
    ('errors:\n  random_std_mm: 0.01\n  random_std_mm: 0.02\n', "key 'random_std_mm' given twice"),
])
def test_bad_scenario_is_refused_naming_the_key(tmp_path: pathlib.Path, text: str, expected: str) -> None:
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r'bad\.yaml') as raised:
        load_scenario(path)
    assert expected in str(raised.value)
    assert str(raised.value).count('bad.yaml') == 1  # the file named once


@pytest.mark.parametrize(('text', 'expected'), [
    # 12 mm of field: a 4 mm deep countersink is 14.33 mm across (the inspector found no rim in such images).
    ('camera: {width_px: 1200}\n', 'camera: a field of 12 mm (1200 px x 0.01 mm) cannot hold the deepest'),
    ('camera: {centring_std_mm: 0.5}\n', '17.33 mm needed'),
])
def test_a_camera_too_small_for_the_deepest_countersink_is_named(tmp_path: pathlib.Path, text: str,
                                                                 expected: str) -> None:
    check_camera_field(load_scenario())  # the default's 16 mm hold it
    path = tmp_path / 'small.yaml'
    path.write_text(text)
    scenario = load_scenario(path)  # a scenario all the same (a bag's layout is read from it)
    with pytest.raises(ScenarioError, match=re.escape(expected)):
        check_camera_field(scenario)
