"""Benchmark of `cell redecide --sweep`. Prints its figures; the last line is one JSON object.

- sweep_s: wall time of the whole sweep (16 settings, one process per CPU) on the recorded 7-panel
  campaign in bags/, table and plots written; the target is under 300 s on this machine;
- baseline_replay_s: side by side, one replay at the recorded parameters in this process (the
  run's own decisions, 44 + 47 inspections: the cheapest setting); sweep_per_baseline is the ratio;
- replay_matches_run: whether that replay made the run's decisions (it must).

Run: tools/in_workspace.sh python bench/redecide_bench.py [--bag bags/campaign_seed0_paper] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from cell_campaign.redecide import (
    Setting,
    load_campaign,
    replay,
    replay_check,
    sweep,
    table_text,
    write_plots,
    write_table,
)

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'campaign_seed0_paper'
TARGET_S = 300.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bag', type=Path, default=BAG)
    parser.add_argument('--jobs', type=int, default=0, help='processes of the sweep (default one per CPU)')
    args = parser.parse_args()

    began = time.perf_counter()
    campaign = load_campaign(args.bag)
    outcome = replay(campaign, Setting())
    baseline_s = time.perf_counter() - began
    matches = not replay_check(campaign, outcome)

    began = time.perf_counter()
    with tempfile.TemporaryDirectory() as directory:
        rows = sweep(args.bag, jobs=args.jobs, progress=lambda text: print(f'  {text}', flush=True))
        write_table(Path(directory) / 'redecide.csv', rows)
        write_plots(Path(directory), rows)
    sweep_s = time.perf_counter() - began

    print(table_text(rows))
    print(f'baseline: one replay at the recorded parameters  {baseline_s:7.1f} s  '
          f'(the run\'s decisions: {"yes" if matches else "NO"})')
    print(f'sweep: {len(rows)} settings, table and plots      {sweep_s:7.1f} s  '
          f'({sweep_s / baseline_s:.1f} x the baseline; target < {TARGET_S:.0f} s)')
    print(json.dumps({'sweep_s': round(sweep_s, 1), 'settings': len(rows), 'baseline_replay_s': round(baseline_s, 1),
                      'sweep_per_baseline': round(sweep_s / baseline_s, 2), 'replay_matches_run': matches,
                      'target_s': TARGET_S}))


if __name__ == '__main__':
    main()
