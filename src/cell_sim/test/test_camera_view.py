"""The camera's view: the rim where it looks, the same image for the same capture."""

from __future__ import annotations

import numpy as np
import pytest

from cell_sim.camera_view import gauge_depth_mm, render_view, visible_top_diameter_mm
from cell_sim.process_model import ProcessModel
from cell_sim.scenario import load_scenario


def test_the_rim_is_off_the_cone_by_the_holes_rim_definition_and_the_gauge_reads_it() -> None:
    model = ProcessModel(load_scenario())
    offsets = np.array([visible_top_diameter_mm(model, 1, h, 1, 2.0) - model.top_diameter_mm(2.0)
                        for h in range(1, 45)]) / 2.0
    # 0.024 mm radial std: 0.020 mm of depth (0.42 x the diameter's error).
    assert offsets.std() == pytest.approx(model.scenario.camera.rim_definition_std_mm, rel=0.35)
    errors = np.array([gauge_depth_mm(model, 1, h, 1, 2.0) - 2.0 for h in range(1, 45)])
    assert errors == pytest.approx(offsets / np.tan(np.radians(50.0)), abs=1e-9)


def test_one_capture_one_image_and_the_pilot_hole_before_any_cut() -> None:
    model = ProcessModel(load_scenario())
    first = render_view(model, 1, 3, 1, 2.1)
    assert np.array_equal(first.image, render_view(model, 1, 3, 1, 2.1).image)
    assert not np.array_equal(first.image, render_view(model, 1, 3, 1, 2.1, attempt=1).image)
    assert first.top_diameter_mm == pytest.approx(visible_top_diameter_mm(model, 1, 3, 1, 2.1))
    assert render_view(model, 1, 3, 0, None).top_diameter_mm == model.scenario.tool.pilot_diameter_mm
