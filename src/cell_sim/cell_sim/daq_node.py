"""daq: the NI-style acquisition of each cut's signals.

Interfaces (relative to the node's namespace): one cell_msgs/SensorBlock
stream per channel, sensor-data QoS:

- ``~/accel_z`` and ``~/accel_x``: accelerometers on the spindle holder (feed
  axis) and on the pressure foot, ``accel_rate_hz`` (25.6 kHz);
- ``~/ae_rms``: the acoustic-emission coupler's RMS output, ``ae_rate_hz``;
- ``~/spindle_power``: the power transducer, ``power_rate_hz``;
- ``~/encoder``: the linear encoder showing clamp and stroke, ``encoder_rate_hz``.

Blocks of ``block_size`` samples are stamped in simulated time. The signals
come with the process model (issue #3); until then nothing is published.
"""

from __future__ import annotations

import rclpy
from cell_msgs.msg import SensorBlock
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

CHANNEL_RATE_PARAMETERS = {
    SensorBlock.CHANNEL_ACCEL_Z: 'accel_rate_hz',
    SensorBlock.CHANNEL_ACCEL_X: 'accel_rate_hz',
    SensorBlock.CHANNEL_AE_RMS: 'ae_rate_hz',
    SensorBlock.CHANNEL_SPINDLE_POWER: 'power_rate_hz',
    SensorBlock.CHANNEL_ENCODER: 'encoder_rate_hz',
}


class Daq(Node):
    """The data-acquisition device as the graph sees it."""

    def __init__(self) -> None:
        super().__init__('daq')
        rates = {
            'accel_rate_hz': (25600.0, 'Accelerometer sample rate, Hz.'),
            'ae_rate_hz': (10000.0, 'AE RMS sample rate, Hz.'),
            'power_rate_hz': (1000.0, 'Spindle power sample rate, Hz.'),
            'encoder_rate_hz': (1000.0, 'Linear encoder sample rate, Hz.'),
        }
        for name, (default, description) in rates.items():
            self.declare_parameter(
                name, default,
                ParameterDescriptor(
                    description=description, read_only=True,
                    floating_point_range=[FloatingPointRange(from_value=100.0, to_value=51200.0)]))
        self.declare_parameter(
            'block_size', 1024,
            ParameterDescriptor(
                description='Samples per published block.', read_only=True,
                integer_range=[IntegerRange(from_value=16, to_value=65536)]))
        self._channel_publishers = {
            channel: self.create_publisher(SensorBlock, f'~/{channel}', qos_profile_sensor_data)
            for channel in CHANNEL_RATE_PARAMETERS
        }


def main(args: list[str] | None = None) -> None:
    rclpy.init(args=args)
    node = Daq()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
