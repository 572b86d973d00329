"""The main job end to end, small: `cell run` launches the cell with a recorder, runs a short campaign,
and writes the bag, holes.csv, summary.json, report.html and the figures."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

from cell_bag.reader import BagReader
from cell_bringup.ament import find_executable
from cell_bringup.process import child_environment
from cell_campaign.redecide.sweep import RANDOM_DRAWS
from cell_campaign.report import read_holes_csv


def test_cell_run_writes_a_run_folder_from_its_own_bag(ros_domain: int, tmp_path: Path) -> None:
    run_dir = tmp_path / 'run'
    command = [str(find_executable('cell_campaign', 'cell')), 'run', '--panels', '1', '--holes', '12',
               '--initial-dataset-size', '10', '--rtf', '30', '--no-images', '--campaign-id', 'smoke',
               '-o', str(run_dir), '--timeout', '400']
    process = subprocess.Popen(command, env=child_environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    try:
        out, _ = process.communicate(timeout=600)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    log = (run_dir / 'cell.log').read_text() if (run_dir / 'cell.log').exists() else ''
    assert process.returncode == 0, out[-4000:] + log[-4000:]
    rows = read_holes_csv(run_dir / 'holes.csv')
    assert [(r['panel'], r['hole']) for r in rows] == [(1, h) for h in range(1, 13)]
    assert all(r['verdict'] == 'in_tolerance' for r in rows)
    assert all(abs(r['true_depth2_mm'] - 2.74) <= 0.2 for r in rows)  # the truth, from the bag
    summary = json.loads((run_dir / 'summary.json').read_text())
    assert summary['holes'] == 12 and summary['final_in_tol_pct'] == 100.0
    assert summary['inspections_model1'] >= 10 and summary['campaign_id'] == 'smoke'
    # Where the time went: the orchestrator's steps (12 holes, 2 cuts each) and every process's CPU.
    assert summary['step_calls']['cut'] >= 24 and summary['step_wall_s']['cut'] > 0, summary['step_calls']
    assert {'gpr', 'orchestrator', 'recorder', 'cell run'} <= set(summary['node_cpu_s'])
    assert all(seconds > 0 for seconds in summary['node_cpu_s'].values()), summary['node_cpu_s']
    assert 'wall time per hole:' in out and 'Where the time goes' in (run_dir / 'report.html').read_text()
    html = (run_dir / 'report.html').read_text()
    for figure in sorted(run_dir.glob('fig*.png')):
        assert figure.name in html and figure.stat().st_size > 5000
    assert len(list(run_dir.glob('fig*.png'))) == 6
    topics = BagReader(run_dir / 'bag').topics
    assert '/cell/orchestrator/hole_records' in topics and '/cell/daq/accel_z' in topics
    assert '/cell/camera/image' not in topics  # --no-images
    # The last hole's record too: the graph stops only once the recorder has acknowledged them all.
    records = BagReader(run_dir / 'bag').decoded(['/cell/orchestrator/hole_records'])['/cell/orchestrator/hole_records']
    assert sorted(r.hole for r in records) == list(range(1, 13))
    assert 'holes in' in out and 'paper' in out

    # The studies: the run's bag replayed under the sweep's settings, added to the report.
    studies = subprocess.run([str(find_executable('cell_campaign', 'cell')), 'report', str(run_dir), '--studies'],
                             env=child_environment(), capture_output=True, text=True, timeout=600, check=False)
    assert studies.returncode == 0, studies.stdout[-3000:] + studies.stderr[-3000:]
    table = (run_dir / 'studies' / 'redecide.csv').read_text().splitlines()
    # 11 active settings, RANDOM_DRAWS draws of the random policy beside each of the 6 thetas
    assert len(table) == 1 + 11 + 6 * RANDOM_DRAWS and table[0].startswith('label,policy')
    assert 'max |error| of the non-inspected (mm), active against random draws' in studies.stdout
    html = (run_dir / 'report.html').read_text()
    assert 'Studies: the same campaign redecided offline' in html and 'studies/redecide_tradeoff.png' in html
    assert (run_dir / 'studies' / 'redecide_tradeoff.png').stat().st_size > 10_000
