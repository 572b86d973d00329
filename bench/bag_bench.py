"""Benchmark of the bag tools. Prints its figures; the last line is one JSON object.

- record: a publisher in this process sends the campaign's message mix at the rates of a campaign
  (``cell run``'s real-time factor, 40, and DAQ block size, 16384 samples), as during a cut and
  without a pause, for ``--seconds``: the DAQ's SensorBlocks (accel_z and accel_x at 25.6 kHz, AE at
  10 kHz, power and encoder at 1 kHz, best effort as the DAQ publishes them), /clock at 100 Hz and
  one 2.56 MB camera image per second; ``cell bag record`` records them in its own process.
  Figures: messages and MB per second written, and the messages lost (sent and not in the bag,
  which covers what the recorder counts from sequence gaps and what it cannot see).
- play: the player (cell_bag.player) publishes a bag of 100 Hz messages at rate 1 for 5 s ->
  lateness of each publication against its schedule, p50 and p99; and a bag of 20 000 small
  messages at rate 10 000 -> the most messages per second it publishes.
- writers side by side, offline, the same messages: ours (BagWriter) and the ``rosbags`` package's
  rosbag2 writer with MCAP storage, trials taken in turn, into /dev/shm where there is one -> median
  MB per second of each, and their ratio; and ours without chunk CRCs (``writer_nocrc_mb_per_s``:
  ours writes each chunk's CRC, as rosbag2's C++ writer does, which rosbags leaves 0).

JSON: record_msgs_per_s, record_mb_per_s, record_lost, record_sent, play_timing_error_ms_p50,
play_timing_error_ms_p99, play_max_msgs_per_s, writer_mb_per_s, rosbags_writer_mb_per_s, writer_ratio,
writer_nocrc_mb_per_s.

Run: tools/in_workspace.sh python bench/bag_bench.py [--rtf 40] [--seconds 10]
"""

from __future__ import annotations

import argparse
import json
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from cell_msgs.msg import SensorBlock
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as RosbagsWriter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import String

from cell_bag.layout import TopicInfo
from cell_bag.player import Player, PlayOptions
from cell_bag.qos import qos_to_dict
from cell_bag.reader import BagReader
from cell_bag.typesys import message_definition, type_hash
from cell_bag.writer import BagWriter
from cell_bringup.ament import find_executable
from cell_bringup.graph import GraphProbe
from cell_bringup.process import child_environment
from cell_bringup.testing import reserve_domain_id
from cell_campaign.campaign import DAQ_BLOCK_SIZE

CHANNELS = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}
BLOCK = DAQ_BLOCK_SIZE
# The writers are compared on blocks of 4096 samples (the campaign's until 2026-12-18): more
# records per MB than the campaign's blocks now, the harder case for a writer.
WRITER_BLOCK = 4096
CLOCK_HZ = 100.0


