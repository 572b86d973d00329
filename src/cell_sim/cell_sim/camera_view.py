"""What the telecentric camera sees of a hole: the rendering the camera node publishes (no rclpy).

The rim is drawn where it looks in CFRP, off the cone's geometric edge by the rim's definition
(``ProcessModel.rim_offset_mm``): the gauge's own error. Every image is seeded by (scenario seed,
panel, hole, cut, attempt), so the same capture gives the same image wherever it is rendered.
"""

from __future__ import annotations

import numpy as np

from cell_sim.geometry import depth_from_diameters_mm
from cell_sim.process_model import ProcessModel
from cell_sim.renderer import RenderedHole, render_countersink


def visible_top_diameter_mm(model: ProcessModel, panel: int, hole: int, cut: int, depth_mm: float) -> float:
    """The diameter of the rim as the camera sees it after ``cut`` reached ``depth_mm``, mm."""
    return model.top_diameter_mm(depth_mm) + 2.0 * model.rim_offset_mm(model.site(panel, hole), cut)


def gauge_depth_mm(model: ProcessModel, panel: int, hole: int, cut: int, depth_mm: float) -> float:
    """The depth the visible rim implies: what the camera reads, less its image noise, mm."""
    tool = model.scenario.tool
    return depth_from_diameters_mm(visible_top_diameter_mm(model, panel, hole, cut, depth_mm),
                                   tool.pilot_diameter_mm, included_angle_deg=tool.included_angle_deg)


def render_view(model: ProcessModel, panel: int, hole: int, cut: int, depth_mm: float | None, *,
                attempt: int = 0) -> RenderedHole:
    """The image of capture ``attempt`` of a hole after ``cut`` (None or cut 0: the pilot hole only)."""
    scenario = model.scenario
    camera, tool = scenario.camera, scenario.tool
    rng = np.random.default_rng([scenario.seed, panel, hole, cut, attempt, 3])
    offset = rng.normal(0.0, camera.centring_std_mm, 2)
    top = (tool.pilot_diameter_mm if depth_mm is None or cut == 0
           else visible_top_diameter_mm(model, panel, hole, cut, depth_mm))
    return render_countersink(camera, top_diameter_mm=top, hole_diameter_mm=tool.pilot_diameter_mm,
                              offset_mm=(float(offset[0]), float(offset[1])), rng=rng)
