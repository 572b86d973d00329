"""A campaign's results do not depend on the clock's speed: the same seed at RTF 40 and at --rtf max
(the devices pacing the clock) gives the same hole records, bit for bit, and the same models.

Why bit for bit holds: every random draw is seeded by the hole and cut (the simulator's physics, the
DAQ's signals, each image's noise), the features are computed from sample indices, not from when a
block arrived, and the GP fits run single-threaded on the same rows in the same order. Only time
stamps and wall time differ.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from cell_bringup.testing import CellCommand
from cell_campaign.report import read_holes_csv

# One panel's worth of holes (44), over two panels so that both models predict on the second.
CAMPAIGN = ['--panels', '2', '--holes', '22', '--initial-dataset-size', '12', '--seed', '3', '--no-images',
            '--timeout', '500']


def run(run_dir: Path, rtf: str) -> str:
    command = CellCommand('run', *CAMPAIGN, '--rtf', rtf, '--campaign-id', 'speed', '-o', str(run_dir))
    try:
        code, out = command.finish(timeout_s=600)
    finally:
        command.close()
    log = (run_dir / 'cell.log').read_text() if (run_dir / 'cell.log').exists() else ''
    assert code == 0, out[-4000:] + log[-4000:]
    return log


@pytest.mark.timeout(900)  # two campaigns of 44 holes, about 75 + 45 s
def test_the_same_campaign_at_rtf_40_and_max_gives_the_same_holes(ros_domain: int, tmp_path: Path) -> None:
    slow_log = run(tmp_path / 'rtf40', '40')
    fast_log = run(tmp_path / 'max', 'max')
    slow = (tmp_path / 'rtf40' / 'holes.csv').read_text().splitlines()
    fast = (tmp_path / 'max' / 'holes.csv').read_text().splitlines()
    assert len(slow) == 1 + 44
    # Decisions, predictions and their std, datasets, measurements, true and final depths, verdicts.
    for row, (a, b) in enumerate(zip(slow, fast, strict=True)):
        assert a == b, f'row {row}:\n  rtf 40: {a}\n  max:    {b}'
    rows = read_holes_csv(tmp_path / 'max' / 'holes.csv')
    assert sum(bool(r['predicted1']) for r in rows) >= 20 and sum(bool(r['predicted2']) for r in rows) >= 20
    # The models each campaign leaves: the same rows and the same fitted state.
    for model in ('model1', 'model2'):
        with np.load(tmp_path / 'rtf40' / 'gpr' / f'{model}.gpr.npz', allow_pickle=False) as a, \
                np.load(tmp_path / 'max' / 'gpr' / f'{model}.gpr.npz', allow_pickle=False) as b:
            assert sorted(a.files) == sorted(b.files)
            for key in set(a.files) - {'meta'}:
                assert np.array_equal(a[key], b[key]), f'{model}: {key} differs'
            meta_a, meta_b = json.loads(str(a['meta'])), json.loads(str(b['meta']))
            for meta in (meta_a, meta_b):  # how long the last fit took: wall time, the one thing apart
                meta['last_report'].pop('fit_time_s')
            assert meta_a == meta_b
    # The fast run was paced by its devices, not merely fast: nothing lost, no hold dropped.
    for log in (slow_log, fast_log):
        assert 'not renewed' not in log
        lost = [line for line in log.splitlines() if line.startswith('[recorder] /cell/')]
        assert lost and all(line.split()[-1] == '0' for line in lost), lost