def record_campaign_mix(probe: GraphProbe, work: Path, rtf: float, seconds: float) -> dict[str, float]:
    namespace = '/bagbench'
    publishers = {name: probe.node.create_publisher(SensorBlock, f'{namespace}/daq/{name}', qos_profile_sensor_data)
                  for name in CHANNELS}
    camera = probe.node.create_publisher(Image, f'{namespace}/camera/image', qos_profile_sensor_data)
    clock = probe.node.create_publisher(Clock, f'{namespace}/clock', QoSProfile(depth=10))
    output = work / 'recorded'
    command = [str(find_executable('cell_campaign', 'cell')), 'bag', 'record', '-e', f'{namespace}/.*',
               '-o', str(output)]
    recorder = subprocess.Popen(command, env=child_environment(), stdout=subprocess.PIPE,  # noqa: S603 (our tool)
                                stderr=subprocess.STDOUT, text=True)
    try:
        probe.wait_until(lambda: all(p.get_subscription_count() for p in publishers.values())
                         and camera.get_subscription_count() > 0 and clock.get_subscription_count() > 0,
                         30.0, 'the recorder subscribed')
        time.sleep(1.0)
        image = Image(height=1600, width=1600, encoding='mono8', step=1600)
        image.data = np.random.default_rng(0).integers(0, 255, 1600 * 1600, dtype=np.uint8).tobytes()
        samples = np.sin(np.arange(BLOCK) * 0.01).astype(np.float32).tolist()
        schedule = sorted([(k * BLOCK / (rate * rtf), name) for name, rate in CHANNELS.items()
                           for k in range(int(seconds * rate * rtf / BLOCK))]
                          + [(float(k), 'image') for k in range(int(seconds))]
                          + [(k / CLOCK_HZ, 'clock') for k in range(int(seconds * CLOCK_HZ))])
        began = time.monotonic()
        sent = 0
        sent_bytes = 0
        for due, name in schedule:
            delay = began + due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            if name == 'image':
                camera.publish(image)
                sent_bytes += len(image.data)
            elif name == 'clock':
                tick = Clock()
                tick.clock.sec, tick.clock.nanosec = divmod(int(due * rtf * 1e9), 1_000_000_000)
                clock.publish(tick)
            else:
                block = SensorBlock(channel=name, unit='g', rate=CHANNELS[name], first_sample_index=sent * BLOCK,
                                    data=samples)
                publishers[name].publish(block)
                sent_bytes += 4 * BLOCK
            sent += 1
        elapsed = time.monotonic() - began
        time.sleep(1.5)
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=60.0)
    finally:
        if recorder.poll() is None:
            recorder.kill()
            recorder.communicate()
        for publisher in [*publishers.values(), camera, clock]:
            probe.node.destroy_publisher(publisher)
    print(out.strip())
    written = sum(1 for _ in BagReader(output).messages())
    size = sum(f.stat().st_size for f in output.glob('*.mcap'))
    return {'record_msgs_per_s': written / elapsed, 'record_mb_per_s': size / 1e6 / elapsed,
            'record_lost': sent - written, 'record_sent': sent, 'payload_mb_per_s': sent_bytes / 1e6 / elapsed}


def small_bag(path: Path, count: int, period_ns: int) -> None:
    with BagWriter(path) as bag:
        bag.add_topic(TopicInfo('/bagbench/play/chatter', 'std_msgs/msg/String',
                                [qos_to_dict(qos_profile_sensor_data)]))
        for i in range(count):
            bag.write('/bagbench/play/chatter', serialize_message(String(data=f'message {i}')), i * period_ns)


def play_figures(probe: GraphProbe, work: Path) -> dict[str, float]:
    small_bag(work / 'timed', 500, 10_000_000)  # 100 Hz for 5 s
    player = Player(probe.node, BagReader(work / 'timed'), PlayOptions(rate=1.0))
    player.play()
    player.close()
    late = np.array(player.errors_ns) / 1e6
    small_bag(work / 'many', 20_000, 1_000_000)
    fast = Player(probe.node, BagReader(work / 'many'), PlayOptions(rate=10_000.0))
    began = time.perf_counter()
    fast.play()
    fast.close()
    return {'play_timing_error_ms_p50': float(np.percentile(late, 50)),
            'play_timing_error_ms_p99': float(np.percentile(late, 99)),
            'play_max_msgs_per_s': fast.published / (time.perf_counter() - began)}


WRITER_TRIALS = 5


