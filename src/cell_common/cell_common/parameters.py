"""Parameter descriptors with their ranges, as rclpy declares them.

>>> descriptor('Spindle speed, rev/min.', (1.0, 1e5)).floating_point_range[0].to_value
100000.0
>>> descriptor('Flutes.', (1, 16), read_only=True).integer_range[0].from_value
1
"""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def descriptor(description: str, bounds: tuple[float, float] | None = None, *, integer: bool | None = None,
               read_only: bool = False) -> ParameterDescriptor:
    """A descriptor; the range is an integer one for an ``integer`` parameter (by default: when both
    bounds are ints), else a floating-point one."""
    result = ParameterDescriptor(description=description, read_only=read_only)
    if bounds is None:
        return result
    low, high = bounds
    if integer is None:
        integer = isinstance(low, int) and isinstance(high, int)
    if integer:
        result.integer_range = [IntegerRange(from_value=int(low), to_value=int(high), step=1)]
    else:
        result.floating_point_range = [FloatingPointRange(from_value=float(low), to_value=float(high))]
    return result
