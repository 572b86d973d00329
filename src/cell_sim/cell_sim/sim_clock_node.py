"""sim_clock: publishes the graph's simulated time on /clock.

Simulated time advances at ``real_time_factor`` times wall time (1 = real
time; campaigns run faster) and is published ``publish_rate_hz`` times per
wall second. Every other node of the cell runs with ``use_sim_time: true``;
this node is the time source and always runs on wall time.

``real_time_factor: 0`` runs the clock as fast as the graph keeps up
(``cell run --rtf max``): the devices hold it on ``/clock_holds``
(cell_sim.clock_holds), and the clock goes at once to the earliest time any
hold names, and waits there until that hold moves or ends; the end of every
simulated wait is such a hold, so simulated durations stay exact while their
wall time shrinks to a message's round trip. With nothing held (the graph
computes) it moves ``max_step_s`` per tick. Every tick republishes the time,
held or not, so a node that acts on /clock always gets one.

With ``time_file`` the clock can be restarted (cell_sim.clock_restart): it writes each time there,
with the holds standing then, before publishing it and, started on an existing file, goes on from
that time (or ``start_time_s``, if later). At ``real_time_factor: 0`` a clock so restarted must pass
no hold that stands, and it can hear a hold only once the holder's publisher has matched its
subscription, which took over 2 s in the cell (a fixed 2 s wait was passed so). So it takes back the
holds of the file, each standing until its holder renews or releases it or ``REJOIN_MAX_S`` passes
(released while no clock listened), and it stands still until it has matched as many publishers of
``/clock_holds`` as the clock that died had (the file says how many) and every one the graph shows,
and ``REJOIN_QUIET_S`` (two renewals of every hold) has passed since the last match; at most
``REJOIN_MAX_S``. A watchdog (``watchdog_s``) ends a clock whose
ticks stop, so that a launcher restarts it.
"""

from __future__ import annotations

import time
from pathlib import Path

from cell_msgs.msg import ClockHold
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_sim.clock_holds import HOLDS_QOS, HOLDS_TOPIC, RENEW_PERIOD_S, HoldTable, next_time_ns
from cell_sim.clock_restart import KeptTime, TimeFile, TimeFileError, Watchdog

MAX_REAL_TIME_FACTOR = 10_000.0
MIN_REAL_TIME_FACTOR = 0.01
# A clock held this long (wall time, s) at --rtf max says who holds it.
HELD_WARNING_S = 2.0
# A restarted clock at --rtf max stands this long (wall, s) after its last match of a holds
# publisher (two renewal periods of the holds), and never longer than REJOIN_MAX_S.
REJOIN_QUIET_S = 2 * RENEW_PERIOD_S
REJOIN_MAX_S = 15.0


