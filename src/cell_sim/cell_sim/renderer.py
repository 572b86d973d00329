"""The telecentric image of a countersunk hole (mono8).

A telecentric lens sees the hole orthographically at a fixed scale
(``mm_per_pixel``), whatever its distance. Under the coaxial light:

- the bore (the pilot hole) is dark;
- the machined cone ring is darker than the surface, its brightness varying
  around the circumference with the fibre direction, with machining marks;
- the CFRP surface shows the weave of its tows and resin gloss;
- the top rim has fibre breakout and chipping: small outward bites;
- the lens blurs the top rim (in focus) a little and the bore edge (2-3 mm
  lower) more; the light is uneven; the sensor adds noise.

Edges are drawn as Gaussian-blurred steps whose half-intensity lies exactly on
the geometric circle, so the truth of a rendered image is known to a small
fraction of a pixel: the rim of the cone (breakout aside) is a circle of the
cone's top diameter, the bore edge one of the pilot diameter.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import cv2
import numpy as np
import numpy.typing as npt
from scipy.special import ndtr

from cell_sim.scenario import CameraModel

SURFACE_LEVEL, CONE_LEVEL, BORE_LEVEL = 175.0, 95.0, 18.0
TEXTURE_STEP = 8    # the weave and gloss are computed on a grid this many pixels apart
STEP_REACH = 7.0    # sigmas from an edge beyond which its blurred step is exactly 0 or 1 in float32


@dataclasses.dataclass(frozen=True)
class RenderConditions:
    """How an image is taken; the defaults of a scenario come from its camera section."""

    light_level: float
    light_gradient: float
    noise_std: float
    blur_sigma_px: float
    bore_blur_sigma_px: float
    breakout_severity: float

    @classmethod
    def from_camera(cls, camera: CameraModel, **changes: float) -> RenderConditions:
        base = cls(camera.light_level, camera.light_gradient, camera.noise_std, camera.blur_sigma_px,
                   camera.bore_blur_sigma_px, camera.breakout_severity)
        return dataclasses.replace(base, **changes)


@dataclasses.dataclass(frozen=True)
class RenderedHole:
    """An image and the truth of what it shows."""

    image: npt.NDArray[np.uint8]
    mm_per_pixel: float
    center_x_px: float
    center_y_px: float
    top_diameter_mm: float
    hole_diameter_mm: float


def _breakout_table_mm(severity: float, rng: np.random.Generator, bins: int = 4096) -> npt.NDArray[np.float32]:
    """Outward bites of the rim (chips of fibre) as a function of angle, mm, over ``bins`` angles."""
    angles = np.linspace(-math.pi, math.pi, bins, endpoint=False)
    bite = np.zeros(bins)
    for _ in range(rng.poisson(6.0 * severity)):
        centre = rng.uniform(-math.pi, math.pi)
        width = rng.uniform(0.02, 0.12)  # rad
        depth = rng.uniform(0.01, 0.05) * severity / 0.5
        distance = np.angle(np.exp(1j * (angles - centre)))
        bite += depth * np.exp(-0.5 * (distance / width) ** 2)
    return bite.astype(np.float32)


def _texture(shape: tuple[int, int], mm_per_pixel: float, rng: np.random.Generator) -> npt.NDArray[np.float32]:
    """CFRP weave with resin gloss, as a multiplicative factor around 1.

    Both vary over millimetres (1.6 mm tows, hundreds of pixels), so they are computed on a grid
    ``TEXTURE_STEP`` times coarser and interpolated: the same surface for a tenth of the work.
    """
    height, width = shape
    small = (max(height // TEXTURE_STEP, 2), max(width // TEXTURE_STEP, 2))
    x = np.arange(small[1], dtype=np.float32) * np.float32(mm_per_pixel * width / small[1])
    y = np.arange(small[0], dtype=np.float32) * np.float32(mm_per_pixel * height / small[0])
    angle, wave = rng.uniform(0, math.pi), np.float32(2 * math.pi / 1.6)  # 1.6 mm tows
    c, s = math.cos(angle), math.sin(angle)

    def rotated_sine(ax: float, ay: float) -> npt.NDArray[np.float32]:
        # sin(k (ax x + ay y)) = sin(k ax x) cos(k ay y) + cos(k ax x) sin(k ay y): two outer products.
        px, py = wave * ax * x, wave * ay * y
        return np.outer(np.cos(py), np.sin(px)) + np.outer(np.sin(py), np.cos(px))

    weave = np.tanh(3.0 * rotated_sine(c, s) * rotated_sine(-s, c))
    coarse = rng.normal(0.0, 1.0, (9, 9)).astype(np.float32)
    gloss = cv2.resize(coarse, (small[1], small[0]), interpolation=cv2.INTER_CUBIC)
    factor = (1.0 + 0.07 * weave + 0.05 * gloss).astype(np.float32)
    return cv2.resize(factor, (width, height), interpolation=cv2.INTER_LINEAR)


def _blurred_step(distance_px: npt.NDArray[np.float32], sigma_px: float) -> npt.NDArray[np.float32]:
    """ndtr(distance / sigma): 1 inside an edge, 0 outside, the Gaussian-blurred step across it.

    Beyond ``STEP_REACH`` sigmas the step is 0 or 1 to float32 precision, so ndtr is evaluated only
    in the band along the edge (a few percent of the pixels). ``distance_px`` is overwritten.
    """
    argument = np.divide(distance_px, np.float32(max(sigma_px, 1e-3)), out=distance_px)
    step = (argument > 0).astype(np.float32)
    band = np.flatnonzero(np.abs(argument) < STEP_REACH)
    step.flat[band] = ndtr(argument.flat[band])
    return step


@functools.lru_cache(maxsize=4)
def _light(height: int, width: int, level: float, gradient: float) -> npt.NDArray[np.float32]:
    """The uneven light over the field as a factor per pixel: the same for every image."""
    ramp_x = gradient * (np.arange(width, dtype=np.float32) - width / 2.0) / width
    ramp_y = 0.5 * gradient * (np.arange(height, dtype=np.float32) - height / 2.0) / height
    light = (np.float32(level) * (1.0 + np.add.outer(ramp_y, ramp_x))).astype(np.float32, copy=False)
    light.setflags(write=False)
    return light


def _sensor_noise(shape: tuple[int, ...], std: float, rng: np.random.Generator) -> npt.NDArray[np.float32]:
    """White Gaussian noise: OpenCV's generator (3.5x numpy's speed here), seeded from ``rng``."""
    noise = np.empty(shape, dtype=np.float32)
    cv2.setRNGSeed(int(rng.integers(1, 2**31)))
    cv2.randn(noise, np.zeros(1), np.full(1, float(std)))
    return noise


def render_countersink(camera: CameraModel, *, top_diameter_mm: float, hole_diameter_mm: float,
                       offset_mm: tuple[float, float] = (0.0, 0.0), conditions: RenderConditions | None = None,
                       rng: np.random.Generator | None = None) -> RenderedHole:
    """Render one hole; ``offset_mm`` moves its centre off the optical axis (x right, y down)."""
    conditions = conditions or RenderConditions.from_camera(camera)
    rng = rng or np.random.default_rng()
    height, width = camera.height_px, camera.width_px
    scale = camera.mm_per_pixel
    cx = (width - 1) / 2.0 + offset_mm[0] / scale
    cy = (height - 1) / 2.0 + offset_mm[1] / scale
    bites = _breakout_table_mm(conditions.breakout_severity, rng)
    image = SURFACE_LEVEL * _texture((height, width), scale, rng)

    # The hole only changes the pixels near it: draw it in its bounding box.
    reach = (top_diameter_mm / 2.0 + float(bites.max())) / scale + 6.0 * conditions.blur_sigma_px + 2.0
    x0, x1 = max(int(cx - reach), 0), min(int(cx + reach) + 2, width)
    y0, y1 = max(int(cy - reach), 0), min(int(cy + reach) + 2, height)
    if x0 < x1 and y0 < y1:
        dx = np.arange(x0, x1, dtype=np.float32) - np.float32(cx)
        dy = np.arange(y0, y1, dtype=np.float32) - np.float32(cy)
        shape = (dy.size, dx.size)
        xs = np.ascontiguousarray(np.broadcast_to(dx[None, :], shape))
        ys = np.ascontiguousarray(np.broadcast_to(dy[:, None], shape))
        radius_px, angles = cv2.cartToPolar(xs, ys)  # angles in [0, 2 pi)
        # The rim's radius at each angle, from a table of the bites (the same float32 sums per bin).
        rim_px = top_diameter_mm / 2.0 / scale + bites / scale
        bins = (angles * (bites.size / (2 * math.pi))).astype(np.int32)
        top_px = np.take(rim_px, bins, mode='wrap')
        bore_px = hole_diameter_mm / 2.0 / scale
        inside_top = _blurred_step(np.subtract(top_px, radius_px, out=top_px), conditions.blur_sigma_px)
        inside_bore = _blurred_step(np.float32(bore_px) - radius_px, conditions.bore_blur_sigma_px)
        fibre = rng.uniform(0, math.pi)
        marks = np.sin(radius_px * np.float32(2 * math.pi * scale / 0.06) + np.float32(rng.uniform(0, 2 * math.pi)))
        cone = CONE_LEVEL * (1.0 + 0.25 * np.cos(2.0 * (angles - np.float32(fibre))) + 0.04 * marks)
        surface = image[y0:y1, x0:x1]
        # surface + (cone - surface) * inside_top + (BORE_LEVEL - cone) * inside_bore, in place.
        blended = np.subtract(cone, surface)
        blended *= inside_top
        blended += surface
        np.subtract(np.float32(BORE_LEVEL), cone, out=cone)
        cone *= inside_bore
        blended += cone
        image[y0:y1, x0:x1] = blended

    image *= _light(height, width, float(conditions.light_level), float(conditions.light_gradient))
    image += _sensor_noise(image.shape, conditions.noise_std, rng)
    np.clip(image, 0, 255, out=image)
    return RenderedHole(
        image=image.astype(np.uint8), mm_per_pixel=scale, center_x_px=cx, center_y_px=cy,
        top_diameter_mm=top_diameter_mm, hole_diameter_mm=hole_diameter_mm)
