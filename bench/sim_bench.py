"""Benchmark of the simulated cell. Prints its figures; the last line is one JSON object.

- cut_signal_ms: CPU time to synthesise one cut's signals (median of many cuts);
- image_render_ms: wall time to render one telecentric image (median);
- daq_blocks_per_s, dropped_blocks: the DAQ's sustained block rate (wall time, while it streams)
  at the campaign's real-time factor, driven through the real nodes, and the blocks a subscriber
  found missing (gaps in the sample indices, records without their last block); the same at
  real-time factor 1 (rtf1_*); sim_rtf_achieved: simulated seconds per wall second reached;
- from 304 holes corrected with perfect measurements (D1 2.0, D2 2.74, P ~ N(0, 0.25^2)):
  first_cut_mean_error_mm, first_cut_frac_over_d1, final_error_std_mm, final_frac_in_tol.

Run: tools/in_workspace.sh python bench/sim_bench.py [--campaign-rtf 20] [--cuts 16]
"""

from __future__ import annotations

import argparse
import collections
import json
import statistics
import threading
import time

import numpy as np
from cell_msgs.action import Clamp, Countersink, MoveToHole
from cell_msgs.msg import SensorBlock

from cell_bringup.graph import GraphProbe
from cell_bringup.testing import GraphHarness, reserve_domain_id
from cell_common.qos import SENSOR_QOS
from cell_sim.process_model import CellWorld, ProcessModel
from cell_sim.renderer import render_countersink
from cell_sim.scenario import load_scenario
from cell_sim.signals import CHANNELS, synthesize

D1, D2, SIGMA_P, TOLERANCE = 2.0, 2.74, 0.25, 0.2
RATES = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}


