"""daq: the NI-style acquisition of each cut's signals.

Interfaces (relative to the node's namespace): one cell_msgs/SensorBlock
stream per channel, best-effort with a deep queue (``SENSOR_QOS``):

- ``~/accel_z`` and ``~/accel_x``: accelerometers on the spindle holder (feed
  axis) and on the pressure foot, ``accel_rate_hz`` (25.6 kHz);
- ``~/ae_rms``: the acoustic-emission coupler's RMS output, ``ae_rate_hz``;
- ``~/spindle_power``: the power transducer, ``power_rate_hz``;
- ``~/encoder``: the linear encoder showing clamp and stroke, ``encoder_rate_hz``.

A record is triggered when the pressure foot starts to seat and lasts until
the drive is home; its blocks of ``block_size`` samples carry the record id,
the hole and cut, consecutive sample indices (no gaps) and stamps in
simulated time, and are published ``latency_s`` after simulated time reaches
their last sample (the part of the record before the trigger was noticed
comes out at once, as a DAQ's pre-trigger buffer does). The last block of each channel
has ``end_of_record``.

Simulator side: the signals are synthesised from ``sim/cut_physics``
(cell_sim.signals); a real cell's DAQ driver would publish the same streams.
The streams are brought up to simulated time at every /clock message (the
time changes only then). While a record streams, the node holds the clock at
the time its next block is due (cell_sim.clock_holds), so at ``--rtf max``
the clock waits for every block instead of running past it.
"""

from __future__ import annotations

import array
import dataclasses
import math
import threading

import numpy as np
import numpy.typing as npt
import scipy.signal  # noqa: F401  # at start, not at the first cut: cell_sim.signals imports it when it filters
from cell_msgs.msg import SensorBlock, SimCutPhysics
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from cell_common.node_main import run_node
from cell_common.parameters import descriptor
from cell_common.qos import SENSOR_QOS
from cell_sim.clock_holds import ClockHolds
from cell_sim.devices import declare_scenario
from cell_sim.process_model import CutOutcome, PoseEffects, ProcessModel
from cell_sim.signals import CHANNELS, UNITS, channel_range, synthesize

RATE_PARAMETERS = {'accel_z': 'accel_rate_hz', 'accel_x': 'accel_rate_hz', 'ae_rms': 'ae_rate_hz',
                   'spindle_power': 'power_rate_hz', 'encoder': 'encoder_rate_hz'}
FRAMES = {'accel_z': 'spindle_holder', 'accel_x': 'pressure_foot', 'ae_rms': 'pressure_foot',
          'spindle_power': 'controller', 'encoder': 'pressure_foot'}
# The hold on the clock while a record streams.
STREAMS_HOLD = 'streams'


@dataclasses.dataclass
class _Stream:
    samples: npt.NDArray[np.float32]
    rate_hz: float
    next_index: int = 0


@dataclasses.dataclass
class _Record:
    physics: SimCutPhysics
    start: Time
    streams: dict[str, _Stream]


def truncate_record(record: _Record, after_s: float) -> None:
    """End ``record``'s streams ``after_s`` into it, or just after what is already out.

    A stream whose blocks are already out past ``after_s`` (the abort came late: the clock ran on)
    keeps one sample more than it published, so that a last block, with ``end_of_record``, still
    follows; cut at what was out, it would never close (a test waited for its end in vain). A
    stream already all out is left as it is: its last block closed it.
    """
    for stream in record.streams.values():
        if stream.next_index >= stream.samples.size:
            continue
        keep = max(int(after_s * stream.rate_hz), stream.next_index + 1)
        stream.samples = stream.samples[:keep]


def outcome_from_physics(model: ProcessModel, physics: SimCutPhysics) -> CutOutcome:
    """The cut as the signal synthesis needs it, from the simulator's physics message."""
    return CutOutcome(
        site=model.site(physics.panel, physics.hole), cut=physics.cut, target_mm=physics.target_mm,
        engage_depth_mm=physics.engage_depth_mm, depth_mm=physics.depth_mm, systematic_mm=0.0, load_mm=0.0,
        random_mm=0.0, reclamp_mm=0.0,
        pose=PoseEffects(physics.compliance_ratio, 0.0, physics.mode_frequency_hz, physics.mode_damping_ratio),
        energy_factor=physics.energy_factor, ae_factor=physics.ae_factor,
        bad_signal_kind=physics.bad_signal_kind, bad_signal_channel=physics.bad_signal_channel,
        signal_seed=physics.signal_seed, contact_stroke_mm=physics.contact_stroke_mm,
        springback_mm=physics.springback_mm)


