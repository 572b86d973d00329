"""How well a model's first fit knows its own uncertainty: the variance scale from panel 1 against
the scale the later panels need.

The GPR's predictive variance is scaled at every cold fit by a cross-validation of the whole fit
(``gpr_service.model``, stage C). At the first fit that cross-validation has only the initial
dataset, panel 1's 43 holes. This benchmark measures, per seed and model, on the simulated
process without ROS (``cell_campaign.process_study``, the paper's protocol, labels = the camera
gauge's reading, as the models learn):

- ``estimated``: the scale the first fit's cross-validation chose;
- ``needed``: the scale that makes the same fit's z-scores unit on panels 2-7, mean((y - mu)^2 /
  std_y^2) before scaling (what a perfect calibration would have chosen);
- the +-2 std_y coverage of panels 2-7 with the estimated scale, and the share of their cuts whose
  std_y exceeds theta (0.06 mm) with the estimated and with the needed scale: how far a wrong scale
  moves the decisions. With theta near the models' noise it moves them a long way.

The spread of log(estimated / needed) across seeds is the calibration's error; a sample variance
of 43 Gaussian residuals alone scatters by sqrt(2 / 42) = 0.22 in log. ``--gpr KEY=VALUE`` sets
a GprConfig field for a variant.

Run: tools/in_workspace.sh python bench/calibration_bench.py [--seeds 0,1,2,3,4] [--jobs 2]
     [--gpr KEY=VALUE]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import math
from typing import Any

import numpy as np
from active_learning_bench import overrides  # KEY=VALUE as a config field, the same parsing

from cell_campaign.process_study import simulate_campaign
from cell_sim.scenario import load_scenario
from gpr_service.model import GprConfig, GprModel, limit_threads
from orchestrator.features import feature_names
from orchestrator.procedure import ProcedureConfig

THETA_MM = ProcedureConfig().theta1_mm
INITIAL_PANEL = 1


def seed_figures(seed: int, gpr: dict[str, Any]) -> list[dict[str, Any]]:
    limit_threads(1)
    holes = [h for h in simulate_campaign(load_scenario(None, overrides={'seed': seed}), seed=seed) if h.usable]
    panel = np.array([h.panel for h in holes])
    names = feature_names()
    rows = []
    for m in (1, 2):
        cuts = [h.cuts[m - 1] for h in holes]
        x = np.array([c.features for c in cuts])
        # What the models learn by default (model_target 'offset'): the camera's depth less the target.
        y = np.array([c.gauge_depth_mm - c.outcome.target_mm for c in cuts])
        train, test = panel == INITIAL_PANEL, panel > INITIAL_PANEL
        model = GprModel(f'model{m}', GprConfig(**gpr))
        model.train([str(i) for i in range(int(train.sum()))], x[train], y[train], names)
        estimated = model.state.variance_scale
        prediction = model.predict(x[test])
        z2 = ((y[test] - prediction.mean) / prediction.std_y) ** 2
        needed = float(np.mean(z2)) * estimated
        std_y_needed = prediction.std_y * math.sqrt(needed / estimated)
        rows.append({'seed': seed, 'model': m, 'estimated': estimated, 'needed': needed,
                     'log_ratio': math.log(estimated / needed),
                     'coverage_2std_y': float(np.mean(z2 <= 4.0)),
                     'above_theta_estimated': float(np.mean(prediction.std_y > THETA_MM)),
                     'above_theta_needed': float(np.mean(std_y_needed > THETA_MM)),
                     'noise_std_mm': model.last_report.noise_std_mm if model.last_report else None})
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2,3,4')
    parser.add_argument('--jobs', type=int, default=2, help='seeds at once (one core each)')
    parser.add_argument('--gpr', action='append', default=[], metavar='KEY=VALUE')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    gpr = overrides(GprConfig(), args.gpr)
    with concurrent.futures.ProcessPoolExecutor(max(1, args.jobs)) as pool:
        rows = [row for rows in pool.map(seed_figures, seeds, [gpr] * len(seeds)) for row in rows]
    print(f'{"seed":>4} {"model":>5} {"estimated":>9} {"needed":>6} {"ratio":>5} {"cov 2sd":>7} '
          f'{"std_y>theta: estimated":>22} {"needed":>6}')
    for r in rows:
        print(f'{r["seed"]:4d} {r["model"]:5d} {r["estimated"]:9.2f} {r["needed"]:6.2f} '
              f'{math.exp(r["log_ratio"]):5.2f} {r["coverage_2std_y"]:7.3f} {r["above_theta_estimated"]:22.2f} '
              f'{r["above_theta_needed"]:6.2f}')
    log_ratio = np.array([r['log_ratio'] for r in rows])
    log_needed = np.log([r['needed'] for r in rows])
    summary = {'log_ratio_mean': float(log_ratio.mean()), 'log_ratio_sd': float(log_ratio.std(ddof=1)),
               'needed_median': float(np.exp(np.median(log_needed))), 'log_needed_sd': float(log_needed.std(ddof=1)),
               'coverage_min': min(r['coverage_2std_y'] for r in rows)}
    print(f'log(estimated / needed): mean {summary["log_ratio_mean"]:+.2f}, sd {summary["log_ratio_sd"]:.2f} '
          f'(43 Gaussian residuals alone: 0.22); the needed scale: median {summary["needed_median"]:.2f}, '
          f'sd of its log across seeds and models {summary["log_needed_sd"]:.2f}')
    print(json.dumps({'seeds': seeds, 'gpr': gpr, **summary, 'rows': rows}))


if __name__ == '__main__':
    main()
