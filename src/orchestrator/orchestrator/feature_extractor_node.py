"""feature_extractor: one feature vector per cut, from the DAQ's sample blocks.

Interfaces (relative to the node's namespace):

- subscriptions ``daq/accel_z``, ``daq/accel_x``, ``daq/ae_rms``,
  ``daq/spindle_power`` and ``daq/encoder`` (cell_msgs/SensorBlock,
  best-effort, depth 200 as the DAQ publishes them);
- ``~/features`` (cell_msgs/CutFeatures, reliable, depth 50): one per
  acquisition record, stamped with the record's first block. A record whose
  blocks stop for ``record_timeout_s`` (simulated time, and at least
  ``STALE_CHECK_PERIOD_S`` of wall time: at ``--rtf max`` the clock can jump
  seconds while a block is in flight) is published too, invalid, with the
  reason among its quality issues.

The work is in :mod:`orchestrator.features`; this node only translates. The
block callbacks only convert and assemble (about 50 us a block); a finished
record goes to a worker thread, which computes its features (about 10 ms)
and publishes them. Computed in the callback instead, that pause let the
best-effort streams lose accelerometer blocks when simulated time ran at 50x
on two loaded cores: the next cut's record was already streaming.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
import rclpy
from cell_msgs.msg import CutFeatures, SensorBlock
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_common.qos import RECORD_QOS, SENSOR_QOS
from orchestrator.features import CHANNELS, Block, FeatureConfig, Record, RecordAssembler, extract_features

# How often stale records are looked for, s (wall time).
STALE_CHECK_PERIOD_S = 0.25

# name: (default, description, (low, high)); all read-only: the cell's nominal process.
CONFIG_PARAMETERS: dict[str, tuple[float, str, tuple[float, float]]] = {
    'feed_rate_mm_per_min': (298.0, 'Nominal feed rate while cutting, mm/min.', (1.0, 6000.0)),
    'rapid_speed_mm_per_s': (25.0, "The feed drive's speed outside the cut, mm/s.", (0.1, 1000.0)),
    'foot_travel_mm': (3.0, 'Encoder travel while the pressure foot seats (the clamp step), mm.', (0.1, 50.0)),
    'clamp_time_s': (0.4, 'Time for the pressure foot to seat, s.', (0.01, 10.0)),
    'spindle_speed_rpm': (4978.0, 'Spindle speed, rev/min (spindle line = rpm / 60 Hz).', (1.0, 100000.0)),
    'power_lag_s': (0.04, "Time constant of the spindle power transducer's lag, s.", (0.0, 1.0)),
    'pilot_diameter_mm': (4.8, 'Diameter of the pre-drilled hole, mm (the cone geometry of the specific energy).',
                          (1.0, 20.0)),
    'included_angle_deg': (100.0, "The countersink tool's cone angle, deg.", (60.0, 140.0)),
}
INTEGER_PARAMETERS: dict[str, tuple[int, str, tuple[int, int]]] = {
    'flutes': (2, 'Flutes of the countersink tool (tooth passing = flutes x spindle frequency).', (1, 16)),
    'columns': (11, 'Hole columns per panel: holes are numbered row by row from 1.', (1, 1000)),
    'max_open_records': (4, 'Records assembled at once; a new one beyond closes the oldest as incomplete.',
                         (1, 64)),
}


def block_from_message(message: SensorBlock) -> Block:
    """The library's block from a SensorBlock message (its samples copied)."""
    stamp = message.header.stamp
    return Block(
        channel=message.channel, sample_rate_hz=float(message.sample_rate_hz),
        first_sample_index=int(message.first_sample_index), record_id=message.record_id,
        panel=int(message.panel), hole=int(message.hole), cut=int(message.cut),
        end_of_record=bool(message.end_of_record), range_min=float(message.range_min),
        range_max=float(message.range_max), data=np.array(message.data, dtype=np.float32),
        stamp_ns=int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec))