class Daq(Node):
    """The data-acquisition device as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('daq')
        self.scenario = declare_scenario(self)
        self.model = ProcessModel(self.scenario)
        rates = {
            'accel_rate_hz': (25600.0, 'Accelerometer sample rate, Hz.'),
            'ae_rate_hz': (10000.0, 'AE RMS sample rate, Hz.'),
            'power_rate_hz': (1000.0, 'Spindle power sample rate, Hz.'),
            'encoder_rate_hz': (1000.0, 'Linear encoder sample rate, Hz.'),
        }
        for name, (default, description) in rates.items():
            self.declare_parameter(
                name, default,
                descriptor(description, (100.0, 51200.0), read_only=True))
        self.declare_parameter(
            'block_size', 1024,
            descriptor('Samples per published block.', (16, 65536), read_only=True))
        self.declare_parameter(
            'latency_s', 0.25,
            descriptor('A block is published this long after its last sample, s (simulated): the acquisition '
                       'buffer, which lets a cut stopped short truncate its record in time.', (0.0, 5.0),
                       read_only=True))
        self._latency = Duration(seconds=float(self.get_parameter('latency_s').value))
        self._block_size = int(self.get_parameter('block_size').value)
        self._rates = {channel: float(self.get_parameter(name).value) for channel, name in RATE_PARAMETERS.items()}
        self._channel_publishers = {
            channel: self.create_publisher(SensorBlock, f'~/{channel}', SENSOR_QOS) for channel in CHANNELS}
        self._lock = threading.Lock()
        self._records: list[_Record] = []
        self.clock_holds = ClockHolds(self)
        self.create_subscription(SimCutPhysics, 'sim/cut_physics', self._on_physics, 10)
        # As rclpy's time source subscribes (an idle DAQ only looks at its empty list of records).
        self.create_subscription(Clock, '/clock', self._on_clock,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _on_physics(self, physics: SimCutPhysics) -> None:
        if physics.abort_after_s > 0:
            # A cut stopped short: cut its record there (unless it is already all out).
            with self._lock:
                for record in self._records:
                    if record.physics.record_id == physics.record_id:
                        truncate_record(record, physics.abort_after_s)
            return
        signals = synthesize(self.scenario, outcome_from_physics(self.model, physics), self._rates)
        streams = {channel: _Stream(values.astype(np.float32), self._rates[channel])
                   for channel, values in signals.items()}
        record = _Record(physics, Time.from_msg(physics.header.stamp, clock_type=self.get_clock().clock_type),
                         streams)
        with self._lock:
            # One cut at a time: a new record closes any earlier one at once.
            for earlier in self._records:
                self._flush(earlier, until=None)
            self._records = [record]
        # The pre-trigger part of the record now, and a hold at the next block's time.
        self._publish_due(self.get_clock().now())

    def _on_clock(self, message: Clock) -> None:
        if self._records:
            self._publish_due(Time.from_msg(message.clock, clock_type=self.get_clock().clock_type))

    def _publish_due(self, now: Time) -> None:
        with self._lock:
            for record in self._records:
                self._flush(record, until=now)
            self._records = [r for r in self._records
                             if any(s.next_index < s.samples.size for s in r.streams.values())]
            due_ns = min((self._next_due_ns(record) for record in self._records), default=None)
        if due_ns is None:
            self.clock_holds.release(STREAMS_HOLD)
        else:
            self.clock_holds.hold(STREAMS_HOLD, Time(nanoseconds=due_ns, clock_type=now.clock_type))

    def _next_due_ns(self, record: _Record) -> int:
        """When the next block of ``record`` is due to be published, ns (simulated)."""
        due = []
        for stream in record.streams.values():
            if stream.next_index < stream.samples.size:
                end = min(stream.next_index + self._block_size, stream.samples.size)
                # _flush publishes a block once int(elapsed * rate) >= end; 1 us more covers the rounding.
                due.append(record.start.nanoseconds + self._latency.nanoseconds
                           + math.ceil(end * 1e9 / stream.rate_hz) + 1000)
        return min(due)

    def _flush(self, record: _Record, until: Time | None) -> None:
        """Publish every block of ``record`` whose last sample is not after ``until`` (None: all)."""
        for channel, stream in record.streams.items():
            total = stream.samples.size
            # Simulated time can be near 0 at start: subtract the latency in nanoseconds, not as a Time.
            elapsed_ns = 0 if until is None else (until - record.start).nanoseconds - self._latency.nanoseconds
            available = total if until is None else min(total, int(max(elapsed_ns, 0) * 1e-9 * stream.rate_hz))
            while stream.next_index < total:
                end = min(stream.next_index + self._block_size, total)
                if end > available or (end < total and end - stream.next_index < self._block_size):
                    break
                self._publish_block(record, channel, stream, end)

    def _publish_block(self, record: _Record, channel: str, stream: _Stream, end: int) -> None:
        physics, first = record.physics, stream.next_index
        low, high = channel_range(self.scenario, channel)
        block = SensorBlock(
            channel=channel, unit=UNITS[channel], sample_rate_hz=stream.rate_hz,
            first_sample_index=first, record_id=physics.record_id, panel=physics.panel, hole=physics.hole,
            cut=physics.cut, end_of_record=end == stream.samples.size, range_min=low, range_max=high)
        data = array.array('f')
        data.frombytes(stream.samples[first:end].tobytes())
        block.data = data
        block.header.stamp = (record.start + Duration(nanoseconds=round(first * 1e9 / stream.rate_hz))).to_msg()
        block.header.frame_id = FRAMES[channel]
        self._channel_publishers[channel].publish(block)
        stream.next_index = end


def main(args: list[str] | None = None) -> None:
    run_node(Daq, args, exit_at_once=True)
