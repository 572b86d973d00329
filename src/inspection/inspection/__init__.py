"""inspection: countersink measurement from telecentric images.

- a pure measurement library (no rclpy) that finds the hole, fits
  the top rim and the bore edge and returns the depth with a validity flag and
  a reason;
- ``inspector_node``: the rclpy adapter (image in, CountersinkMeasurement out,
  and an on-demand Inspect action).

The inspector reads only images and their scale, never the simulator's truth.
"""
