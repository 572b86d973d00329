"""Countersink measurement from a telecentric image (no ROS).

From a mono8 image and its scale (mm per pixel):

1. sanity of the image: size, scale, blank or saturated;
2. coarse: on a 4x smaller copy, Otsu's threshold separates the bright
   surface from the dark countersink (cone + bore); connected components
   give the candidate holes (none, cut off by the border, two, or one);
   inside the one, a second Otsu threshold finds the bore;
3. fine: radial intensity profiles on the full image (cv2.remap along rays
   from the coarse centre) around each expected edge; the edge of each ray is
   the peak of the smoothed radial derivative, refined to sub-pixel by a
   parabola through its three samples;
4. robust fit: an algebraic least-squares circle, refitted after rejecting
   points beyond a few median absolute deviations (fibre breakout bites the
   rim outward at some angles), then cv2.fitEllipse on the inliers for the
   ellipticity (a tool not normal to the panel leaves an ellipse);
5. checks of edge sharpness (blur), ellipticity, concentricity and the
   expected diameter ranges; depth = (D_top - d_hole) / (2 tan(angle / 2)).

Every refusal is a Measurement with ``valid = False``, a reason code (the
numbering of cell_msgs/msg/CountersinkMeasurement) and a message: never an
exception for a bad image, never a made-up number.

>>> import numpy as np
>>> measure_countersink(np.zeros((64, 64), np.uint8), 0.01).reason_code == Reason.BLANK
True
"""

from __future__ import annotations

import dataclasses
import enum
import math
import time

import cv2
import numpy as np
import numpy.typing as npt

Image = npt.NDArray[np.uint8]


class Reason(enum.IntEnum):
    """Why a measurement is not valid; the values of CountersinkMeasurement.REASON_*."""

    OK = 0
    BAD_ENCODING = 1
    SIZE_MISMATCH = 2
    BAD_SCALE = 3
    BLANK = 4
    SATURATED = 5
    NO_HOLE = 6
    HOLE_CUT_OFF = 7
    MULTIPLE_HOLES = 8
    BLURRED = 9
    ECCENTRIC = 10
    DIAMETER_OUT_OF_RANGE = 11
    FIT_FAILED = 12


@dataclasses.dataclass(frozen=True)
class MeasureConfig:
    """What the inspector accepts; the defaults suit the simulated cell's camera."""

    tool_angle_deg: float = 100.0
    hole_diameter_range_mm: tuple[float, float] = (4.0, 7.0)
    top_diameter_range_mm: tuple[float, float] = (4.5, 15.5)
    mm_per_pixel_range: tuple[float, float] = (0.001, 0.1)
    max_ellipticity: float = 0.03
    # Largest edge blur (the sigma of a Gaussian-blurred step), px.
    max_edge_sigma_px: float = 6.0
    # Largest rms distance of the edge points from their circle, px; the bore edge lies below
    # the focus (more blur, more noise on its position).
    max_fit_residual_px: float = 1.5
    max_bore_residual_px: float = 3.0
    min_edge_fraction: float = 0.5
    max_center_offset_px: float = 3.0
    rays: int = 256
    min_contrast: float = 15.0


@dataclasses.dataclass(frozen=True)
class Measurement:
    """A countersink measured in one image (or why it could not be)."""

    valid: bool
    reason_code: Reason
    reason: str
    depth_mm: float = math.nan
    top_diameter_mm: float = math.nan
    hole_diameter_mm: float = math.nan
    center_x_px: float = math.nan
    center_y_px: float = math.nan
    ellipticity: float = math.nan
    top_fit_residual_px: float = math.nan
    hole_fit_residual_px: float = math.nan
    top_edge_points: int = 0
    hole_edge_points: int = 0
    mm_per_pixel: float = math.nan
    processing_time_ms: float = 0.0


