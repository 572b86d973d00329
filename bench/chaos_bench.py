"""Chaos benchmark: a campaign through SIGKILLs of every node, then of the launcher. Prints its
figures; the last line is one JSON object.

- baseline: ``cell run --panels P --holes H`` without kills (its wall time is the reference);
- nodes: the same campaign with every node of the cell killed with SIGKILL once, in
  a seeded order at seeded moments: the feed drive while a cut runs, the camera and the inspector
  during an inspection, the gpr service during a refit (the orchestrator's latched state says
  when), the others (the clock and the campaign's recorder among them) at any moment. A second
  ``cell bag record`` of the whole graph is killed with SIGKILL too and recovered with
  ``cell bag recover``;
- launcher: the same campaign whose ``cell run`` itself is killed with SIGKILL mid-campaign (its
  nodes get SIGTERM from the kernel as its children), then continued with ``cell run --resume``.

Per phase, from the run folder (the simulator's truth from the bag, the models' datasets from
their files): ``kills``, ``campaign_completed``, ``holes``, ``holes_cut_twice`` (a cut of a hole
with two different depths in the truth, or a first cut made twice), ``labels_lost`` (inspected,
signal-valid cuts missing from their model's dataset), ``labels_duplicated``,
``manual_inspections``, ``restarts``, ``wall_time_overhead_pct`` (against the baseline); for the
killed recorder, the messages in its bag's complete chunks before the kill and those recovered.

Run: tools/in_workspace.sh python bench/chaos_bench.py [--panels 2] [--holes 22] [--seed 0]
     [--rtf 40] [--skip-baseline] [--keep DIR]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import struct
import subprocess
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from cell_bag.reader import BagReader
from cell_bringup.ament import find_executable
from cell_bringup.graph import GraphProbe
from cell_bringup.process import child_environment
from cell_bringup.testing import reserve_domain_id
from cell_campaign.report import read_holes_csv
from cell_common.capture_ids import record_id
from cell_common.qos import LATCHED_QOS
from gpr_service import store

# Each node of the cell, and the state of the campaign it is killed in ('' any).
TARGETS = {'spindle_drive': 'CUT', 'camera': 'INSPECT', 'inspector': 'INSPECT', 'gpr': 'LEARN',
           'master_robot': '', 'slave_robot': '', 'daq': '', 'feature_extractor': '', 'orchestrator': '',
           'sim_clock': '', 'recorder': ''}
MODEL_FILES = {1: 'model1', 2: 'model2'}


class StateWatch:
    """The orchestrator's latest state name, from its latched topic."""

    def __init__(self, probe: GraphProbe) -> None:
        from cell_msgs.msg import CellState  # noqa: PLC0415
        self.name, self.holes_done, self.changed = '', 0, threading.Event()
        probe.node.create_subscription(CellState, '/cell/orchestrator/state', self._on_state, LATCHED_QOS)

    def _on_state(self, state: Any) -> None:
        self.name, self.holes_done = state.state_name, state.holes_done
        self.changed.set()

    def wait_for(self, name: str, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if not name or self.name == name:
                return True
            self.changed.wait(0.01)
            self.changed.clear()
        return False


def cell_run(run_dir: Path, args: argparse.Namespace, *extra: str) -> subprocess.Popen[str]:
    command = [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', str(args.panels), '--holes',
               str(args.holes), '--seed', str(args.seed), '--rtf', str(args.rtf), '--no-images', '--no-raw-signals',
               '--campaign-id', 'chaos', '-o', str(run_dir), *extra]
    return subprocess.Popen(command, env=child_environment(), stdout=subprocess.PIPE,  # noqa: S603 (our tool)
                            stderr=subprocess.STDOUT, text=True)


def node_pid(run_dir: Path, node: str) -> int | None:
    """The pid the launcher last gave ``node`` (its log: started / respawned ... (pid N))."""
    log = run_dir / 'cell.log'
    text = log.read_text(errors='replace') if log.exists() else ''
    pids = re.findall(rf'\] (?:started|respawned) /cell/{node} \(pid (\d+)\)', text)
    return int(pids[-1]) if pids else None


def wait_started(run_dir: Path, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    log = run_dir / 'cell.log'
    while time.monotonic() < deadline:
        if log.exists() and 'started campaign chaos' in log.read_text(errors='replace'):
            return
        time.sleep(0.2)
    raise SystemExit(f'the campaign in {run_dir} did not start within {timeout_s:g} s')


def finish(process: subprocess.Popen[str], timeout_s: float) -> tuple[int, str]:
    try:
        out, _ = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        out, _ = process.communicate()
    return process.returncode, out


def judge(run_dir: Path) -> dict[str, Any]:
    """The phase's figures from its run folder."""
    figures: dict[str, Any] = {'campaign_completed': (run_dir / 'summary.json').exists()}
    if not figures['campaign_completed']:
        return figures
    summary = json.loads((run_dir / 'summary.json').read_text())
    rows = read_holes_csv(run_dir / 'holes.csv')
    figures['campaign_completed'] = summary['faults'] == 0 and summary['aborted'] == 0
    figures.update(holes=len(rows), manual_inspections=summary['manual_inspections'],
                   restarts=summary.get('node_restarts', 0))
    # By the cut's record id: a cut made twice under one id is the drive's next cut in its own count.
    made: dict[str, set[tuple[int, float]]] = {}
    for bag in sorted(run_dir.glob('bag*')):
        if (bag / 'metadata.yaml').exists():
            topic = '/cell/sim/hole_truth'
            for truth in BagReader(bag).decoded([topic]).get(topic, []):
                made.setdefault(truth.record_id, set()).add((truth.cut, round(truth.depth_mm, 9)))
    figures['holes_cut_twice'] = sum(len(cuts) > 1 for cuts in made.values())
    lost = duplicated = 0
    for n, name in MODEL_FILES.items():
        model = store.load(store.model_path(run_dir / 'gpr', name), name)
        ids = Counter(model.ids)
        duplicated += sum(count - 1 for count in ids.values())
        places = Counter(tuple(sample.rsplit('_', 3)[1:]) for sample in ids)
        duplicated += sum(count - 1 for count in places.values())
        for row in rows:
            learnable = row[f'inspected{n}'] and row[f'inspection_valid{n}'] and row[f'features_valid{n}']
            if learnable and record_id('chaos', row['panel'], row['hole'], n) not in ids:
                lost += 1
    figures.update(labels_lost=lost, labels_duplicated=duplicated)
    return figures


def phase_nodes(run_dir: Path, args: argparse.Namespace, rng: np.random.Generator,
                watch: StateWatch) -> dict[str, Any]:
    began = time.monotonic()
    process = cell_run(run_dir, args)
    wait_started(run_dir)
    extra_bag = run_dir.parent / f'{run_dir.name}_recorder_killed'
    recorder = subprocess.Popen(  # noqa: S603 (our tool)
        [str(find_executable('cell_bag', 'bag_record')), '-a', '-o', str(extra_bag), '-x', r'.*/_action/feedback'],
        env=child_environment(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    order = list(TARGETS)
    rng.shuffle(order)
    kills, log = 0, []
    recorder_kill_after = int(rng.integers(2, len(order)))
    for index, node in enumerate(order):
        time.sleep(float(rng.uniform(args.gap_s, 1.5 * args.gap_s)))
        if process.poll() is not None:
            break
        if not watch.wait_for(TARGETS[node], 60.0):
            log.append(f'{node}: state {TARGETS[node]} not seen in 60 s, killed anyway')
        pid = node_pid(run_dir, node)
        if pid is None:
            continue
        os.kill(pid, signal.SIGKILL)
        kills += 1
        log.append(f'{time.monotonic() - began:6.1f} s  SIGKILL {node} (pid {pid}) in {watch.name or "?"}')
        if index == recorder_kill_after:
            recorder.kill()
            recorder.wait()
            log.append(f'{time.monotonic() - began:6.1f} s  SIGKILL a second recorder (bag {extra_bag.name})')
    code, out = finish(process, args.timeout_s)
    if recorder.poll() is None:
        recorder.kill()
        recorder.wait()
    print('\n'.join(log))
    figures = {'kills': kills, 'exit_code': code, 'wall_s': time.monotonic() - began, **judge(run_dir)}
    figures.update(recorder_figures(extra_bag))
    if code != 0:
        print(out[-3000:])
    return figures


def recorder_figures(bag: Path) -> dict[str, Any]:
    """Messages in the killed recorder's complete chunks, and those ``cell bag recover`` restored."""
    from mcap.exceptions import McapError  # noqa: PLC0415
    from mcap.records import Message  # noqa: PLC0415
    from mcap.stream_reader import StreamReader  # noqa: PLC0415
    written = 0
    for file in bag.glob('*.mcap'):
        with file.open('rb') as stream, contextlib.suppress(McapError, EOFError, struct.error):
            for record in StreamReader(stream, skip_magic=False).records:  # up to where the kill cut it
                written += isinstance(record, Message)
    result = subprocess.run([str(find_executable('cell_campaign', 'cell')), 'bag', 'recover', str(bag)],  # noqa: S603
                            env=child_environment(), capture_output=True, text=True, timeout=300, check=False)
    match = re.search(r'recovered (\d+) messages', result.stdout)
    recovered = int(match.group(1)) if match else -1
    return {'recorder_messages_in_complete_chunks': written, 'recorder_messages_recovered': recovered}


def phase_launcher(run_dir: Path, args: argparse.Namespace, rng: np.random.Generator) -> dict[str, Any]:
    began = time.monotonic()
    process = cell_run(run_dir, args)
    wait_started(run_dir)
    time.sleep(float(rng.uniform(0.3, 0.6)) * args.expected_s)
    process.kill()
    process.communicate()
    killed_at = time.monotonic() - began
    time.sleep(3.0)  # its nodes end on their parent's death (SIGTERM)
    resumed = subprocess.Popen(  # noqa: S603 (our tool)
        [str(find_executable('cell_campaign', 'cell')), 'run', '--resume', str(run_dir)], env=child_environment(),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    code, out = finish(resumed, args.timeout_s)
    print(f'{killed_at:6.1f} s  SIGKILL cell run; resumed: exit {code}')
    if code != 0:
        print(out[-3000:])
    return {'kills': 1, 'exit_code': code, 'wall_s': time.monotonic() - began, **judge(run_dir)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--panels', type=int, default=2)
    parser.add_argument('--holes', type=int, default=22)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rtf', type=float, default=40.0)
    parser.add_argument('--gap-s', type=float, default=6.0, help='least wall time between two kills')
    parser.add_argument('--timeout-s', type=float, default=1200.0)
    parser.add_argument('--skip-baseline', action='store_true')
    parser.add_argument('--keep', metavar='DIR', help='write the run folders there (default: a temporary one)')
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    figures: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix='chaos-bench-') as directory, reserve_domain_id() as domain, \
            GraphProbe(domain_id=domain, name='chaos_bench') as probe:
        work = Path(args.keep or directory)
        work.mkdir(parents=True, exist_ok=True)
        watch = StateWatch(probe)
        baseline_s = None
        if not args.skip_baseline:
            began = time.monotonic()
            code, out = finish(cell_run(work / 'baseline', args), args.timeout_s)
            baseline_s = time.monotonic() - began
            print(f'baseline: exit {code}, {baseline_s:.0f} s')
            if code != 0:
                print(out[-3000:])
        args.expected_s = baseline_s or 1.3 * args.panels * args.holes
        for phase, run in (('nodes', lambda: phase_nodes(work / 'nodes', args, rng, watch)),
                           ('launcher', lambda: phase_launcher(work / 'launcher', args, rng))):
            result = run()
            if baseline_s:
                result['wall_time_overhead_pct'] = round(100.0 * (result['wall_s'] / baseline_s - 1.0), 1)
            print(f'{phase}: ' + ', '.join(f'{k} {v:.1f}' if isinstance(v, float) else f'{k} {v}'
                                           for k, v in result.items()))
            figures[phase] = result
        figures['baseline_wall_s'] = baseline_s
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
