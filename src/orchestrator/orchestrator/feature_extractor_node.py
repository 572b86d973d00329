"""feature_extractor: one feature vector per cut, from the DAQ's sample blocks.

Interfaces (relative to the node's namespace):

- subscriptions ``daq/accel_z``, ``daq/accel_x``, ``daq/ae_rms``,
  ``daq/spindle_power`` and ``daq/encoder`` (cell_msgs/SensorBlock,
  sensor-data QoS);
- ``~/features`` (cell_msgs/CutFeatures), one per acquisition record.

Segmentation and the features come with issue #7; until then blocks are
counted per record and nothing is published.
"""

from __future__ import annotations

from collections import Counter

from cell_msgs.msg import CutFeatures, SensorBlock
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from cell_bringup.node_main import run_node

CHANNELS = (
    SensorBlock.CHANNEL_ACCEL_Z, SensorBlock.CHANNEL_ACCEL_X, SensorBlock.CHANNEL_AE_RMS,
    SensorBlock.CHANNEL_SPINDLE_POWER, SensorBlock.CHANNEL_ENCODER,
)


class FeatureExtractor(Node):
    """Segments each cut and computes its features."""

    def __init__(self) -> None:
        super().__init__('feature_extractor')
        self.declare_parameter(
            'record_timeout_s', 5.0,
            ParameterDescriptor(
                description='A record whose last block has not arrived this long after its '
                            'previous block is closed as incomplete, s (simulated time).',
                floating_point_range=[FloatingPointRange(from_value=0.1, to_value=600.0)]))
        self._blocks_per_record: Counter[str] = Counter()
        for channel in CHANNELS:
            self.create_subscription(
                SensorBlock, f'daq/{channel}', self._on_block, qos_profile_sensor_data)
        self._features = self.create_publisher(CutFeatures, '~/features', 10)

    def _on_block(self, block: SensorBlock) -> None:
        self._blocks_per_record[block.record_id] += 1


def main(args: list[str] | None = None) -> None:
    run_node(FeatureExtractor, args)
