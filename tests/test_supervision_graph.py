"""A campaign survives SIGKILLs: `cell run` whose nodes (every one of the cell, in two campaigns)
are each killed mid-campaign restarts them, goes on, cuts no hole twice, never sends the clock back
and reports the restarts; a `cell run` killed itself goes on with `cell run --resume`; one sent SIGTERM
aborts its campaign and ends every node."""

from __future__ import annotations

import itertools
import json
import os
import re
import signal
import subprocess
import time
from collections import Counter
from pathlib import Path

import pytest

from cell_bag.reader import BagReader
from cell_bringup.ament import find_executable
from cell_bringup.process import child_environment
from cell_campaign.report import read_holes_csv
from cell_common.capture_ids import record_id
from gpr_service import store


def current_pid(log: Path, node: str) -> int | None:
    """The pid the launcher last gave ``node`` (its own log lines: started / respawned ... (pid N))."""
    pids = re.findall(rf'\] (?:started|respawned) /cell/{node} \(pid (\d+)\)', log.read_text() if log.exists() else '')
    return int(pids[-1]) if pids else None


def wait_for(predicate, timeout_s: float) -> bool:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.2)
    return False


def run_with_kills(run_dir: Path, campaign: str, holes: int, kills: list[tuple[float, str]]) -> tuple[int, str, str]:
    """A 1-panel `cell run` whose nodes are killed (SIGKILL) once it started, each of ``kills`` (gap in s,
    node) that long after the one before: its exit code, its output and its log."""
    command = [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', '1', '--holes', str(holes),
               '--initial-dataset-size', '10', '--rtf', '30', '--no-images', '--no-raw-signals',
               '--campaign-id', campaign, '-o', str(run_dir), '--timeout', '500']
    process = subprocess.Popen(command, env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    log = run_dir / 'cell.log'
    try:
        assert wait_for(lambda: f'started campaign {campaign}' in (log.read_text() if log.exists() else ''), 180.0)
        for gap_s, node in kills:
            time.sleep(gap_s)
            pid = current_pid(log, node)
            assert pid is not None and process.poll() is None
            os.kill(pid, signal.SIGKILL)
        out, _ = process.communicate(timeout=600)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return process.returncode, out, log.read_text()


@pytest.mark.parametrize(('nodes', 'gap_s'), [
    (('gpr', 'spindle_drive', 'orchestrator', 'sim_clock'), 7.0),
    (('master_robot', 'camera', 'inspector', 'slave_robot', 'feature_extractor', 'daq'), 4.0),
], ids=['models_drive_orchestrator_clock', 'robots_sensors_inspection'])
def test_a_campaign_goes_on_through_killed_nodes(ros_domain: int, tmp_path: Path, nodes: tuple[str, ...],
                                                 gap_s: float) -> None:
    run_dir = tmp_path / 'run'
    code, out, text = run_with_kills(run_dir, 'chaos', 14, [(gap_s, node) for node in nodes])
    killed = list(nodes)
    assert code == 0, out[-4000:] + text[-4000:]
    for node in killed:
        assert f'/cell/{node} exited with code -9' in text and f'respawned /cell/{node}' in text
    rows = read_holes_csv(run_dir / 'holes.csv')
    assert [(r['panel'], r['hole']) for r in rows] == [(1, h) for h in range(1, 15)]
    # A cut the orchestrator or the drive died in is never repeated: that hole goes to manual
    # inspection. Every other hole is finished, and in tolerance.
    verdicts = Counter(r['verdict'] for r in rows)
    assert set(verdicts) <= {'in_tolerance', 'manual_inspection'} and verdicts['manual_inspection'] <= 2, verdicts
    final = [r['true_depth3_mm'] if r['third_cut'] else r['true_depth2_mm']
             for r in rows if r['verdict'] == 'in_tolerance']
    assert all(abs(depth - 2.74) <= 0.2 for depth in final), rows
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['node_restarts'] == len(nodes)
    assert [part.split(' at ')[0] for part in summary['node_restarts_detail'].split('; ')] == killed
    # No hole cut twice: each cut of each hole has one depth in the simulator's truth (a restarted
    # drive latches its holes' truth again, so a cut may be there twice, with the same depth).
    decoded = BagReader(run_dir / 'bag').decoded(['/cell/sim/hole_truth', '/clock'])
    truths = decoded['/cell/sim/hole_truth']
    # A restarted clock goes on from its time file: simulated time never goes back.
    times = [message.clock.sec * 1_000_000_000 + message.clock.nanosec for message in decoded['/clock']]
    assert times and all(later >= earlier for earlier, later in itertools.pairwise(times))
    # By the orchestrator's record id of the cut: a cut made twice under one id would be the drive's
    # next cut of the hole in its own count, with a depth of its own.
    cuts: dict[str, set[tuple[int, float]]] = {}
    for truth in truths:
        cuts.setdefault(truth.record_id, set()).add((truth.cut, truth.depth_mm))
    assert {(t.panel, t.hole) for t in truths} == {(1, h) for h in range(1, 15)}
    assert all(len(made) == 1 for made in cuts.values()), cuts
    assert all(cut <= 3 for made in cuts.values() for cut, _ in made)
    assert 'node restarts' in out


def test_a_campaign_whose_launcher_was_killed_goes_on_with_resume(ros_domain: int, tmp_path: Path) -> None:
    run_dir = tmp_path / 'run'
    cell = str(find_executable('cell_campaign', 'cell'))
    process = subprocess.Popen([cell, 'run', '--panels', '1', '--holes', '14', '--initial-dataset-size', '10',
                                '--rtf', '30', '--no-images', '--no-raw-signals', '--campaign-id', 'cut_off',
                                '-o', str(run_dir)], env=child_environment(), stdout=(tmp_path / 'first.out').open('w'),
                               stderr=subprocess.STDOUT)
    log = run_dir / 'cell.log'
    try:
        started = wait_for(lambda: 'started campaign cut_off' in (log.read_text() if log.exists() else ''), 120.0)
        assert started, (tmp_path / 'first.out').read_text()[-3000:]
        time.sleep(10.0)
        names = ('recorder', 'sim_clock', 'master_robot', 'slave_robot', 'spindle_drive', 'daq', 'camera',
                 'inspector', 'gpr', 'feature_extractor', 'orchestrator')
        nodes = [pid for node in names if (pid := current_pid(log, node)) is not None]
        process.kill()  # SIGKILL: no shutdown of its own; the kernel sends its nodes SIGTERM
        process.wait()
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert len(nodes) == len(names) and wait_for(lambda: not any(Path(f'/proc/{pid}').exists() for pid in nodes), 30.0)
    assert not (run_dir / 'summary.json').exists()
    resumed = subprocess.run([cell, 'run', '--resume', str(run_dir)], env=child_environment(), capture_output=True,
                             text=True, timeout=600, check=False)
    assert resumed.returncode == 0, resumed.stdout[-4000:] + log.read_text()[-4000:]
    assert 'resuming campaign cut_off' in resumed.stdout
    assert (run_dir / 'bag' / 'metadata.yaml').exists() and (run_dir / 'bag_2' / 'metadata.yaml').exists()
    rows = read_holes_csv(run_dir / 'holes.csv')
    assert [(r['panel'], r['hole']) for r in rows] == [(1, h) for h in range(1, 15)]
    assert all(r['verdict'] in ('in_tolerance', 'manual_inspection') for r in rows)
    # No cut twice across the two bags, and every label the models asked for is in their datasets.
    depths: dict[str, set[float]] = {}
    for bag in ('bag', 'bag_2'):
        for truth in BagReader(run_dir / bag).decoded(['/cell/sim/hole_truth'])['/cell/sim/hole_truth']:
            depths.setdefault(truth.record_id, set()).add(truth.depth_mm)
    assert all(len(values) == 1 for values in depths.values()), depths
    for n in (1, 2):
        dataset = store.load(store.model_path(run_dir / 'gpr', f'model{n}'), f'model{n}').ids
        assert len(dataset) == len(set(dataset))
        learnable = [record_id('cut_off', r['panel'], r['hole'], n) for r in rows
                     if r[f'inspected{n}'] and r[f'inspection_valid{n}'] and r[f'features_valid{n}']]
        assert set(learnable) <= set(dataset)


def test_a_campaign_goes_on_through_a_killed_recorder(ros_domain: int, tmp_path: Path) -> None:
    """The restarted recorder writes a bag of its own (bag_2); the killed one's is recovered at the end
    (or set aside if it holds nothing), and the hole records published while no recorder listened come
    to the new one (latched)."""
    run_dir = tmp_path / 'run'
    code, out, text = run_with_kills(run_dir, 'recorder', 12, [(8.0, 'recorder')])
    assert code == 0, out[-4000:] + text[-4000:]
    assert '/cell/recorder exited with code -9' in text and 'respawned /cell/recorder' in text
    assert 'bag was not closed: recovering it' in out, out[-3000:]
    # The killed recorder's bag is recovered, or set aside when nothing of it had reached the disk
    # (its first chunk still in memory: a 0-byte file).
    killed = 'bag' if (run_dir / 'bag' / 'metadata.yaml').exists() else 'bag.unusable'
    assert killed == 'bag' or 'bag cannot be recovered' in out, out[-3000:]
    assert (run_dir / 'bag_2' / 'metadata.yaml').exists()
    rows = read_holes_csv(run_dir / 'holes.csv')
    assert [(r['panel'], r['hole']) for r in rows] == [(1, h) for h in range(1, 13)]
    assert all(r['verdict'] == 'in_tolerance' for r in rows)
    # Every hole's record is in one bag or the other: those published while no recorder listened came
    # to the new one, latched.
    records = [BagReader(run_dir / bag).decoded(['/cell/orchestrator/hole_records'])['/cell/orchestrator/hole_records']
               for bag in ('bag', 'bag_2') if (run_dir / bag / 'metadata.yaml').exists()]
    assert {r.hole for bag in records for r in bag} == set(range(1, 13))
    assert records[-1], 'the new recorder got no hole record'
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['node_restarts'] == 1 and summary['node_restarts_detail'].startswith('recorder at ')


def test_a_campaign_stopped_by_sigterm_aborts_and_ends_every_node(ros_domain: int, tmp_path: Path) -> None:
    run_dir = tmp_path / 'run'
    process = subprocess.Popen(
        [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', '1', '--holes', '14',
         '--initial-dataset-size', '10', '--rtf', '30', '--no-images', '--no-raw-signals', '--campaign-id', 'stopped',
         '-o', str(run_dir)], env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    log = run_dir / 'cell.log'
    try:
        assert wait_for(lambda: 'started campaign stopped' in (log.read_text() if log.exists() else ''), 120.0)
        time.sleep(3.0)
        names = ('recorder', 'sim_clock', 'master_robot', 'slave_robot', 'spindle_drive', 'daq', 'camera',
                 'inspector', 'gpr', 'feature_extractor', 'orchestrator')
        nodes = [pid for node in names if (pid := current_pid(log, node)) is not None]
        process.send_signal(signal.SIGTERM)
        out, _ = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert 'interrupted: aborting the campaign' in out, out[-3000:]
    assert process.returncode == 1, out[-3000:]  # not a completed campaign
    assert len(nodes) == len(names) and not any(Path(f'/proc/{pid}').exists() for pid in nodes)
