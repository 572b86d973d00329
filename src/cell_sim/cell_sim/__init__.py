"""cell_sim: the simulated hardware of the countersinking cell.

One node per device, each a thin rclpy adapter (``*_node.py``):

- ``sim_clock``: the graph's simulated time on /clock, at a real-time factor;
- ``master_robot``: the KR360 with spindle end-effector, pressure foot and camera pivot;
- ``slave_robot``: the KR180 holding the anvil behind the panel;
- ``spindle_drive``: the external feed drive that performs a cut;
- ``daq``: the acquisition of the cut's signals as SensorBlock streams;
- ``camera``: the telecentric camera that captures an image of the hole.

The process model (depth errors, signals, images) will live in plain modules
that never import rclpy. The world truth is published under
``sim/`` for the camera and for evaluation only.
"""