def writer_figures(work: Path) -> dict[str, float]:
    """MB/s of ours and of rosbags' writer on the same 4000 blocks (65 MB): the median of
    ``WRITER_TRIALS`` trials of each, taken in turn (ours, theirs, ours, ...) so that neither gets
    the warmer page cache or the quieter moment."""
    data = [serialize_message(SensorBlock(channel='accel_z', first_sample_index=i * WRITER_BLOCK,
                                          data=np.random.default_rng(i).normal(size=WRITER_BLOCK).astype(np.float32).tolist()))
            for i in range(4000)]
    size = sum(len(d) for d in data)

    def ours(path: Path, crcs: bool = True) -> float:
        began = time.perf_counter()
        with BagWriter(path, chunk_crcs=crcs) as bag:
            bag.add_topic(TopicInfo('/daq/accel_z', 'cell_msgs/msg/SensorBlock',
                                    [qos_to_dict(qos_profile_sensor_data)]))
            for i, payload in enumerate(data):
                bag.write('/daq/accel_z', payload, i * 40_000_000)
        return size / 1e6 / (time.perf_counter() - began)

    def theirs(path: Path) -> float:
        began = time.perf_counter()
        with RosbagsWriter(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connection = writer.add_connection('/daq/accel_z', 'cell_msgs/msg/SensorBlock',
                                               msgdef=message_definition('cell_msgs/msg/SensorBlock'),
                                               rihs01=type_hash('cell_msgs/msg/SensorBlock'))
            for i, payload in enumerate(data):
                writer.write(connection, i * 40_000_000, payload)
        return size / 1e6 / (time.perf_counter() - began)

    # In memory where the machine has a tmpfs: the writers' own cost, not the disk's writeback
    # (on disk both writers' trials scatter by a factor of 2).
    memory = Path('/dev/shm')  # noqa: S108 (only a private mkdtemp directory inside it)
    with tempfile.TemporaryDirectory(prefix='bag-bench-writers-', dir=memory if memory.is_dir() else work) as where:
        trials: dict[str, list[float]] = {'ours': [], 'theirs': [], 'ours_nocrc': []}
        for trial in range(WRITER_TRIALS):
            for name, write in (('ours', ours), ('theirs', theirs),
                                ('ours_nocrc', lambda path: ours(path, crcs=False))):
                trials[name].append(write(Path(where) / f'{name}_{trial}'))
                shutil.rmtree(Path(where) / f'{name}_{trial}')
    return {'writer_mb_per_s': float(np.median(trials['ours'])),
            'rosbags_writer_mb_per_s': float(np.median(trials['theirs'])),
            'writer_ratio': float(np.median(trials['ours']) / np.median(trials['theirs'])),
            'writer_nocrc_mb_per_s': float(np.median(trials['ours_nocrc']))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n', 1)[0])
    parser.add_argument('--rtf', type=float, default=40.0,
                        help="real-time factor of the campaign mix (default: cell run's)")
    parser.add_argument('--seconds', type=float, default=10.0, help='how long to publish')
    args = parser.parse_args()
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix='bag-bench-') as directory, reserve_domain_id() as domain, \
            GraphProbe(domain_id=domain, name='bag_bench') as probe:
        work = Path(directory)
        figures.update(record_campaign_mix(probe, work, args.rtf, args.seconds))
        print(f'record at RTF {args.rtf:g}: {figures["record_msgs_per_s"]:.0f} msgs/s, '
              f'{figures["record_mb_per_s"]:.1f} MB/s written, '
              f'{figures["record_lost"]} of {figures["record_sent"]} lost')
        figures.update(play_figures(probe, work))
        print(f'play at rate 1: lateness p50 {figures["play_timing_error_ms_p50"]:.3f} ms, '
              f'p99 {figures["play_timing_error_ms_p99"]:.3f} ms; at most {figures["play_max_msgs_per_s"]:.0f} msgs/s')
        figures.update(writer_figures(work))
        print(f'writers, same 4000 SensorBlocks of {WRITER_BLOCK} samples, median of {WRITER_TRIALS} trials each: ours '
              f'{figures["writer_mb_per_s"]:.0f} MB/s, rosbags {figures["rosbags_writer_mb_per_s"]:.0f} MB/s '
              f'(ours / rosbags {figures["writer_ratio"]:.2f}); ours without chunk CRCs '
              f'{figures["writer_nocrc_mb_per_s"]:.0f} MB/s')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
