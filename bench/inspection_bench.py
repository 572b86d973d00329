"""Benchmark of the countersink measurement. Prints its figures; the last line is one JSON object.

Renders 300 holes with the simulator's telecentric renderer (depths uniform in 1.2-3.5 mm, centring
error, and every rendering condition varied around the scenario's camera: light level, noise, blur,
bore blur, breakout, uneven light) and measures each with

- inspection.measure (ours): depth error against the rendered truth, time per image on one core;
- the baseline, side by side on the same images: cv2.HoughCircles on a 2x smaller copy for the centre
  and both radii (HOUGH_GRADIENT_ALT), depth = (D - d) / (2 tan 50 deg).

JSON: depth_rmse_mm, depth_max_abs_mm, ms_per_image_p50, ms_per_image_p95, image_megapixels,
valid_fraction, and baseline_* for the same figures.

Run: tools/in_workspace.sh python bench/inspection_bench.py [--holes 300]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import cv2
import numpy as np

from cell_sim.geometry import top_diameter_mm
from cell_sim.renderer import RenderConditions, render_countersink
from cell_sim.scenario import load_scenario
from inspection.measure import measure_countersink

TAN_HALF = math.tan(math.radians(50.0))


def hough_depth(image: np.ndarray, mm_per_pixel: float) -> float:
    """The baseline: HoughCircles radii of the rim and the bore (NaN when it finds neither)."""
    small = cv2.resize(image, (image.shape[1] // 2, image.shape[0] // 2), interpolation=cv2.INTER_AREA)
    scale = 2 * mm_per_pixel
    found = []
    for low_mm, high_mm in ((4.0, 6.5), (6.5, 15.0)):
        circles = cv2.HoughCircles(small, cv2.HOUGH_GRADIENT_ALT, dp=1.5, minDist=50, param1=200, param2=0.8,
                                   minRadius=int(low_mm / 2 / scale), maxRadius=int(high_mm / 2 / scale))
        if circles is None:
            return math.nan
        found.append(float(circles[0, 0, 2]) * 2 * scale)
    bore, top = found
    return (top - bore) / (2 * TAN_HALF)


def summary(errors: list[float], times: list[float], total: int) -> dict[str, float]:
    finite = np.array([e for e in errors if math.isfinite(e)])
    return {
        'depth_rmse_mm': float(np.sqrt(np.mean(finite**2))) if finite.size else math.nan,
        'depth_max_abs_mm': float(np.max(np.abs(finite))) if finite.size else math.nan,
        'ms_per_image_p50': float(np.percentile(times, 50)),
        'ms_per_image_p95': float(np.percentile(times, 95)),
        'valid_fraction': finite.size / total,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--holes', type=int, default=300)
    parser.add_argument('--seed', type=int, default=4)
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one core, as the target says
    camera = load_scenario().camera
    rng = np.random.default_rng(args.seed)
    ours_errors, ours_times, base_errors, base_times = [], [], [], []
    for index in range(args.holes):
        depth = rng.uniform(1.2, 3.5)
        conditions = RenderConditions.from_camera(
            camera, light_level=rng.uniform(0.7, 1.25), noise_std=rng.uniform(1.0, 7.0),
            blur_sigma_px=rng.uniform(0.8, 2.2), bore_blur_sigma_px=rng.uniform(1.5, 3.5),
            breakout_severity=rng.uniform(0.0, 1.0), light_gradient=rng.uniform(0.0, 0.3))
        offset = tuple(rng.normal(0.0, camera.centring_std_mm, 2))
        rendered = render_countersink(
            camera, top_diameter_mm=top_diameter_mm(depth, pilot_diameter_mm=4.8, included_angle_deg=100.0),
            hole_diameter_mm=4.8, offset_mm=(float(offset[0]), float(offset[1])), conditions=conditions, rng=rng)
        began = time.process_time()
        measurement = measure_countersink(rendered.image, camera.mm_per_pixel)
        ours_times.append((time.process_time() - began) * 1000.0)
        ours_errors.append(measurement.depth_mm - depth if measurement.valid else math.nan)
        began = time.process_time()
        baseline = hough_depth(rendered.image, camera.mm_per_pixel)
        base_times.append((time.process_time() - began) * 1000.0)
        base_errors.append(baseline - depth)
        if (index + 1) % 50 == 0:
            print(f'{index + 1:4d}/{args.holes} holes measured', flush=True)
    ours = summary(ours_errors, ours_times, args.holes)
    base = summary(base_errors, base_times, args.holes)
    megapixels = camera.width_px * camera.height_px / 1e6
    print(f'{"":24} {"ours":>10} {"HoughCircles":>13} {"ratio":>8}')
    for key in ('depth_rmse_mm', 'depth_max_abs_mm', 'ms_per_image_p50', 'ms_per_image_p95', 'valid_fraction'):
        ratio = base[key] / ours[key] if ours[key] else math.nan
        print(f'{key:24} {ours[key]:10.4f} {base[key]:13.4f} {ratio:8.1f}')
    print(f'images: {args.holes} x {megapixels:.2f} Mpx; targets: rmse <= 0.01 mm, max <= 0.03 mm, p50 <= 20 ms')
    print(json.dumps({**{k: round(v, 5) for k, v in ours.items()}, 'image_megapixels': round(megapixels, 2),
                      'holes': args.holes,
                      **{f'baseline_{k}': round(v, 5) for k, v in base.items()}}))


if __name__ == '__main__':
    main()