class _RefusedError(Exception):
    def __init__(self, code: Reason, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclasses.dataclass(frozen=True)
class _Circle:
    x: float
    y: float
    radius: float
    residual_px: float
    points: int
    ellipticity: float
    edge_sigma_px: float


COARSE = 4


# The fine pass looks for each edge within this many pixels of the first pass's.
FINE_HALF_WIDTH_PX = 15.0


def _coarse(image: Image, config: MeasureConfig, scale: float) -> tuple[float, float, float, float]:
    """Centre (x, y) and radii (top, bore) of the one hole in view, full-image pixels."""
    small = cv2.resize(image, (image.shape[1] // COARSE, image.shape[0] // COARSE), interpolation=cv2.INTER_AREA)
    if float(small.std()) < 3.0:
        raise _RefusedError(Reason.BLANK, f'the image is blank (grey level {small.mean():.0f} +- {small.std():.1f})')
    if np.mean(small >= 250) > 0.3:
        raise _RefusedError(Reason.SATURATED, f'{100 * np.mean(small >= 250):.0f} % of the image is saturated')
    _, dark = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
    darker, brighter = float(small[dark > 0].mean()), float(small[dark == 0].mean())
    # A countersink is far darker than the panel; Otsu's split of a bare, textured surface is not.
    if darker > 0.7 * brighter:
        raise _RefusedError(Reason.NO_HOLE, f'nothing in view is much darker than the surface '
                                       f'({darker:.0f} vs {brighter:.0f} grey levels)')
    # The backlit view this inspector reads has a bright panel round a dark cone. Under a ring
    # light the cone shines on a dark panel: the frame of the image is then mostly dark.
    frame = np.concatenate([dark[0], dark[-1], dark[:, 0], dark[:, -1]])
    if np.mean(frame > 0) > 0.5:
        raise _RefusedError(Reason.NO_HOLE, 'inverted contrast: the surface round the image is darker than '
                                            'what it frames (a bright countersink on a dark panel, as a ring '
                                            'light shows it); this inspector measures a dark countersink '
                                            'on a bright panel')
    dark = cv2.morphologyEx(dark, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(dark, connectivity=8)
    low, high = config.top_diameter_range_mm
    pixel_mm = scale * COARSE
    smallest = math.pi * (0.6 * low / 2 / pixel_mm) ** 2
    largest = math.pi * (1.3 * high / 2 / pixel_mm) ** 2
    candidates = [i for i in range(1, count) if smallest <= stats[i, cv2.CC_STAT_AREA] <= largest]
    if not candidates:
        raise _RefusedError(Reason.NO_HOLE, 'no dark countersink of the expected size in view')
    round_ones = [i for i in candidates if _roundness(stats[i]) > 0.5]
    if len(round_ones) > 1:
        raise _RefusedError(Reason.MULTIPLE_HOLES, f'{len(round_ones)} candidate holes in view')
    index = (round_ones or candidates)[0]
    x, y, w, h = (int(v) for v in stats[index, :4])
    if x == 0 or y == 0 or x + w >= small.shape[1] or y + h >= small.shape[0]:
        raise _RefusedError(Reason.HOLE_CUT_OFF, 'the countersink touches the border of the image')
    if not round_ones:
        raise _RefusedError(Reason.NO_HOLE, 'the dark region in view is not a round countersink')
    cx, cy = centroids[index]
    top_radius = math.sqrt(stats[index, cv2.CC_STAT_AREA] / math.pi)
    inside = small[labels == index]
    bore_threshold, _ = cv2.threshold(inside.reshape(-1, 1), 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    bore_area = float(np.count_nonzero(inside < bore_threshold))
    return ((cx + 0.5) * COARSE - 0.5, (cy + 0.5) * COARSE - 0.5, top_radius * COARSE,
            math.sqrt(bore_area / math.pi) * COARSE)


def _roundness(stat: npt.NDArray[np.int32]) -> float:
    """Area over the area of the disc that fills its bounding box (1 for a disc)."""
    w, h, area = int(stat[cv2.CC_STAT_WIDTH]), int(stat[cv2.CC_STAT_HEIGHT]), int(stat[cv2.CC_STAT_AREA])
    return area / (math.pi * max(w, h) ** 2 / 4.0) * min(w, h) / max(w, h)


def _fit_circle(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> tuple[float, float, float]:
    """Algebraic least-squares circle through points: x^2 + y^2 + a x + b y + c = 0."""
    design = np.column_stack([x, y, np.ones_like(x)])
    (a, b, c), *_ = np.linalg.lstsq(design, -(x * x + y * y), rcond=None)
    cx, cy = -a / 2.0, -b / 2.0
    return float(cx), float(cy), float(math.sqrt(max(cx * cx + cy * cy - c, 0.0)))


def _edge(image: Image, cx: float, cy: float, radius: float, *, half_width: float, config: MeasureConfig,
          what: str) -> _Circle:
    """The circle of one edge (dark inside, brighter outside) near ``radius`` around (cx, cy)."""
    step = 0.5
    radii = np.arange(max(radius - half_width, 1.0), radius + half_width, step, dtype=np.float32)
    angles = np.linspace(0.0, 2 * math.pi, config.rays, endpoint=False, dtype=np.float32)
    cos, sin = np.cos(angles)[:, None], np.sin(angles)[:, None]
    map_x = (cx + cos * radii[None, :]).astype(np.float32)
    map_y = (cy + sin * radii[None, :]).astype(np.float32)
    profiles = cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
    smooth = cv2.GaussianBlur(profiles, (0, 0), sigmaX=3.0, sigmaY=0.01)
    gradient = np.gradient(smooth, step, axis=1)
    peak = np.argmax(gradient[:, 2:-2], axis=1) + 2
    rows = np.arange(config.rays)
    g0, g1, g2 = gradient[rows, peak - 1], gradient[rows, peak], gradient[rows, peak + 1]
    curvature = g0 - 2 * g1 + g2
    shift = np.where(curvature < 0, 0.5 * (g0 - g2) / np.where(curvature < 0, curvature, -1.0), 0.0)
    edge_r = radii[peak] + np.clip(shift, -1.0, 1.0) * step
    contrast = np.median(profiles[:, -8:], axis=1) - np.median(profiles[:, :8], axis=1)
    strong = (contrast > config.min_contrast) & (g1 > 0)
    if np.count_nonzero(strong) < config.min_edge_fraction * config.rays:
        raise _RefusedError(Reason.FIT_FAILED, f'the {what} edge is too faint ({np.count_nonzero(strong)} of '
                                           f'{config.rays} rays)')
    # A Gaussian-blurred step of height C has a peak slope C / (sigma sqrt(2 pi)).
    sigma = float(np.median(contrast[strong] / (g1[strong] * math.sqrt(2 * math.pi))))
    # The smoothing of the profiles adds its own width in quadrature.
    edge_sigma = math.sqrt(max(sigma * sigma - 3.0 * 3.0 * step * step, 0.0))
    xs = (cx + cos[:, 0] * edge_r).astype(np.float64)[strong]
    ys = (cy + sin[:, 0] * edge_r).astype(np.float64)[strong]
    keep = np.ones(xs.size, bool)
    for _ in range(4):
        fx, fy, fr = _fit_circle(xs[keep], ys[keep])
        residual = np.hypot(xs - fx, ys - fy) - fr
        spread = 1.4826 * float(np.median(np.abs(residual[keep] - np.median(residual[keep]))))
        new_keep = np.abs(residual) <= max(3.0 * spread, 0.3)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    if np.count_nonzero(keep) < config.min_edge_fraction * config.rays:
        raise _RefusedError(Reason.FIT_FAILED, f'too few consistent {what} edge points ({np.count_nonzero(keep)})')
    fx, fy, fr = _fit_circle(xs[keep], ys[keep])
    residual = np.hypot(xs[keep] - fx, ys[keep] - fy) - fr
    points = np.column_stack([xs[keep], ys[keep]]).astype(np.float32)
    (_, _), (axis_a, axis_b), _ = cv2.fitEllipseDirect(points)
    ellipticity = 1.0 - min(axis_a, axis_b) / max(axis_a, axis_b)
    return _Circle(fx, fy, fr, float(np.sqrt(np.mean(residual**2))), int(np.count_nonzero(keep)),
                   float(ellipticity), edge_sigma)


def measure_countersink(image: Image, mm_per_pixel: float, config: MeasureConfig | None = None) -> Measurement:
    """Measure the countersink in a mono8 image whose scale is ``mm_per_pixel``."""
    config = config or MeasureConfig()
    began = time.perf_counter()
    try:
        result = _measure(image, mm_per_pixel, config)
    except _RefusedError as refusal:
        result = Measurement(False, refusal.code, str(refusal), mm_per_pixel=mm_per_pixel)
    return dataclasses.replace(result, processing_time_ms=(time.perf_counter() - began) * 1000.0)


def _measure(image: Image, scale: float, config: MeasureConfig) -> Measurement:
    if not isinstance(image, np.ndarray) or image.ndim != 2 or image.dtype != np.uint8:
        raise _RefusedError(Reason.BAD_ENCODING, 'expected a 2-D mono8 (uint8) image')
    if min(image.shape) < 32:
        raise _RefusedError(Reason.SIZE_MISMATCH, f'the image is too small ({image.shape[1]} x {image.shape[0]})')
    if not image[-2:].any():  # a transfer cut short and padded: its end is zeros (sensor noise never is)
        filled = np.flatnonzero(image.ravel())
        missing = image.size - (int(filled[-1]) + 1 if filled.size else 0)
        if filled.size:  # (an all-black image is BLANK, below)
            raise _RefusedError(Reason.SIZE_MISMATCH, f'the last {missing} pixels ({missing / image.shape[1]:.0f} '
                                                      'rows) are all 0: a truncated image?')
    low, high = config.mm_per_pixel_range
    if not (isinstance(scale, int | float) and math.isfinite(scale) and low <= scale <= high):
        raise _RefusedError(Reason.BAD_SCALE, f'scale {scale!r} mm/px is missing or outside [{low:g}, {high:g}]')
    cx, cy, top_r, bore_r = _coarse(image, config, scale)
    top = _edge(image, cx, cy, top_r, half_width=max(0.12 * top_r, 25.0), config=config, what='top rim')
    bore = _edge(image, top.x, top.y, bore_r, half_width=max(0.15 * bore_r, 25.0), config=config, what='bore')
    # A second pass around the fitted centre: rays then cross the edges square on.
    top = _edge(image, top.x, top.y, top.radius, half_width=FINE_HALF_WIDTH_PX, config=config, what='top rim')
    bore = _edge(image, top.x, top.y, bore.radius, half_width=FINE_HALF_WIDTH_PX, config=config, what='bore')
    if top.radius - bore.radius < FINE_HALF_WIDTH_PX:
        # One edge found twice: the bore's, with no rim round it in view. A depth near 0 here is no reading.
        raise _RefusedError(Reason.NO_HOLE, f'the top rim and the bore edge are one edge '
                                            f'({top.radius - bore.radius:.1f} px apart): no countersink rim in '
                                            'view (a hole not countersunk, or a countersink wider than the image '
                                            'whose cone fills it)')
    top_mm, bore_mm = 2.0 * top.radius * scale, 2.0 * bore.radius * scale
    depth = (top_mm - bore_mm) / (2.0 * math.tan(math.radians(config.tool_angle_deg) / 2.0))
    figures = dict(depth_mm=depth, top_diameter_mm=top_mm, hole_diameter_mm=bore_mm, center_x_px=top.x,
                   center_y_px=top.y, ellipticity=top.ellipticity, top_fit_residual_px=top.residual_px,
                   hole_fit_residual_px=bore.residual_px, top_edge_points=top.points,
                   hole_edge_points=bore.points, mm_per_pixel=scale)
    refusal = _judge(top, bore, top_mm, bore_mm, config)
    if refusal is not None:
        return Measurement(False, refusal[0], refusal[1], **figures)  # type: ignore[arg-type]
    return Measurement(True, Reason.OK, '', **figures)  # type: ignore[arg-type]


def _judge(top: _Circle, bore: _Circle, top_mm: float, bore_mm: float,
           config: MeasureConfig) -> tuple[Reason, str] | None:
    """The quality checks of a fitted countersink; None when it is a valid measurement."""
    if top.edge_sigma_px > config.max_edge_sigma_px:
        return Reason.BLURRED, f'the top rim is blurred (edge sigma {top.edge_sigma_px:.1f} px)'
    if top.ellipticity > config.max_ellipticity:
        return Reason.ECCENTRIC, (f'the rim is an ellipse (ellipticity {top.ellipticity:.3f} > '
                                  f'{config.max_ellipticity:g}): the tool was not normal to the panel')
    offset = math.hypot(top.x - bore.x, top.y - bore.y)
    if offset > config.max_center_offset_px:
        return Reason.ECCENTRIC, f'the bore is {offset:.1f} px off the centre of the rim'
    if top.residual_px > config.max_fit_residual_px:
        return Reason.FIT_FAILED, f'the top rim is not a circle (rms residual {top.residual_px:.2f} px)'
    if bore.residual_px > config.max_bore_residual_px:
        return Reason.FIT_FAILED, f'the bore edge is not a circle (rms residual {bore.residual_px:.2f} px)'
    for name, value, (low, high) in (('top', top_mm, config.top_diameter_range_mm),
                                     ('bore', bore_mm, config.hole_diameter_range_mm)):
        if not low <= value <= high:
            return Reason.DIAMETER_OUT_OF_RANGE, f'{name} diameter {value:.3f} mm outside [{low:g}, {high:g}] mm'
    return None


def decode_mono8(encoding: str, width: int, height: int, step: int, data: bytes, *,
                 max_bytes: int | None = None) -> Image | Measurement:
    """The pixels of a sensor_msgs/Image's fields as a 2-D array, or the Measurement that refuses them."""
    if encoding not in ('mono8', '8UC1'):  # the same bytes (cv_bridge converts one to the other freely)
        return Measurement(False, Reason.BAD_ENCODING, f'encoding {encoding!r} is not mono8')
    if max_bytes is not None and len(data) > max_bytes:
        return Measurement(False, Reason.SIZE_MISMATCH, f'{len(data)} bytes of image, more than max_image_bytes '
                                                        f'{max_bytes}')
    if width <= 0 or height <= 0 or step < width or len(data) != step * height:
        return Measurement(False, Reason.SIZE_MISMATCH,
                           f'{width} x {height} with step {step} needs {step * height} bytes, got {len(data)}')
    pixels = np.frombuffer(data, np.uint8).reshape(height, step)
    return pixels[:, :width]


def scale_from_camera_info(k: list[float] | npt.NDArray[np.float64] | None) -> float:
    """mm per pixel from a telecentric CameraInfo's K (k[0] = pixels per mm); NaN when missing."""
    if k is None or len(k) != 9 or not math.isfinite(float(k[0])) or float(k[0]) <= 0.0:
        return math.nan
    return 1.0 / float(k[0])
