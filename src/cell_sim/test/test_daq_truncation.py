"""A cut stopped short ends the DAQ's record where it stopped, and always with a last block."""

from __future__ import annotations

import numpy as np
from cell_msgs.msg import SimCutPhysics
from rclpy.time import Time

from cell_sim.daq_node import _Record, _Stream, truncate_record


def record(next_index: int, size: int = 30_000, rate_hz: float = 25_600.0) -> _Record:
    stream = _Stream(np.zeros(size, np.float32), rate_hz, next_index)
    return _Record(SimCutPhysics(), Time(), {'accel_z': stream})


def test_the_record_ends_where_the_cut_stopped() -> None:
    stopped = record(next_index=4096)
    truncate_record(stopped, after_s=0.5)
    assert stopped.streams['accel_z'].samples.size == 12_800


def test_an_abort_that_comes_after_its_blocks_still_leaves_a_last_block_to_close_the_record() -> None:
    late = record(next_index=16_384)  # 0.64 s out when the abort says 0.5 s
    truncate_record(late, after_s=0.5)
    assert late.streams['accel_z'].samples.size == 16_385
    nothing_out = record(next_index=0)
    truncate_record(nothing_out, after_s=0.0)
    assert nothing_out.streams['accel_z'].samples.size == 1


def test_a_record_already_all_out_is_left_alone() -> None:
    done = record(next_index=30_000)
    truncate_record(done, after_s=0.5)
    assert done.streams['accel_z'].samples.size == 30_000
