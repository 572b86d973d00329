"""The player's pure parts: options, QoS from a bag, the playback clock."""

from __future__ import annotations

import time

import pytest
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from cell_bringup.errors import ConfigError
from cell_bringup.player import PlaybackClock, PlayOptions, qos_from_dict


def test_options_select_and_check() -> None:
    options = PlayOptions(topics=('/a',), regex='/cell/.*', exclude='.*image')
    assert options.selects('/a') and options.selects('/cell/daq/accel_z')
    assert not options.selects('/cell/camera/image') and not options.selects('/b')
    # Whole names, as rosbag2's player: a part of a name is no match.
    assert not PlayOptions(regex='/cell').selects('/cell/daq/accel_z')
    assert PlayOptions(exclude='image').selects('/cell/camera/image')
    assert PlayOptions().selects('/anything')
    for bad in (PlayOptions(rate=0), PlayOptions(clock_hz=-1), PlayOptions(regex='(')):
        with pytest.raises(ConfigError):
            bad.check()


def test_qos_follows_what_was_offered() -> None:
    qos = qos_from_dict([{'reliability': 'best_effort', 'durability': 'transient_local', 'depth': 5}])
    assert qos.reliability == ReliabilityPolicy.BEST_EFFORT and qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert qos.depth == 5
    assert qos_from_dict([]).reliability == ReliabilityPolicy.RELIABLE


def test_the_playback_clock_runs_at_its_rate_and_stops_while_paused() -> None:
    clock = PlaybackClock(1_000_000_000, rate=2.0, paused=True)
    time.sleep(0.05)
    assert clock.now_ns() == 1_000_000_000 and clock.wall_until(2e9) == float('inf')
    clock.set_paused(False)
    assert clock.changed.is_set()
    time.sleep(0.1)
    assert 1.15e9 < clock.now_ns() < 1.4e9  # 0.1 s of wall at rate 2
    clock.set_rate(1.0)
    position = clock.now_ns()
    assert clock.wall_until(position + 1e9) == pytest.approx(1.0, abs=0.05)
