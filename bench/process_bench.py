"""How hard is the simulated process: its statistics for several seeds, beside the paper's targets.

For each seed (scenario seed = P seed, as ``cell run --seed``), 308 holes cut twice under the
paper's protocol through the process model, the DAQ's signal synthesis and the feature extractor
(cell_campaign.process_study, no ROS), and 40 rendered images measured by the inspector. Prints one
row per seed, then one JSON line with the per-seed figures and their ranges.

Targets (from the paper): first cuts mostly deeper than D1; every final depth within
+-0.2 mm of D2, E2 std 0.04-0.06 mm; camera minus truth 0.015-0.025 mm rms; at least 0.03 mm of
the depth error Y - T unexplained by a ridge fit of the features (panel 1 -> panels 2-4); no
feature with |r| > 0.9 against Y - T.

Run: tools/in_workspace.sh python bench/process_bench.py [--seeds 0,1,2,3,4] [--scenario FILE]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from cell_campaign.process_study import camera_errors, process_statistics, simulate_campaign
from cell_sim.scenario import load_scenario

COLUMNS = (('holes_usable', 'usable', '{:d}'), ('first_cut_frac_deeper_than_d1', 'Y1>D1', '{:.2f}'),
           ('final_error_std_mm', 'E2 std', '{:.4f}'), ('final_max_abs_error_mm', 'max|E2|', '{:.3f}'),
           ('camera_error_rms_mm', 'camera', '{:.4f}'), ('unexplained_mm_cut1', 'unexpl.1', '{:.4f}'),
           ('unexplained_mm_cut2', 'unexpl.2', '{:.4f}'), ('max_abs_r_cut1', '|r|max1', '{:.2f}'),
           ('max_abs_r_cut2', '|r|max2', '{:.2f}'), ('drift_sigmas_ae_rms.td.mean', 'drift AE', '{:.1f}'))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2,3,4')
    parser.add_argument('--scenario', default=None, help='a scenario file merged over the default')
    parser.add_argument('--images', type=int, default=40, help='rendered images per seed')
    args = parser.parse_args()
    rows = []
    print('seed  ' + '  '.join(f'{label:>8}' for _, label, _ in COLUMNS) + '  time s')
    for seed in [int(s) for s in args.seeds.split(',')]:
        began = time.perf_counter()
        scenario = load_scenario(args.scenario, overrides={'seed': seed})
        holes = simulate_campaign(scenario, seed=seed)
        stats = process_statistics(holes)
        errors = camera_errors(scenario, holes, args.images)
        stats['camera_error_rms_mm'] = float(np.sqrt(np.nanmean(errors**2)))
        stats['camera_images_invalid'] = int(np.isnan(errors).sum())
        stats['seed'], stats['time_s'] = seed, time.perf_counter() - began
        rows.append(stats)
        print(f'{seed:4d}  ' + '  '.join(f'{fmt.format(stats[key]):>8}' for key, _, fmt in COLUMNS)
              + f'  {stats["time_s"]:6.1f}', flush=True)
    ranges = {key: [min(r[key] for r in rows), max(r[key] for r in rows)] for key, _, _ in COLUMNS}
    print(json.dumps({'seeds': [r['seed'] for r in rows], 'ranges': ranges, 'per_seed': rows}))


if __name__ == '__main__':
    main()
