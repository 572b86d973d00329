"""Campaign benchmark: the full default campaign at --rtf max beside the same campaign at RTF 40, and at
--rtf max on rclpy's own executors, in one run. Prints its figures; the last line is one JSON object.

Each phase is ``cell run`` with the defaults (7 panels of 44 holes, the paper's protocol, every image and
raw signal in the bag) but the clock: ``--rtf max`` (the devices pace the clock, cell_sim.clock_holds)
and ``--rtf 40``. Per phase, from the run folder: the campaign's wall time (summary.json's, from start
to report), seconds per hole, CPU seconds of every process summed, the messages the recorder wrote and
lost, and whether holes.csv is the same byte for byte (it should: the speed changes nothing but time).
Each phase also prints the CPU time the hypervisor took from this machine meanwhile (steal, from
/proc/stat): on this shared host it was 40 % during a max phase of 286 s, where the same campaign had
taken 152 s an hour before. Compare phases only at similar steal. The host's own speed moves by 2x
from hour to hour at 0 % steal, so the bench also times a fixed single-threaded workload (numpy and
plain Python, the cell's mix) before and after the phases: the same code's wall time scales with it,
and a run's figures compare with another day's only through it.
The third phase, ``CELL_EXECUTOR=rclpy``, is the max phase on rclpy's executors instead of the cell's
(cell_common.executors): the baseline of what those save. The target (issue #16): the max phase within
120 s on this machine.

Run: tools/in_workspace.sh python bench/campaign_bench.py [--panels 7] [--holes 44] [--seed 0] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from cell_bringup.ament import find_executable
from cell_bringup.process import child_environment
from cell_bringup.testing import reserve_domain_id
from cell_common.executors import EXECUTOR_VARIABLE

TARGET_S = 120.0


def run_phase(run_dir: Path, rtf: str, executor: str, args: argparse.Namespace) -> dict[str, Any]:
    command = [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', str(args.panels),
               '--holes', str(args.holes), '--seed', str(args.seed), '--rtf', rtf, '--campaign-id', f'rtf_{rtf}',
               '-o', str(run_dir)]
    began = time.monotonic()
    cpu_before = cpu_times()
    env = {**child_environment(), EXECUTOR_VARIABLE: executor}
    done = subprocess.run(command, env=env, capture_output=True, text=True,  # noqa: S603
                          timeout=3600, check=False)
    elapsed = time.monotonic() - began
    cpu_after = cpu_times()
    if done.returncode != 0:
        # cell run's own errors (an existing run folder, a bad option) are on stderr.
        raise SystemExit(f'cell run --rtf {rtf} failed ({done.returncode}):\n{done.stdout[-3000:]}'
                         f'{done.stderr[-3000:]}')
    summary = json.loads((run_dir / 'summary.json').read_text())
    log = (run_dir / 'cell.log').read_text(errors='replace')
    counts = [line.split() for line in log.splitlines() if re.match(r'\[recorder\] /\S+\s+\d+\s+\d+$', line)]
    return {
        'wall_time_s': summary['wall_time_s'], 'process_s': round(elapsed, 1), 'holes': summary['holes'],
        'wall_time_per_hole_s': summary['wall_time_per_hole_s'],
        'cpu_s': round(sum(summary['node_cpu_s'].values()), 1),
        'node_cpu_s': {name: round(seconds, 1) for name, seconds in
                       sorted(summary['node_cpu_s'].items(), key=lambda item: -item[1])},
        'recorded_messages': sum(int(c[2]) for c in counts), 'recorder_lost': sum(int(c[3]) for c in counts),
        'holds_dropped': log.count('not renewed'), 'holes_csv': (run_dir / 'holes.csv').read_bytes(),
        'steal_percent': steal_percent(cpu_before, cpu_after),
    }


def reference_workload_s() -> float:
    """Seconds of a fixed single-threaded workload: Python calls and small numpy arrays, as the nodes'."""
    import numpy as np  # noqa: PLC0415

    rng = np.random.default_rng(0)
    began = time.process_time()
    total = 0.0
    for _ in range(200_000):
        block = rng.normal(size=256)
        total += float(np.dot(block, block)) + sum(range(50))
    return round(time.process_time() - began, 3)


