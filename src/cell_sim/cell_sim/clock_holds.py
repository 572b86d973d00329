"""Holds on the simulated clock: how the devices pace sim_clock at ``real_time_factor: 0`` (``--rtf max``).

Two sides of one small protocol on ``/clock_holds`` (cell_msgs/ClockHold):

- :class:`ClockHolds`, in a device node: ``hold(what, until)`` says "the clock must not pass
  ``until`` until I say otherwise", ``release(what)`` ends it. A device waiting on simulated time
  holds at the end of its wait (the clock jumps there, so a 4 s move costs one round trip of
  wall time); one whose output is stamped in simulated time and takes wall time to make holds where
  its next output is due (the clock waits for it: back-pressure). Holds are renewed every
  ``RENEW_PERIOD_S`` of wall time while they stand.
- :class:`HoldTable`, in sim_clock: the holds standing, the earliest of them, and a lease (wall time)
  after which a hold nobody renewed is dropped, so that a holder that died cannot stop the clock.

At a positive real-time factor sim_clock ignores holds, and holding costs two small messages per wait.
"""

from __future__ import annotations

import contextlib
import itertools
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from cell_msgs.msg import ClockHold
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

HOLDS_TOPIC = '/clock_holds'
# Reliable: a lost release would hold the clock for a whole lease.
HOLDS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
# How often a standing hold is said again, s (wall time); sim_clock's lease is several of these.
RENEW_PERIOD_S = 0.5


class ClockHolds:
    """A node's holds on the simulated clock, by name (one per concurrent wait or stream)."""

    def __init__(self, node: Node) -> None:
        self._node = node
        self._prefix = node.get_fully_qualified_name()
        self._publisher = node.create_publisher(ClockHold, HOLDS_TOPIC, HOLDS_QOS)
        self._lock = threading.Lock()
        self._held: dict[str, Time] = {}
        self._tokens = itertools.count(1)
        node.create_timer(RENEW_PERIOD_S, self._renew, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def hold(self, what: str, until: Time) -> None:
        """Hold the clock at ``until`` (simulated), replacing any earlier hold of that name."""
        with self._lock:
            if self._held.get(what) == until:
                return
            self._held[what] = until
        self._publish(what, until, release=False)

    def release(self, what: str) -> None:
        """End the hold of that name (nothing if there is none)."""
        with self._lock:
            if self._held.pop(what, None) is None:
                return
        self._publish(what, None, release=True)

    @contextmanager
    def holding(self, what: str, until: Time) -> Iterator[None]:
        """Hold at ``until`` for the duration of the block; ``what`` made unique per call."""
        name = f'{what}#{next(self._tokens)}'
        self.hold(name, until)
        try:
            yield
        finally:
            self.release(name)

    def _renew(self) -> None:
        with self._lock:
            held = list(self._held.items())
        for what, until in held:
            self._publish(what, until, release=False)

    def _publish(self, what: str, until: Time | None, *, release: bool) -> None:
        message = ClockHold(holder=f'{self._prefix}/{what}', release=release)
        if until is not None:
            message.until = until.to_msg()
        # A node shutting down (InvalidHandle, RCLError): its holds lapse with their lease.
        with contextlib.suppress(RuntimeError):
            self._publisher.publish(message)


@dataclass
class _Hold:
    until_ns: int
    renewed_at: float  # wall time, s


class HoldTable:
    """The holds sim_clock knows of (pure: the caller gives the wall time)."""

    def __init__(self, lease_s: float) -> None:
        self.lease_s = lease_s
        self._holds: dict[str, _Hold] = {}

    def __len__(self) -> int:
        return len(self._holds)

    def update(self, holder: str, until_ns: int, *, release: bool, wall_s: float) -> None:
        if release:
            self._holds.pop(holder, None)
        else:
            self._holds[holder] = _Hold(until_ns, wall_s)

    def expire(self, wall_s: float) -> list[str]:
        """Drop the holds not renewed within the lease; their holders."""
        lapsed = [holder for holder, hold in self._holds.items() if wall_s - hold.renewed_at > self.lease_s]
        for holder in lapsed:
            del self._holds[holder]
        return lapsed

    def standing(self) -> dict[str, int]:
        """Every hold's time, ns, by holder."""
        return {holder: hold.until_ns for holder, hold in self._holds.items()}

    def restore(self, holds: dict[str, int], *, wall_s: float, stand_s: float) -> None:
        """Take back holds a clock that died had (its time file's): each stands until its holder renews
        or releases it, or ``stand_s`` passes (its holder may have released it while no clock listened)."""
        for holder, until_ns in holds.items():
            self._holds[holder] = _Hold(until_ns, wall_s + stand_s - self.lease_s)

    def earliest_ns(self) -> int | None:
        return min((hold.until_ns for hold in self._holds.values()), default=None)

    def holders_at(self, until_ns: int) -> list[str]:
        """Who holds the clock at or before ``until_ns``."""
        return sorted(holder for holder, hold in self._holds.items() if hold.until_ns <= until_ns)


def next_time_ns(now_ns: int, earliest_ns: int | None, max_step_ns: int) -> int:
    """Where the clock goes next at ``--rtf max``: to the earliest hold, never back; unheld, one step on.

    Unheld (nothing waits on simulated time, nothing is due: the graph computes) it moves
    ``max_step_ns`` per tick, so time spent computing still passes in simulated time.
    """
    if earliest_ns is None:
        return now_ns + max_step_ns
    return max(now_ns, earliest_ns)
