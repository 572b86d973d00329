"""The measurement against the simulator's truth on rendered images, and every bad image."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from cell_msgs.msg import CountersinkMeasurement

from cell_sim.geometry import top_diameter_mm
from cell_sim.renderer import RenderConditions, render_countersink
from cell_sim.scenario import load_scenario
from inspection.measure import MeasureConfig, Reason, decode_mono8, measure_countersink, scale_from_camera_info

CAMERA = load_scenario().camera
PILOT = 4.8
# The accuracy asked of the inspector: five times better than the paper's +-0.05 mm gauge.
DEPTH_TOLERANCE_MM = 0.01


def render(depth: float, seed: int = 0, offset: tuple[float, float] = (0.0, 0.0), **conditions: float) -> np.ndarray:
    top = top_diameter_mm(depth, pilot_diameter_mm=PILOT, included_angle_deg=100.0)
    return render_countersink(CAMERA, top_diameter_mm=top, hole_diameter_mm=PILOT, offset_mm=offset,
                              conditions=RenderConditions.from_camera(CAMERA, **conditions),
                              rng=np.random.default_rng(seed)).image


@pytest.mark.parametrize('depth', [1.2, 1.6, 2.0, 2.4, 2.74, 3.1, 3.5])
def test_depth_across_the_range(depth: float) -> None:
    measurement = measure_countersink(render(depth, seed=int(depth * 100), offset=(0.2, -0.1)), CAMERA.mm_per_pixel)
    assert measurement.valid, measurement.reason
    assert measurement.depth_mm == pytest.approx(depth, abs=DEPTH_TOLERANCE_MM)
    assert measurement.hole_diameter_mm == pytest.approx(PILOT, abs=0.02)
    assert measurement.top_edge_points > 100 and measurement.hole_edge_points > 100


@pytest.mark.parametrize('conditions', [
    {'light_level': 0.6}, {'light_level': 1.3}, {'noise_std': 8.0}, {'blur_sigma_px': 2.5},
    {'bore_blur_sigma_px': 4.0}, {'breakout_severity': 1.0}, {'light_gradient': 0.35},
], ids=lambda c: ','.join(f'{k}={v}' for k, v in c.items()))
def test_depth_across_rendering_conditions(conditions: dict[str, float]) -> None:
    for seed, depth in enumerate((1.5, 2.74, 3.3)):
        image = render(depth, seed=seed, offset=(-0.3, 0.25), **conditions)
        measurement = measure_countersink(image, CAMERA.mm_per_pixel)
        assert measurement.valid, measurement.reason
        assert measurement.depth_mm == pytest.approx(depth, abs=DEPTH_TOLERANCE_MM)


@pytest.mark.parametrize('offset', [(0.0, 0.0), (0.6, 0.0), (-0.4, 0.5)])
def test_centre_follows_the_centring_error(offset: tuple[float, float]) -> None:
    measurement = measure_countersink(render(2.74, offset=offset), CAMERA.mm_per_pixel)
    assert measurement.valid
    centre = ((CAMERA.width_px - 1) / 2 + offset[0] / CAMERA.mm_per_pixel,
              (CAMERA.height_px - 1) / 2 + offset[1] / CAMERA.mm_per_pixel)
    assert measurement.center_x_px == pytest.approx(centre[0], abs=0.5)
    assert measurement.center_y_px == pytest.approx(centre[1], abs=0.5)
    assert measurement.ellipticity < 0.005


def two_holes() -> np.ndarray:
    images = [render_countersink(CAMERA, top_diameter_mm=6.0, hole_diameter_mm=PILOT, offset_mm=(x, 0.0),
                                 rng=np.random.default_rng(9)).image for x in (-4.0, 4.0)]
    return np.minimum(*images)


def squeezed() -> np.ndarray:
    image = render(2.74)
    narrow = cv2.resize(image, (int(image.shape[1] * 0.94), image.shape[0]), interpolation=cv2.INTER_LINEAR)
    canvas = np.full_like(image, int(np.median(image[:50, :50])))
    canvas[:, :narrow.shape[1]] = narrow
    return canvas


def zero_padded() -> np.ndarray:
    image = render(2.74)
    image[1200:] = 0  # the end of a transfer cut short
    return image


@pytest.mark.parametrize(('make_image', 'scale', 'reason'), [
    (lambda: np.zeros((1600, 1600), np.uint8), 0.01, Reason.BLANK),
    (lambda: np.full((1600, 1600), 128, np.uint8), 0.01, Reason.BLANK),
    (lambda: render(2.74, light_level=3.0), 0.01, Reason.SATURATED),
    (lambda: render_countersink(CAMERA, top_diameter_mm=0.2, hole_diameter_mm=0.1,
                                rng=np.random.default_rng(1)).image, 0.01, Reason.NO_HOLE),
    (lambda: render(2.74, offset=(4.0, 0.0)), 0.01, Reason.HOLE_CUT_OFF),
    (two_holes, 0.01, Reason.MULTIPLE_HOLES),
    (lambda: render(2.74, blur_sigma_px=14.0), 0.01, Reason.BLURRED),
    (squeezed, 0.01, Reason.ECCENTRIC),
    (lambda: render(2.74), 0.0, Reason.BAD_SCALE),
    (lambda: render(2.74), math.nan, Reason.BAD_SCALE),
    (lambda: render(2.74), 1.0, Reason.BAD_SCALE),
    (lambda: np.zeros((1600, 1600, 3), np.uint8), 0.01, Reason.BAD_ENCODING),
    (lambda: np.zeros((1600, 1600), np.uint16), 0.01, Reason.BAD_ENCODING),
    (lambda: np.zeros((16, 16), np.uint8), 0.01, Reason.SIZE_MISMATCH),
    (zero_padded, 0.01, Reason.SIZE_MISMATCH),
    (lambda: render(2.74), None, Reason.BAD_SCALE),
    # The bore alone, no rim round it: each was a valid depth of 0.000 mm.
    (lambda: render(0.0), 0.01, Reason.NO_HOLE),
    (lambda: render(3.5)[300:1300, 300:1300], 0.01, Reason.NO_HOLE),  # a 10 mm field, a 13.1 mm countersink
], ids=['black', 'uniform', 'saturated', 'no-hole', 'cut-off', 'two-holes', 'blurred', 'eccentric',
        'scale-zero', 'scale-nan', 'scale-absurd', 'rgb', 'uint16', 'tiny', 'zero-padded', 'scale-none',
        'not-countersunk', 'cone-fills-view'])
def test_bad_images_are_refused_with_their_reason(make_image: object, scale: float, reason: Reason) -> None:
    measurement = measure_countersink(make_image(), scale)  # type: ignore[operator]
    assert not measurement.valid
    assert measurement.reason_code == reason, measurement.reason
    assert measurement.reason  # a message, never empty


def test_diameters_outside_the_expected_ranges() -> None:
    narrow = MeasureConfig(hole_diameter_range_mm=(5.0, 7.0))
    measurement = measure_countersink(render(2.0), CAMERA.mm_per_pixel, narrow)
    assert not measurement.valid and measurement.reason_code == Reason.DIAMETER_OUT_OF_RANGE
    assert 'bore diameter' in measurement.reason
    # A refused measurement still reports what was fitted, flagged invalid.
    assert measurement.hole_diameter_mm == pytest.approx(PILOT, abs=0.02)


def test_the_tool_angle_is_a_parameter() -> None:
    image = render(2.0)
    standard = measure_countersink(image, CAMERA.mm_per_pixel)
    other = measure_countersink(image, CAMERA.mm_per_pixel, MeasureConfig(tool_angle_deg=90.0))
    assert other.depth_mm == pytest.approx(standard.depth_mm * math.tan(math.radians(50)), rel=1e-6)


def test_image_message_fields_are_checked() -> None:
    good = decode_mono8('mono8', 4, 2, 6, bytes(range(12)))
    assert isinstance(good, np.ndarray) and good.shape == (2, 4) and good[1, 0] == 6
    assert isinstance(decode_mono8('8UC1', 4, 2, 6, bytes(range(12))), np.ndarray)  # the same bytes
    rgb = decode_mono8('rgb8', 4, 2, 12, bytes(24))
    assert not isinstance(rgb, np.ndarray) and rgb.reason_code == Reason.BAD_ENCODING
    short = decode_mono8('mono8', 4, 2, 4, bytes(7))
    assert not isinstance(short, np.ndarray) and short.reason_code == Reason.SIZE_MISMATCH


def test_scale_from_camera_info() -> None:
    assert scale_from_camera_info([100.0, 0, 800, 0, 100.0, 800, 0, 0, 1]) == pytest.approx(0.01)
    assert math.isnan(scale_from_camera_info([0.0] * 9))
    assert math.isnan(scale_from_camera_info([]))


def test_reason_codes_are_those_of_the_message() -> None:
    for reason in Reason:
        assert getattr(CountersinkMeasurement, f'REASON_{reason.name}') == reason.value