def cpu_times() -> list[int]:
    """The machine's CPU times from /proc/stat (user nice system idle iowait irq softirq steal), in ticks;
    empty where there is no /proc/stat."""
    try:
        first = Path('/proc/stat').read_text().splitlines()[0].split()
    except OSError:
        return []
    return [int(value) for value in first[1:9]]


def steal_percent(before: list[int], after: list[int]) -> float | None:
    """The share of the machine's CPU time the hypervisor took between two readings, %."""
    if len(before) < 8 or len(after) < 8:
        return None
    total = sum(after) - sum(before)
    return round(100.0 * (after[7] - before[7]) / total, 1) if total > 0 else None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--panels', type=int, default=7)
    parser.add_argument('--holes', type=int, default=44)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--keep', help='keep the run folders here')
    args = parser.parse_args()
    # reserve_domain_id puts every process started meanwhile in its own isolated graph.
    reference = [reference_workload_s()]
    print(f'reference workload: {reference[0]:.2f} s of CPU (the host\'s speed; lower is faster)', flush=True)
    with tempfile.TemporaryDirectory(prefix='campaign-bench-') as directory, reserve_domain_id():
        root = Path(args.keep or directory)
        phases = {}
        for name, rtf, executor in (('max', 'max', 'fast'), ('40', '40', 'fast'), ('max_rclpy', 'max', 'rclpy')):
            print(f'== {EXECUTOR_VARIABLE}={executor} cell run --rtf {rtf} ({args.panels} panels x {args.holes} '
                  f'holes, seed {args.seed})', flush=True)
            phases[name] = run_phase(root / name, rtf, executor, args)
            figures = phases[name]
            print(f'   {figures["holes"]} holes in {figures["wall_time_s"]:.1f} s '
                  f'({figures["wall_time_per_hole_s"]:.2f} s per hole), CPU {figures["cpu_s"]:.0f} s, recorder '
                  f'{figures["recorded_messages"]} messages, {figures["recorder_lost"]} lost, '
                  f'{figures["holds_dropped"]} holds dropped; steal {figures["steal_percent"]} %', flush=True)
            print('   CPU s: ' + ', '.join(f'{name} {seconds:.0f}' for name, seconds in figures['node_cpu_s'].items()),
                  flush=True)
    reference.append(reference_workload_s())
    print(f'reference workload: {reference[1]:.2f} s of CPU after the phases ({reference[0]:.2f} before)', flush=True)
    fast, slow, rclpy_executors = phases['max'], phases['40'], phases['max_rclpy']
    tables = [phase.pop('holes_csv') for phase in (fast, slow, rclpy_executors)]
    same = tables[0] == tables[1] == tables[2]
    ratio = slow['wall_time_s'] / fast['wall_time_s']
    executor_ratio = rclpy_executors['wall_time_s'] / fast['wall_time_s']
    print(f'max: {fast["wall_time_s"]:.1f} s, RTF 40: {slow["wall_time_s"]:.1f} s, {ratio:.2f}x faster; '
          f'max on rclpy\'s executors: {rclpy_executors["wall_time_s"]:.1f} s ({executor_ratio:.2f}x the wall time, '
          f'{rclpy_executors["cpu_s"] / fast["cpu_s"]:.2f}x the CPU); '
          f'target <= {TARGET_S:g} s: {"met" if fast["wall_time_s"] <= TARGET_S else "not met"}; '
          f'holes.csv {"identical" if same else "DIFFERENT"}')
    print(json.dumps({'max': fast, 'rtf_40': slow, 'max_rclpy_executors': rclpy_executors, 'speedup': round(ratio, 2),
                      'executor_speedup': round(executor_ratio, 2), 'holes_csv_identical': same,
                      'target_s': TARGET_S, 'target_met': fast['wall_time_s'] <= TARGET_S,
                      'reference_workload_s': reference}))


if __name__ == '__main__':
    main()
