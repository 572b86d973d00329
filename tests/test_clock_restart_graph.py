"""A clock killed and started again on its time file goes on from its time, and at --rtf max
(real_time_factor 0) passes no hold that stood when it died (cell_sim.clock_restart)."""

from __future__ import annotations

import itertools
import threading
import time
from pathlib import Path

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from cell_bringup.testing import GraphHarness
from cell_sim.clock_holds import ClockHolds
from cell_sim.clock_restart import KeptTime, TimeFile


class ClockWatch:
    """Every /clock time the probe hears, in ns."""

    def __init__(self, graph: GraphHarness) -> None:
        self.lock = threading.Lock()
        self.times: list[int] = []
        self.subscription = graph.probe.node.create_subscription(
            Clock, '/clock', self._on_clock, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _on_clock(self, message: Clock) -> None:
        with self.lock:
            self.times.append(message.clock.sec * 1_000_000_000 + message.clock.nanosec)

    def since(self, index: int) -> list[int]:
        with self.lock:
            return self.times[index:]

    def wait_for(self, predicate, timeout_s: float) -> int:  # type: ignore[no-untyped-def]
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                if self.times and predicate(self.times[-1]):
                    return self.times[-1]
            time.sleep(0.01)
        raise AssertionError(f'/clock: not there in {timeout_s} s (last {self.times[-1:]})')


def test_a_restarted_clock_goes_on_from_its_time_and_passes_no_standing_hold(graph: GraphHarness,
                                                                             tmp_path: Path) -> None:
    time_file = tmp_path / 'sim' / 'clock.txt'
    parameters = [{'use_sim_time': False, 'real_time_factor': 0.0, 'time_file': str(time_file)}]
    watch = ClockWatch(graph)
    holds = ClockHolds(graph.probe.node)
    clock = graph.start_node('cell_sim', 'sim_clock', parameters=parameters)
    # Unheld it runs 0.5 s (simulated) a tick; then a hold stops it and it stands there.
    now_ns = watch.wait_for(lambda t: t > 10_000_000_000, 20.0)
    hold_ns = now_ns + 20_000_000_000
    holds.hold('test', Time(nanoseconds=hold_ns))
    watch.wait_for(lambda t: t == hold_ns, 10.0)
    time.sleep(0.5)
    holder = f'{graph.probe.node.get_fully_qualified_name()}/test'
    assert TimeFile(time_file).read() == KeptTime(hold_ns, {holder: hold_ns}, publishers=1)

    graph.kill(clock)
    heard = len(watch.since(0))
    restarted = graph.start_node('cell_sim', 'sim_clock', parameters=parameters)
    watch.wait_for(lambda t: True, 20.0)
    time.sleep(4.0)  # past the new clock's rejoin: it has heard the hold's renewals by then
    after_restart = watch.since(heard)
    # It went on from its time and stood at the hold that stood when the old clock died.
    assert after_restart and all(t == hold_ns for t in after_restart), (
        f'held at {hold_ns}, after the restart {sorted(set(after_restart))[:3]} .. {sorted(set(after_restart))[-3:]}:\n'
        + restarted.output())

    holds.release('test')
    watch.wait_for(lambda t: t > hold_ns, 10.0)
    times = watch.since(0)
    assert all(later >= earlier for earlier, later in itertools.pairwise(times))


def test_a_clock_killed_while_it_rejoins_leaves_the_next_as_many_holders_to_hear(graph: GraphHarness,
                                                                                tmp_path: Path) -> None:
    time_file = tmp_path / 'sim' / 'clock.txt'
    kept = TimeFile(time_file)
    kept.write(KeptTime(50_000_000_000, {'/cell/daq/streams': 52_000_000_000}, publishers=5))
    kept.close()
    watch = ClockWatch(graph)
    clock = graph.start_node('cell_sim', 'sim_clock', parameters=[
        {'use_sim_time': False, 'real_time_factor': 0.0, 'time_file': str(time_file)}])
    watch.wait_for(lambda t: t == 50_000_000_000, 20.0)
    time.sleep(1.0)  # rejoining: of the five holders the file names, none is there to match
    graph.kill(clock)
    assert TimeFile(time_file).read() == KeptTime(50_000_000_000, {'/cell/daq/streams': 52_000_000_000},
                                                  publishers=5), clock.output()
