"""Where the robots are: TCP positions over the panel and a smooth stand-in for joint angles.

Not a robot model: enough to stream plausible JointState and TCP poses and to
time moves by distance.
"""

from __future__ import annotations

import math

from cell_sim.process_model import HoleSite
from cell_sim.scenario import Layout

HOME_MM = (900.0, 0.0, 1400.0)
# The slave works from behind the panel.
SLAVE_STANDOFF_MM = 350.0


def tcp_position_mm(layout: Layout, site: HoleSite | None, *, slave: bool = False) -> tuple[float, float, float]:
    """TCP position in the cell frame at a hole (or home when ``site`` is None), mm."""
    if site is None:
        x, y, z = HOME_MM
        return (x, -y if slave else y, z)
    x = layout.fixture_x_mm + (SLAVE_STANDOFF_MM if slave else 0.0)
    return (x, layout.fixture_y_mm + site.x_mm, layout.fixture_z_mm + site.y_mm)


def joint_angles_rad(position_mm: tuple[float, float, float]) -> list[float]:
    """Six joint angles that vary smoothly with the TCP position (a stand-in for inverse kinematics)."""
    x, y, z = (c / 1000.0 for c in position_mm)
    reach = math.hypot(x, y)
    a1 = math.atan2(y, x)
    a2 = -math.pi / 2 + 0.6 * math.atan2(z - 0.8, reach)
    a3 = math.pi / 2 - 0.8 * (reach - 1.0)
    a4 = 0.1 * a1
    a5 = math.pi / 2 - a2 - a3
    a6 = -a1
    return [a1, a2, a3, a4, a5, a6]


def interpolate(start: tuple[float, float, float], end: tuple[float, float, float],
                fraction: float) -> tuple[float, float, float]:
    """A point of a straight move with a smooth (cosine) velocity profile."""
    s = 0.5 - 0.5 * math.cos(math.pi * min(max(fraction, 0.0), 1.0))
    return (start[0] + s * (end[0] - start[0]), start[1] + s * (end[1] - start[1]),
            start[2] + s * (end[2] - start[2]))


def distance_mm(a: tuple[float, float, float], b: tuple[float, float, float]) -> float:
    return math.dist(a, b)