def bench_signals(cuts: int = 60) -> float:
    scenario = load_scenario()
    world = CellWorld(ProcessModel(scenario))
    times = []
    for index in range(cuts):
        outcome = world.cut(1 + index // 44, 1 + index % 44, 2.0)
        began = time.process_time()
        synthesize(scenario, outcome, RATES)
        times.append((time.process_time() - began) * 1000.0)
    return statistics.median(times)


def bench_render(images: int = 12) -> float:
    camera = load_scenario().camera
    rng = np.random.default_rng(0)
    times = []
    for _ in range(images):
        began = time.perf_counter()
        render_countersink(camera, top_diameter_mm=11.3, hole_diameter_mm=4.8, rng=rng)
        times.append((time.perf_counter() - began) * 1000.0)
    return statistics.median(times)


def perfect_measurement_campaign(holes: int = 304) -> dict[str, float]:
    scenario = load_scenario()
    world = CellWorld(ProcessModel(scenario))
    rng = np.random.default_rng(scenario.seed)
    first, final = [], []
    per_panel = scenario.layout.holes_per_panel
    for index in range(holes):
        panel, hole = 1 + index // per_panel, 1 + index % per_panel
        perturbation = rng.normal(0.0, SIGMA_P)
        cut1 = world.cut(panel, hole, D1 + perturbation)
        error1 = cut1.depth_mm - D1
        cut2 = world.cut(panel, hole, D2 - error1 + perturbation)
        first.append(cut1.depth_mm)
        final.append(cut2.depth_mm - D2)
    first_array, final_array = np.array(first), np.array(final)
    return {
        'first_cut_mean_error_mm': float(np.mean(first_array - D1)),
        'first_cut_frac_over_d1': float(np.mean(first_array > D1)),
        'final_error_std_mm': float(np.std(final_array)),
        'final_frac_in_tol': float(np.mean(np.abs(final_array) <= TOLERANCE)),
    }


class BlockCounter:
    def __init__(self, probe: GraphProbe, namespace: str) -> None:
        self.lock = threading.Lock()
        self.blocks: dict[tuple[str, str], list[SensorBlock]] = collections.defaultdict(list)
        self.first_wall: float | None = None
        self.last_wall = 0.0
        self.subscriptions = [probe.node.create_subscription(
            SensorBlock, f'{namespace}/daq/{channel}', self._on_block, SENSOR_QOS) for channel in CHANNELS]

    def _on_block(self, block: SensorBlock) -> None:
        now = time.perf_counter()
        with self.lock:
            self.first_wall = self.first_wall or now
            self.last_wall = now
            self.blocks[block.record_id, block.channel].append(block)

    def dropped(self, records: list[str]) -> int:
        """Blocks missing: gaps in the sample indices, and a missing last block per stream."""
        missing = 0
        with self.lock:
            for record in records:
                for channel in CHANNELS:
                    blocks = sorted(self.blocks.get((record, channel), []), key=lambda b: b.first_sample_index)
                    expected = 0
                    for block in blocks:
                        if block.first_sample_index > expected:
                            missing += -(-(block.first_sample_index - expected) // 1024)
                        expected = block.first_sample_index + len(block.data)
                    if not blocks or not blocks[-1].end_of_record:
                        missing += 1
        return missing

    def count(self) -> int:
        with self.lock:
            return sum(len(v) for v in self.blocks.values())


def bench_daq(harness: GraphHarness, rtf: float, cuts: int) -> dict[str, float]:
    namespace = f'/bench_rtf{int(rtf)}'
    # Only one sim_clock may publish /clock at a time: each run ends its nodes.
    processes = [harness.start_node('cell_sim', 'sim_clock', namespace=namespace,
                                    parameters=[{'real_time_factor': rtf}])]
    processes += [harness.start_node('cell_sim', executable, namespace=namespace, parameters=[{'use_sim_time': True}])
                  for executable in ('master_robot', 'slave_robot', 'spindle_drive', 'daq')]
    try:
        return _drive_cuts(harness.probe, namespace, cuts)
    finally:
        for process in reversed(processes):
            harness.stop(process)


def _drive_cuts(probe: GraphProbe, namespace: str, cuts: int) -> dict[str, float]:
    for action in ('master_robot/move_to_hole', 'slave_robot/move_to_hole', 'master_robot/clamp',
                   'spindle_drive/countersink'):
        probe.wait_for_action(f'{namespace}/{action}', 20.0)
    counter = BlockCounter(probe, namespace)
    time.sleep(1.0)
    records = []
    streaming_wall = 0.0
    sim_seconds = 0.0
    began = time.perf_counter()
    for index in range(cuts):
        panel, hole = 1, 1 + index
        slave = probe.run_action(MoveToHole, f'{namespace}/slave_robot/move_to_hole',
                                 MoveToHole.Goal(panel=panel, hole=hole, contact=True), 120.0)
        master = probe.run_action(MoveToHole, f'{namespace}/master_robot/move_to_hole',
                                  MoveToHole.Goal(panel=panel, hole=hole), 120.0)
        clamp = probe.run_action(Clamp, f'{namespace}/master_robot/clamp', Clamp.Goal(clamp=True), 120.0)
        record = f'bench_{index}'
        cut_began = time.perf_counter()
        cut = probe.run_action(Countersink, f'{namespace}/spindle_drive/countersink', Countersink.Goal(
            record_id=record, panel=panel, hole=hole, cut=1, target_depth_mm=2.0), 120.0)
        streaming_wall += time.perf_counter() - cut_began
        release = probe.run_action(Clamp, f'{namespace}/master_robot/clamp', Clamp.Goal(clamp=False), 120.0)
        assert all(r.success for r in (slave, master, clamp, cut, release)), (cut.message, clamp.message)
        sim_seconds += sum(r.duration_s for r in (slave, master, clamp, release)) + cut.cut_duration_s
        records.append(record)
    wall = time.perf_counter() - began
    time.sleep(1.0)
    for subscription in counter.subscriptions:
        probe.node.destroy_subscription(subscription)
    blocks = counter.count()
    return {'blocks': blocks, 'blocks_per_s': blocks / max(streaming_wall, 1e-9),
            'dropped': counter.dropped(records), 'rtf_achieved': sim_seconds / wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--campaign-rtf', type=float, default=20.0, help='real-time factor of a campaign')
    parser.add_argument('--cuts', type=int, default=16, help='cuts driven through the nodes at that factor')
    args = parser.parse_args()

    cut_signal_ms = bench_signals()
    print(f'cut signals:        {cut_signal_ms:8.1f} ms CPU per cut (5 channels, 25.6/10/1/1 kHz)')
    image_render_ms = bench_render()
    camera = load_scenario().camera
    print(f'image render:       {image_render_ms:8.1f} ms per {camera.width_px}x{camera.height_px} image')
    statistics_of_cuts = perfect_measurement_campaign()
    for key, value in statistics_of_cuts.items():
        print(f'{key:30} {value:8.4f}')
    with reserve_domain_id() as domain_id, GraphProbe(domain_id=domain_id, name='sim_bench') as probe:
        harness = GraphHarness(probe)
        try:
            realtime = bench_daq(harness, 1.0, 3)
            campaign = bench_daq(harness, args.campaign_rtf, args.cuts)
        finally:
            problems = harness.close()
    print(f'DAQ at RTF 1:       {realtime["blocks_per_s"]:8.1f} blocks/s while streaming, '
          f'{realtime["dropped"]} dropped of {realtime["blocks"]}')
    print(f'DAQ at RTF {args.campaign_rtf:g}:      {campaign["blocks_per_s"]:8.1f} blocks/s while streaming, '
          f'{campaign["dropped"]} dropped of {campaign["blocks"]}; simulated time ran at '
          f'{campaign["rtf_achieved"]:.1f}x wall time')
    if problems:
        print('problems:', *problems, sep='\n')
    print(json.dumps({
        'cut_signal_ms': round(cut_signal_ms, 2),
        'image_render_ms': round(image_render_ms, 1),
        'image_megapixels': round(camera.width_px * camera.height_px / 1e6, 2),
        'campaign_rtf': args.campaign_rtf,
        'daq_blocks_per_s': round(campaign['blocks_per_s'], 1),
        'dropped_blocks': campaign['dropped'],
        'sim_rtf_achieved': round(campaign['rtf_achieved'], 2),
        'rtf1_daq_blocks_per_s': round(realtime['blocks_per_s'], 1),
        'rtf1_dropped_blocks': realtime['dropped'],
        **{key: round(value, 4) for key, value in statistics_of_cuts.items()},
    }))


if __name__ == '__main__':
    main()
