"""The geometry of a countersink cut by a cone in a pilot hole.

Depth is the axial depth of the cone below the panel surface. With the
tool's half angle a (50 deg for a 100 deg tool), t = tan(a) and the pilot
radius r:

- top diameter: D = 2 r + 2 z t;
- material removed down to depth z: V(z) = pi (r t z^2 + t^2 z^3 / 3);
- removal per unit of advance: A(z) = dV/dz = pi (2 r t z + t^2 z^2).

>>> round(top_diameter_mm(2.0, pilot_diameter_mm=4.8, included_angle_deg=100.0), 2)
9.57
>>> round(removed_volume_mm3(2.0, pilot_diameter_mm=4.8, included_angle_deg=100.0), 1)
47.8
>>> round(depth_from_diameters_mm(9.5670, 4.8, included_angle_deg=100.0), 3)
2.0
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


def _tan_half(included_angle_deg: float) -> float:
    return math.tan(math.radians(included_angle_deg) / 2.0)


def top_diameter_mm(depth_mm: float, *, pilot_diameter_mm: float, included_angle_deg: float) -> float:
    """Diameter of the countersink at the surface, mm."""
    return pilot_diameter_mm + 2.0 * max(depth_mm, 0.0) * _tan_half(included_angle_deg)


def depth_from_diameters_mm(top_mm: float, hole_mm: float, *, included_angle_deg: float) -> float:
    """Axial depth from the top and bore diameters, mm: (D - d) / (2 tan(angle / 2))."""
    return (top_mm - hole_mm) / (2.0 * _tan_half(included_angle_deg))


def removed_volume_mm3(depth_mm: float | npt.NDArray[np.float64], *, pilot_diameter_mm: float,
                       included_angle_deg: float) -> float | npt.NDArray[np.float64]:
    """Material the cone has removed from the pilot hole at depth ``depth_mm`` (0 above the surface)."""
    z = np.maximum(depth_mm, 0.0)
    r, t = pilot_diameter_mm / 2.0, _tan_half(included_angle_deg)
    volume = math.pi * (r * t * z**2 + t**2 * z**3 / 3.0)
    return float(volume) if np.ndim(volume) == 0 else volume


def removal_area_mm2(depth_mm: float | npt.NDArray[np.float64], *, pilot_diameter_mm: float,
                     included_angle_deg: float) -> float | npt.NDArray[np.float64]:
    """dV/dz: volume removed per mm of advance at depth ``depth_mm``, mm^2 (0 above the surface)."""
    z = np.maximum(depth_mm, 0.0)
    r, t = pilot_diameter_mm / 2.0, _tan_half(included_angle_deg)
    area = math.pi * (2.0 * r * t * z + t**2 * z**2)
    return float(area) if np.ndim(area) == 0 else area
