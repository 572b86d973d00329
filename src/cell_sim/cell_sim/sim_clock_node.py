"""sim_clock: publishes the graph's simulated time on /clock.

Simulated time advances at ``real_time_factor`` times wall time (1 = real
time; campaigns run faster) and is published ``publish_rate_hz`` times per
wall second. Every other node of the cell runs with ``use_sim_time: true``;
this node is the time source and always runs on wall time.
"""

from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from cell_common.node_main import run_node
from cell_common.parameters import descriptor

MAX_REAL_TIME_FACTOR = 10_000.0


class SimClock(Node):
    """Publishes rosgraph_msgs/Clock from a wall-time driven simulated clock."""

    def __init__(self) -> None:
        super().__init__('sim_clock')
        self.declare_parameter(
            'real_time_factor', 1.0,
            descriptor('Simulated seconds per wall second (1 = real time).', (0.01, MAX_REAL_TIME_FACTOR)))
        self.declare_parameter(
            'publish_rate_hz', 100.0,
            descriptor('How often /clock is published, per wall second.', (1.0, 2000.0), read_only=True))
        self.declare_parameter(
            'start_time_s', 0.0,
            descriptor('Simulated time at start, s.', (0.0, 1.0e9), read_only=True))
        if self.get_parameter('use_sim_time').value:
            raise ValueError('sim_clock is the time source: it cannot run with use_sim_time')
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._real_time_factor = float(self.get_parameter('real_time_factor').value)
        self._sim_time_ns = int(float(self.get_parameter('start_time_s').value) * 1e9)
        self._last_wall_ns = time.monotonic_ns()
        # rclpy's time source subscribes to /clock best-effort with depth 1.
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._publisher = self.create_publisher(Clock, '/clock', qos)
        period_s = 1.0 / float(self.get_parameter('publish_rate_hz').value)
        self._timer = self.create_timer(period_s, self._tick)

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == 'use_sim_time' and parameter.value:
                return SetParametersResult(
                    successful=False, reason='sim_clock is the time source: use_sim_time must stay false')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'real_time_factor':
                self._real_time_factor = float(parameter.value)

    def _tick(self) -> None:
        wall_ns = time.monotonic_ns()
        self._sim_time_ns += int((wall_ns - self._last_wall_ns) * self._real_time_factor)
        self._last_wall_ns = wall_ns
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(self._sim_time_ns, 1_000_000_000)
        self._publisher.publish(message)


def main(args: list[str] | None = None) -> None:
    run_node(SimClock, args)