class FeatureExtractor(Node):
    """Assembles each cut's record, segments it and publishes its features."""

    def __init__(self) -> None:
        super().__init__('feature_extractor')
        self.declare_parameter('record_timeout_s', 5.0, descriptor(
            'A record whose last block has not arrived this long after its previous block is closed as '
            'incomplete, s (simulated time).', (0.1, 600.0)))
        for name, (default, description, bounds) in {**CONFIG_PARAMETERS, **INTEGER_PARAMETERS}.items():
            self.declare_parameter(name, default, descriptor(description, bounds, read_only=True))
        self.config = FeatureConfig(
            feed_mm_per_s=self._float('feed_rate_mm_per_min') / 60.0,
            rapid_speed_mm_per_s=self._float('rapid_speed_mm_per_s'),
            foot_travel_mm=self._float('foot_travel_mm'), clamp_time_s=self._float('clamp_time_s'),
            spindle_speed_rpm=self._float('spindle_speed_rpm'), flutes=self._int('flutes'),
            columns=self._int('columns'), power_lag_s=self._float('power_lag_s'),
            pilot_diameter_mm=self._float('pilot_diameter_mm'), included_angle_deg=self._float('included_angle_deg'))
        self._assembler = RecordAssembler(max_open_records=self._int('max_open_records'))
        # The orchestrator waits for every record's features.
        self._features = self.create_publisher(CutFeatures, '~/features', RECORD_QOS)
        for channel in CHANNELS:
            self.create_subscription(SensorBlock, f'daq/{channel}', self._on_block, SENSOR_QOS)
        # Checked on wall time (staleness itself is judged on the blocks' simulated time): a timer on a
        # fast simulated clock would wake the node hundreds of times a second.
        self.create_timer(STALE_CHECK_PERIOD_S, self._close_stale, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._last_block_wall_s = 0.0
        self._records: queue.SimpleQueue[Record | None] = queue.SimpleQueue()
        self._stopping = threading.Event()
        self._worker = threading.Thread(target=self._work, name='feature_worker', daemon=True)
        self._worker.start()

    def destroy_node(self) -> None:
        """Stop the worker (records still queued are dropped: the graph is going down), then the node."""
        self._stopping.set()
        self._records.put(None)
        self._worker.join(timeout=5.0)
        super().destroy_node()

    def _float(self, name: str) -> float:
        return float(self.get_parameter(name).value)

    def _int(self, name: str) -> int:
        return int(self.get_parameter(name).value)

    def _now_s(self) -> float | None:
        """The node's time, s; None while a sim-time clock has not received /clock (ROS time zero)."""
        nanoseconds = self.get_clock().now().nanoseconds
        return nanoseconds * 1e-9 if nanoseconds > 0 else None

    def _on_block(self, message: SensorBlock) -> None:
        self._last_block_wall_s = time.monotonic()
        record = self._assembler.add(block_from_message(message), now_s=self._now_s())
        for evicted in self._assembler.take_evicted():
            self._records.put(evicted)
        if record is not None:
            self._records.put(record)

    def _close_stale(self) -> None:
        if (now_s := self._now_s()) is None or time.monotonic() - self._last_block_wall_s < STALE_CHECK_PERIOD_S:
            return
        for record in self._assembler.close_stale(now_s, self._float('record_timeout_s')):
            self._records.put(record)

    def _work(self) -> None:
        while (record := self._records.get()) is not None and not self._stopping.is_set():
            try:
                self._publish(record)
            except RuntimeError:
                # rclpy's RCLError / InvalidHandle: a signal shut the context down meanwhile.
                if rclpy.ok(context=self.context) and not self._stopping.is_set():
                    raise
                return

    def _publish(self, record: Record) -> None:
        features = extract_features(record, self.config)
        message = CutFeatures(
            record_id=features.record_id, panel=features.panel, hole=features.hole, cut=features.cut,
            names=list(features.names), values=features.values.tolist(), signal_valid=features.signal_valid,
            quality_issues=list(features.quality_issues), time_in_cut_s=features.time_in_cut_s)
        start_ns = max(features.start_stamp_ns, 0)
        message.header.stamp.sec, message.header.stamp.nanosec = divmod(start_ns, 1_000_000_000)
        self._features.publish(message)
        if features.signal_valid:
            self.get_logger().info(f'{features.record_id}: {features.time_in_cut_s:.3f} s in cut')
        else:
            self.get_logger().warning(f'{features.record_id}: signals not valid: '
                                      f'{"; ".join(features.quality_issues)}')


def main(args: list[str] | None = None) -> None:
    run_node(FeatureExtractor, args, exit_at_once=True)