class SimClock(Node):
    """Publishes rosgraph_msgs/Clock from a wall-time driven simulated clock."""

    def __init__(self) -> None:
        super().__init__('sim_clock')
        self.declare_parameter(
            'real_time_factor', 1.0,
            descriptor('Simulated seconds per wall second (1 = real time; 0 = as fast as the graph keeps up, '
                       'paced by /clock_holds).', (0.0, MAX_REAL_TIME_FACTOR)))
        self.declare_parameter(
            'max_step_s', 0.5,
            descriptor('At real_time_factor 0, how far the clock moves per tick while nothing holds it, s '
                       '(simulated).', (0.001, 10.0), read_only=True))
        self.declare_parameter(
            'hold_lease_s', 5.0,
            descriptor('At real_time_factor 0, a hold not renewed this long is dropped, s (wall time).',
                       (1.0, 600.0), read_only=True))
        self.declare_parameter(
            'publish_rate_hz', 100.0,
            descriptor('How often /clock is published, per wall second.', (1.0, 2000.0), read_only=True))
        self.declare_parameter(
            'start_time_s', 0.0,
            descriptor('Simulated time at start, s.', (0.0, 1.0e9), read_only=True))
        self.declare_parameter(
            'time_file', '',
            descriptor('File the clock keeps its time in, to go on from it when restarted (empty: none).',
                       read_only=True))
        self.declare_parameter(
            'watchdog_s', 10.0,
            descriptor('A clock whose ticks stop this long (wall time, s) ends itself (exit code 1) to be '
                       'restarted; 0: never.', (0.0, 600.0), read_only=True))
        if self.get_parameter('use_sim_time').value:
            raise ValueError('sim_clock is the time source: it cannot run with use_sim_time')
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        self._real_time_factor = float(self.get_parameter('real_time_factor').value)
        self._sim_time_ns = int(float(self.get_parameter('start_time_s').value) * 1e9)
        self._last_wall_ns = time.monotonic_ns()
        self._holds = HoldTable(float(self.get_parameter('hold_lease_s').value))
        self._rejoin_began_ns: int | None = None  # a restarted clock's rejoin, until it is over
        self._holds_matched = 0
        self._rejoin_publishers = 0  # the holders' publishers the clock that died had matched
        self._last_match_ns = self._last_wall_ns
        time_file = str(self.get_parameter('time_file').value)
        self._time_file = TimeFile(Path(time_file)) if time_file else None
        if self._time_file is not None:
            try:
                kept = self._time_file.read()
            except TimeFileError as error:
                raise SystemExit(f'sim_clock: cannot go on from its time file: {error}') from error
            if kept is not None and kept.time_ns > self._sim_time_ns:
                self._sim_time_ns = kept.time_ns
                self._holds.restore(kept.holds, wall_s=self._last_wall_ns / 1e9, stand_s=REJOIN_MAX_S)
                self._rejoin_began_ns = self._last_wall_ns
                self._rejoin_publishers = kept.publishers
                self.get_logger().info(f'went on from {time_file} at {kept.time_ns / 1e9:.3f} s (simulated), '
                                       f'{len(kept.holds)} holds standing, {kept.publishers} holders to hear')
        watchdog_s = float(self.get_parameter('watchdog_s').value)
        self._watchdog = Watchdog(watchdog_s) if watchdog_s > 0.0 else None
        self._max_step_ns = round(float(self.get_parameter('max_step_s').value) * 1e9)
        self._held_since_ns = self._last_wall_ns
        # rclpy's time source subscribes to /clock best-effort with depth 1.
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._publisher = self.create_publisher(Clock, '/clock', qos)
        period_s = 1.0 / float(self.get_parameter('publish_rate_hz').value)
        self._timer = self.create_timer(period_s, self._tick)
        self._holds_subscription = self.create_subscription(ClockHold, HOLDS_TOPIC, self._on_hold, HOLDS_QOS)
        if self._watchdog is not None:
            self._watchdog.feed()

    def destroy_node(self) -> None:
        if self._watchdog is not None:
            self._watchdog.stop()
        if self._time_file is not None:
            self._time_file.close()
        super().destroy_node()

    def _validate_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == 'use_sim_time' and parameter.value:
                return SetParametersResult(
                    successful=False, reason='sim_clock is the time source: use_sim_time must stay false')
            if parameter.name == 'real_time_factor' and 0.0 < float(parameter.value) < MIN_REAL_TIME_FACTOR:
                return SetParametersResult(
                    successful=False, reason=f'real_time_factor must be 0 (as fast as the graph keeps up) or '
                                             f'>= {MIN_REAL_TIME_FACTOR:g}, got {parameter.value:g}')
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters: list[Parameter]) -> None:
        for parameter in parameters:
            if parameter.name == 'real_time_factor':
                self._real_time_factor = float(parameter.value)

    def _on_hold(self, message: ClockHold) -> None:
        self._holds.update(message.holder, message.until.sec * 1_000_000_000 + message.until.nanosec,
                           release=message.release, wall_s=time.monotonic())
        if self._real_time_factor == 0.0 and not self._rejoining(time.monotonic_ns()):
            self._advance_held()

    def _advance_held(self) -> None:
        """At real_time_factor 0, on a change of the holds: on to the earliest hold, if it is ahead."""
        earliest = self._holds.earliest_ns()
        if earliest is not None and earliest > self._sim_time_ns:
            self._sim_time_ns = earliest
            self._held_since_ns = time.monotonic_ns()
            self._publish()

    def _rejoining(self, wall_ns: int) -> bool:
        """Whether a restarted clock is still to hear the standing holds (module docstring)."""
        if self._rejoin_began_ns is None:
            return False
        waited_s = (wall_ns - self._rejoin_began_ns) / 1e9
        publishers = self.count_publishers(HOLDS_TOPIC)
        quiet = (wall_ns - self._last_match_ns) / 1e9 >= REJOIN_QUIET_S
        if quiet and self._holds_matched >= max(1, publishers, self._rejoin_publishers):
            self.get_logger().info(f'rejoined after {waited_s:.2f} s: {self._holds_matched} publishers of '
                                   f'{HOLDS_TOPIC} matched, {len(self._holds)} holds standing')
        elif waited_s >= REJOIN_MAX_S:
            self.get_logger().warning(f'goes on after {waited_s:.1f} s with {self._holds_matched} of the '
                                      f'{publishers} publishers of {HOLDS_TOPIC} matched')
        else:
            return True
        self._rejoin_began_ns = None
        return False

    def _tick(self) -> None:
        wall_ns = time.monotonic_ns()
        if self._watchdog is not None:
            self._watchdog.feed()
        matched = self._holds_subscription.get_publisher_count()
        if matched != self._holds_matched:
            self._holds_matched, self._last_match_ns = matched, wall_ns
        if self._real_time_factor == 0.0 and self._rejoining(wall_ns):
            self._held_since_ns = wall_ns
        elif self._real_time_factor == 0.0:
            for holder in self._holds.expire(wall_ns / 1e9):
                self.get_logger().warning(f'hold of {holder} not renewed in its lease ({self._holds.lease_s:g} s; '
                                          f'{REJOIN_MAX_S:g} s if taken back at a restart): dropped')
            moved = next_time_ns(self._sim_time_ns, self._holds.earliest_ns(), self._max_step_ns)
            if moved != self._sim_time_ns:
                self._held_since_ns = wall_ns
            elif wall_ns - self._held_since_ns > HELD_WARNING_S * 1e9:
                self._held_since_ns = wall_ns
                self.get_logger().warning(f'the clock has been held at {self._sim_time_ns / 1e9:.3f} s for '
                                          f'{HELD_WARNING_S:g} s (wall) by '
                                          f'{", ".join(self._holds.holders_at(self._sim_time_ns))}')
            self._sim_time_ns = moved
        else:
            self._sim_time_ns += int((wall_ns - self._last_wall_ns) * self._real_time_factor)
        self._last_wall_ns = wall_ns
        self._publish()

    def _publish(self) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(self._sim_time_ns, 1_000_000_000)
        if self._time_file is not None:
            # A clock killed again while it rejoins must not leave the next one fewer holders to hear.
            publishers = max(self._holds_matched, self._rejoin_publishers if self._rejoin_began_ns is not None else 0)
            self._time_file.write(KeptTime(self._sim_time_ns, self._holds.standing(), publishers))
        self._publisher.publish(message)


def main(args: list[str] | None = None) -> None:
    run_node(SimClock, args, exit_at_once=True)
