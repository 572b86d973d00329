"""The rendered images: the rims where the geometry puts them, the field of view, the conditions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from cell_sim.geometry import top_diameter_mm
from cell_sim.renderer import RenderConditions, render_countersink
from cell_sim.scenario import load_scenario

CAMERA = load_scenario().camera
CLEAN = RenderConditions.from_camera(CAMERA, noise_std=0.0, light_gradient=0.0, breakout_severity=0.0)


def edge_radius_px(image: np.ndarray, cx: float, cy: float, angle: float, nominal_px: float) -> float:
    """Where the radial profile crosses halfway between the grey levels on either side (sub-pixel)."""
    radii = np.arange(nominal_px - 40, nominal_px + 40, 0.05)
    xs, ys = cx + radii * math.cos(angle), cy + radii * math.sin(angle)
    profile = ndimage.map_coordinates(image.astype(np.float64), [ys, xs], order=1)
    inner, outer = profile[radii < nominal_px - 15].mean(), profile[radii > nominal_px + 15].mean()
    half = (inner + outer) / 2.0
    above = profile > half
    index = int(np.flatnonzero(above != above[0])[0])
    a, b = profile[index - 1], profile[index]
    return float(radii[index - 1] + (half - a) / (b - a) * 0.05)


@pytest.mark.parametrize('depth_mm', [1.2, 2.0, 2.74, 3.5])
def test_rims_are_where_the_geometry_puts_them(depth_mm: float) -> None:
    top = top_diameter_mm(depth_mm, pilot_diameter_mm=4.8, included_angle_deg=100.0)
    rendered = render_countersink(CAMERA, top_diameter_mm=top, hole_diameter_mm=4.8, offset_mm=(0.3, -0.2),
                                  conditions=CLEAN, rng=np.random.default_rng(5))
    scale = rendered.mm_per_pixel
    for angle in np.linspace(0, 2 * math.pi, 16, endpoint=False):
        for diameter in (top, 4.8):
            nominal = diameter / 2 / scale
            found = edge_radius_px(rendered.image, rendered.center_x_px, rendered.center_y_px, angle, nominal)
            assert found == pytest.approx(nominal, abs=1.0)


def test_the_whole_countersink_is_in_view_with_margin() -> None:
    deepest = top_diameter_mm(3.5, pilot_diameter_mm=4.8, included_angle_deg=100.0)
    field_mm = min(CAMERA.width_px, CAMERA.height_px) * CAMERA.mm_per_pixel
    # Margin on each side at the deepest cut with a 3-sigma centring error.
    margin_mm = (field_mm - deepest) / 2 - 3 * CAMERA.centring_std_mm
    assert margin_mm > 0.5
    assert CAMERA.width_px * CAMERA.height_px >= 1.5e6 and CAMERA.mm_per_pixel <= 0.010


def test_image_is_mono8_with_the_expected_regions() -> None:
    rendered = render_countersink(CAMERA, top_diameter_mm=11.33, hole_diameter_mm=4.8, rng=np.random.default_rng(1))
    image = rendered.image
    assert image.dtype == np.uint8 and image.shape == (CAMERA.height_px, CAMERA.width_px)
    cy, cx = int(rendered.center_y_px), int(rendered.center_x_px)
    assert image[cy - 20:cy + 20, cx - 20:cx + 20].mean() < 40  # dark bore
    ring = int((11.33 + 4.8) / 4 / rendered.mm_per_pixel)
    assert 50 < image[cy, cx + ring - 5:cx + ring + 5].mean() < 140  # machined cone
    assert image[:50, :50].mean() > 130  # CFRP surface


def test_conditions_change_the_image() -> None:
    base = dict(top_diameter_mm=11.0, hole_diameter_mm=4.8)
    dark = render_countersink(CAMERA, conditions=RenderConditions.from_camera(CAMERA, light_level=0.5),
                              rng=np.random.default_rng(2), **base)
    bright = render_countersink(CAMERA, rng=np.random.default_rng(2), **base)
    assert dark.image.mean() < 0.6 * bright.image.mean()
    noisy = render_countersink(CAMERA, conditions=RenderConditions.from_camera(CAMERA, noise_std=20.0),
                               rng=np.random.default_rng(2), **base)
    assert np.std(noisy.image[:40, :40].astype(float)) > np.std(bright.image[:40, :40].astype(float)) + 5
    chipped = render_countersink(CAMERA, conditions=RenderConditions.from_camera(CAMERA, breakout_severity=1.0),
                                 rng=np.random.default_rng(3), **base)
    assert np.count_nonzero(chipped.image != bright.image) > 0
