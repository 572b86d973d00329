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
a GprConfig field for a variant. ``--trained-panels 1,2,3`` fits also on panels 1..K for each K
(and measures the need on the panels after K): the needed scale at each size, and the exponent
of its fall with the rows, ``needed ~ a * (rows / 43) ** -b`` (GprConfig's
``variance_scale_prior_exponent``).

Run: tools/in_workspace.sh python bench/calibration_bench.py [--seeds 0,1,2,3,4] [--jobs 2]
     [--gpr KEY=VALUE] [--trained-panels 1] [--scenario FILE]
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
from gpr_service.model import PRIOR_REFERENCE_ROWS, GprConfig, GprModel, limit_threads
from orchestrator.features import feature_names
from orchestrator.procedure import ProcedureConfig

THETA_MM = ProcedureConfig().theta1_mm


def seed_figures(seed: int, gpr: dict[str, Any], trained_panels: list[int],
                 scenario_path: str | None = None) -> list[dict[str, Any]]:
    limit_threads(1)
    scenario = load_scenario(scenario_path, overrides={'seed': seed})
    holes = [h for h in simulate_campaign(scenario, seed=seed) if h.usable]
    panel = np.array([h.panel for h in holes])
    names = feature_names()
    rows = []
    for m, last in ((m, last) for m in (1, 2) for last in trained_panels):
        cuts = [h.cuts[m - 1] for h in holes]
        x = np.array([c.features for c in cuts])
        # What the models learn by default (model_target 'offset'): the camera's depth less the target.
        y = np.array([c.gauge_depth_mm - c.outcome.target_mm for c in cuts])
        train, test = panel <= last, panel > last
        model = GprModel(f'model{m}', GprConfig(**gpr))
        model.train([str(i) for i in range(int(train.sum()))], x[train], y[train], names)
        estimated = model.state.variance_scale
        prediction = model.predict(x[test])
        z2 = ((y[test] - prediction.mean) / prediction.std_y) ** 2
        needed = float(np.mean(z2)) * estimated
        std_y_needed = prediction.std_y * math.sqrt(needed / estimated)
        rows.append({'seed': seed, 'model': m, 'panels': last, 'rows': int(train.sum()),
                     'estimated': estimated, 'needed': needed,
                     'log_ratio': math.log(estimated / needed),
                     'coverage_2std_y': float(np.mean(z2 <= 4.0)),
                     'above_theta_estimated': float(np.mean(prediction.std_y > THETA_MM)),
                     'above_theta_needed': float(np.mean(std_y_needed > THETA_MM)),
                     'noise_std_mm': model.last_report.noise_std_mm if model.last_report else None})
    return rows


def size_summary(rows: list[dict[str, Any]], trained: list[int]) -> dict[Any, dict[str, float]]:
    """Per fitted size: the needed scale's median and the estimate's error; over the sizes, the fall
    of the needed scale with the rows (least squares in log)."""
    by_size: dict[Any, dict[str, float]] = {}
    for last in trained:
        of = [r for r in rows if r['panels'] == last]
        needed, ratio = np.log([r['needed'] for r in of]), np.array([r['log_ratio'] for r in of])
        size = by_size[last] = {'rows_median': float(np.median([r['rows'] for r in of])),
                                'needed_median': float(np.exp(np.median(needed))),
                                'log_ratio_mean': float(ratio.mean()), 'log_ratio_sd': float(ratio.std(ddof=1))}
        print(f'fitted on panels 1-{last} ({size["rows_median"]:.0f} rows): needed scale median '
              f'{size["needed_median"]:.2f}, log(estimated / needed) mean {size["log_ratio_mean"]:+.2f} '
              f'sd {size["log_ratio_sd"]:.2f}')
    if len(trained) > 1:
        log_rows = np.log(np.array([r['rows'] for r in rows]) / PRIOR_REFERENCE_ROWS)
        (log_a, slope), *_ = np.linalg.lstsq(np.vstack([np.ones_like(log_rows), log_rows]).T,
                                              np.log([r['needed'] for r in rows]), rcond=None)
        print(f'needed ~ {math.exp(log_a):.2f} * (rows / {PRIOR_REFERENCE_ROWS}) ** -{-slope:.3f} '
              '(least squares in log over every seed, model and size)')
        by_size['fit'] = {'scale_at_reference': math.exp(log_a), 'exponent': -slope}
    return by_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2,3,4')
    parser.add_argument('--jobs', type=int, default=2, help='seeds at once (one core each)')
    parser.add_argument('--gpr', action='append', default=[], metavar='KEY=VALUE')
    parser.add_argument('--trained-panels', default='1', help='fit on panels 1..K for each K (comma separated)')
    parser.add_argument('--scenario', default=None, help='a scenario file merged over the default')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    trained = [int(k) for k in args.trained_panels.split(',')]
    gpr = overrides(GprConfig(), args.gpr)
    with concurrent.futures.ProcessPoolExecutor(max(1, args.jobs)) as pool:
        rows = [row for rows in pool.map(seed_figures, seeds, [gpr] * len(seeds), [trained] * len(seeds),
                                         [args.scenario] * len(seeds))
                for row in rows]
    print(f'{"seed":>4} {"model":>5} {"panels":>6} {"rows":>4} {"estimated":>9} {"needed":>6} {"ratio":>5} '
          f'{"cov 2sd":>7} {"std_y>theta: estimated":>22} {"needed":>6}')
    for r in rows:
        print(f'{r["seed"]:4d} {r["model"]:5d} {r["panels"]:6d} {r["rows"]:4d} {r["estimated"]:9.2f} '
              f'{r["needed"]:6.2f} {math.exp(r["log_ratio"]):5.2f} {r["coverage_2std_y"]:7.3f} '
              f'{r["above_theta_estimated"]:22.2f} {r["above_theta_needed"]:6.2f}')
    by_size = size_summary(rows, trained)
    first = [r for r in rows if r['panels'] == trained[0]]
    log_ratio = np.array([r['log_ratio'] for r in first])
    log_needed = np.log([r['needed'] for r in first])
    summary = {'log_ratio_mean': float(log_ratio.mean()), 'log_ratio_sd': float(log_ratio.std(ddof=1)),
               'needed_median': float(np.exp(np.median(log_needed))), 'log_needed_sd': float(log_needed.std(ddof=1)),
               'coverage_min': min(r['coverage_2std_y'] for r in first), 'by_trained_panels': by_size}
    print(f'fitted on panels 1-{trained[0]}: log(estimated / needed): mean {summary["log_ratio_mean"]:+.2f}, '
          f'sd {summary["log_ratio_sd"]:.2f} '
          f'(43 Gaussian residuals alone: 0.22); the needed scale: median {summary["needed_median"]:.2f}, '
          f'sd of its log across seeds and models {summary["log_needed_sd"]:.2f}')
    print(json.dumps({'seeds': seeds, 'scenario': args.scenario, 'gpr': gpr, **summary, 'rows': rows}))


if __name__ == '__main__':
    main()
