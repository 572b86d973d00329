"""The active learning's targets on whole campaigns, in one process per seed: minutes, not hours.

The real procedure (``orchestrator.procedure.Procedure``, the paper's protocol) runs on the
simulated process without ROS: cell_sim's process model and signal synthesis at the DAQ's rates,
the feature extractor, the camera's gauge reading (``process_study.gauge_depth_mm``, plus 0.003 mm
of image noise, instead of rendering and measuring an image) and in-process GPR models
(``gpr_service.model.GprModel``, through ``cell redecide``'s ``InProcessModels``) for the gpr
service. A campaign takes about a minute per seed on one core, against six in the real cell; the
figures differ from a ``cell run`` of the same seed where the camera's reading does. The truth
is used only to score.

Per seed and model it prints the checks of the active learning that a campaign must pass:
reduction over the usable holes in 35-70 %; inspections after the initial phase on every panel
from 2; the drifted panel's inspection rate >= 1.5x that of panels 2-4; no non-inspected
|error| above 0.2 mm (Model 1) / 0.15 mm (Model 2); the half of the non-inspected cuts with the
larger std_y has the larger mean |error|; +-2 std_y coverage of the non-inspected 90-98 % (errors
against the truth, as the report). Beside them, not checked: the mean squared z-score of the
non-inspected and of the inspected predictions (1 where std_y is right; the inspected were chosen
for a high std_y, so below 1 there says the high stds overstate the error) and the drifted
panel's mean std_f over that of panels 2-4 (above 1: an input unlike the training data raised it),
and how likely the max-error check is to fail by chance alone if std_y were exactly right (the
non-inspected errors N(0, std_y^2): 1 - prod(1 - P(|e_i| > limit))), and the informative-std
check's chance to pass with such errors (2000 draws), each summed over the seeds below the table.
Then one JSON line with every figure and the count of failed checks. With ``--random-draws K`` each
seed also runs K campaigns whose inspections are spent at random, at the active policy's budget
per model among the same predicted cuts (cell redecide's random policy, on the simulator), and
the active policy's maximum non-inspected |error| is set beside theirs.

Run: tools/in_workspace.sh python bench/active_learning_bench.py [--seeds 0,1,2,3,4] [--jobs 2]
     [--scenario FILE] [--working-kernel ard|se] [--panels 7] [--gpr KEY=VALUE] [--procedure KEY=VALUE]
     [--random-draws K]
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import functools
import json
import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cell_campaign.process_study import RATES_HZ, feature_config, gauge_depth_mm
from cell_campaign.redecide import InProcessModels
from cell_campaign.report.summary import PAPER_ERROR_LIMIT_MM, chance_of_an_error_beyond
from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import Scenario, load_scenario
from cell_sim.signals import channel_range, synthesize
from gpr_service.model import GprConfig, limit_threads
from orchestrator.features import ChannelData, Record, extract_features, feature_names
from orchestrator.procedure import CutRecord, Features, Measurement, Procedure, ProcedureConfig, Verdict

SkipInspection = Callable[[int, int, CutRecord], bool]

NAMES = feature_names()
DRIFTED_PANEL = 5
IMAGE_NOISE_MM = 0.003
MAX_ERROR_MM = PAPER_ERROR_LIMIT_MM
INFORMATIVE_DRAWS = 2000


class InProcessCell(InProcessModels):
    """The cell as the procedure sees it (orchestrator.procedure.CellPort), in this process."""

    def __init__(self, scenario: Scenario, gpr_config: GprConfig) -> None:
        self.scenario = scenario
        self.model = ProcessModel(scenario)
        self.world = CellWorld(self.model)
        self.config = feature_config(scenario)
        self.truth: dict[tuple[int, int, int], CutOutcome] = {}
        self._features: dict[str, Features] = {}
        self._last: CutOutcome | None = None
        self._captures = 0
        super().__init__(gpr_config)

    def cut(self, record_id: str, panel: int, hole: int, cut: int, target_mm: float) -> None:
        outcome = self.world.cut(panel, hole, target_mm)
        signals = synthesize(self.scenario, outcome, RATES_HZ)
        # float32 on the wire, as the DAQ publishes.
        channels = {name: ChannelData(values.astype(np.float32).astype(np.float64), RATES_HZ[name],
                                      *channel_range(self.scenario, name)) for name, values in signals.items()}
        found = extract_features(Record(record_id, panel, hole, cut, 0, channels), self.config)
        self._features[record_id] = Features(record_id, NAMES, tuple(found.values.tolist()), found.signal_valid,
                                             found.quality_issues)
        self.truth[(panel, hole, cut)] = self._last = outcome
        self._captures = 0

    def features(self, record_id: str) -> Features:
        return self._features[record_id]

    def inspect(self, capture_id: str) -> Measurement:
        assert self._last is not None
        site, self._captures = self._last.site, self._captures + 1
        rng = np.random.default_rng([self.scenario.seed, site.panel, site.hole, self._last.cut, self._captures])
        return Measurement(True, gauge_depth_mm(self.model, self._last) + float(rng.normal(0.0, IMAGE_NOISE_MM)))


def run_procedure(seed: int, panels: int, scenario_path: str | None, gpr: dict[str, Any],
                  procedure_overrides: dict[str, Any], *,
                  skip_inspection: SkipInspection | None = None) -> tuple[Procedure, InProcessCell]:
    """One campaign of ``panels`` panels (seed as ``cell run --seed``), the active policy unless
    ``skip_inspection`` decides instead."""
    scenario = load_scenario(scenario_path, overrides={'seed': seed})
    cell = InProcessCell(scenario, GprConfig(**gpr))
    config = dataclasses.replace(ProcedureConfig(), seed=seed, **procedure_overrides)
    procedure = Procedure(config, cell, skip_inspection=skip_inspection, log=lambda _: None)
    procedure.run(f'bench_seed{seed}', [(p, h) for p in range(1, panels + 1)
                                        for h in range(1, scenario.layout.holes_per_panel + 1)])
    return procedure, cell


def noninspected_errors(procedure: Procedure, cell: InProcessCell, m: int) -> np.ndarray:
    """Truth minus prediction of model ``m``'s predicted cuts that were not inspected, mm."""
    return np.array([cell.truth[(r.panel, r.hole, m)].depth_mm - c.predicted_depth_mm for r in procedure.results
                     for c in r.cuts if c.cut == m and c.predicted and not c.inspected])


def random_draws(seed: int, draws: int, active: Procedure, *args: Any) -> dict[int, list[float]]:
    """The maximum non-inspected |error| of each model under ``draws`` random policies that spend the
    active policy's inspections at holes drawn among the same predicted cuts (as cell redecide's)."""
    predicted = {m: [(r.panel, r.hole) for r in active.results for c in r.cuts if c.cut == m and c.predicted]
                 for m in (1, 2)}
    budget = {m: sum(c.inspected for r in active.results for c in r.cuts if c.cut == m and c.predicted)
              for m in (1, 2)}
    worst: dict[int, list[float]] = {1: [], 2: []}
    for draw in range(1, draws + 1):
        rng = np.random.default_rng([seed, draw, 8])
        chosen = {m: {predicted[m][int(i)] for i in rng.choice(len(predicted[m]), size=budget[m], replace=False)}
                  for m in (1, 2)}
        procedure, cell = run_procedure(seed, *args, skip_inspection=_inspect_only(chosen))
        for m in (1, 2):
            errors = noninspected_errors(procedure, cell, m)
            worst[m].append(float(np.abs(errors).max()) if errors.size else math.nan)
    return worst


def _inspect_only(chosen: dict[int, set[tuple[int, int]]]) -> SkipInspection:
    def skip(panel: int, hole: int, record: CutRecord) -> bool:
        # A cut the active run did not predict (a third cut) is inspected.
        return record.cut in chosen and (panel, hole) not in chosen[record.cut]
    return skip


def campaign(seed: int, panels: int, scenario_path: str | None, gpr: dict[str, Any],
             procedure_overrides: dict[str, Any], *, draws: int = 0) -> dict[str, Any]:
    """One campaign of ``panels`` panels (seed as ``cell run --seed``) and its figures, and
    ``draws`` random policies beside it."""
    limit_threads(1)
    began = time.perf_counter()
    procedure, cell = run_procedure(seed, panels, scenario_path, gpr, procedure_overrides)
    figures: dict[str, Any] = {'seed': seed, 'wall_s': time.perf_counter() - began, 'outcome': str(procedure.outcome)}
    results = procedure.results
    usable = [r for r in results if r.verdict in (Verdict.IN_TOLERANCE, Verdict.OUT_OF_TOLERANCE_DEEP,
                                                  Verdict.OUT_OF_TOLERANCE_SHALLOW)
              and all(c.features_valid for c in r.cuts if c.cut in (1, 2))]
    figures['usable'] = len(usable)
    for m in (1, 2):
        cuts = [(r, c) for r in results for c in r.cuts if c.cut == m]
        predicted = [(r, c) for r, c in cuts if c.predicted]
        later = {p: [c for r, c in predicted if r.panel == p] for p in range(2, panels + 1)}
        per_panel = [sum(c.inspected for c in later[p]) for p in later]
        # As the report: the drifted panel's rate over the pooled rate of panels 2-4.
        reference_cuts = [c for p in (2, 3, 4) for c in later.get(p, [])]
        reference = sum(c.inspected for c in reference_cuts) / max(len(reference_cuts), 1)
        drifted = later.get(DRIFTED_PANEL, [])
        drift = sum(c.inspected for c in drifted) / len(drifted) / reference if drifted and reference else None
        kept = [(r, c) for r, c in predicted if not c.inspected]
        error = noninspected_errors(procedure, cell, m)  # in the order of kept
        std_y = np.array([c.predicted_std_y_mm for _, c in kept])
        order = np.argsort(std_y, kind='stable')
        half = len(order) // 2
        halves = ([float(np.abs(error[order[:half]]).mean()), float(np.abs(error[order[half:]]).mean())]
                  if half else None)
        inspected_usable = sum(c.inspected for r in usable for c in r.cuts if c.cut == m)
        # Calibration as the campaign met it: mean squared z-score (1 if std_y is right) of the
        # predictions it trusted and of those it asked to check; and whether an input unlike the
        # training data (the drifted batch) raised std_f.
        z2 = {inspected: [((cell.truth[(r.panel, r.hole, m)].depth_mm - c.predicted_depth_mm)
                           / c.predicted_std_y_mm) ** 2 for r, c in predicted if c.inspected == inspected]
              for inspected in (False, True)}
        # The informative-std check's chance with errors N(0, std_y^2), by drawing them (seeded).
        simulated = np.abs(np.random.default_rng(seed).standard_normal((INFORMATIVE_DRAWS, std_y.size))) * std_y
        informative = (float(np.mean(simulated[:, order[half:]].mean(axis=1)
                                     > simulated[:, order[:half]].mean(axis=1))) if half else None)
        reference_std_f = [c.predicted_std_f_mm for c in reference_cuts]
        drifted_std_f = [c.predicted_std_f_mm for c in drifted]
        model = {
            'reduction': 1.0 - inspected_usable / max(len(usable), 1),
            'after_initial_per_panel': per_panel,
            'drifted_ratio': drift,
            'max_abs_error_noninspected_mm': float(np.abs(error).max()) if error.size else None,
            'mean_abs_error_by_std_half_mm': halves,
            'coverage_2std_y_noninspected': float(np.mean(np.abs(error) <= 2 * std_y)) if error.size else None,
            'mean_z2_noninspected': float(np.mean(z2[False])) if z2[False] else None,
            'mean_z2_inspected': float(np.mean(z2[True])) if z2[True] else None,
            'p_max_error_by_chance': chance_of_an_error_beyond(MAX_ERROR_MM[m], std_y),
            'p_informative_by_chance': informative,
            'std_f_drifted_over_reference': (float(np.mean(drifted_std_f) / np.mean(reference_std_f))
                                             if drifted_std_f and reference_std_f else None),
        }
        model['failed'] = failed_checks(model, m)
        figures[f'model{m}'] = model
    if draws:
        worst = random_draws(seed, draws, procedure, panels, scenario_path, gpr, procedure_overrides)
        for m in (1, 2):
            model = figures[f'model{m}']
            mine = model['max_abs_error_noninspected_mm']
            model['random_max_abs_error_noninspected_mm'] = worst[m]
            model['random_draws_beaten'] = sum(mine is not None and mine < w for w in worst[m])
    final = np.array([cell.truth[(r.panel, r.hole, max(c.cut for c in r.cuts))].depth_mm for r in results if r.cuts])
    paper = ProcedureConfig()
    figures['final_in_tolerance'] = float(np.mean(np.abs(final - paper.d2_mm) <= paper.delta_mm))
    return figures


def failed_checks(model: dict[str, Any], m: int) -> list[str]:
    checks = {
        'reduction': 0.35 <= model['reduction'] <= 0.70,
        'every_panel': bool(model['after_initial_per_panel']) and min(model['after_initial_per_panel']) > 0,
        'drifted_panel': (model['drifted_ratio'] or 0.0) >= 1.5,
        'max_error': (model['max_abs_error_noninspected_mm'] or 0.0) <= MAX_ERROR_MM[m],
        'informative_std': bool(model['mean_abs_error_by_std_half_mm'])
        and model['mean_abs_error_by_std_half_mm'][1] > model['mean_abs_error_by_std_half_mm'][0],
        'coverage': 0.90 <= (model['coverage_2std_y_noninspected'] or 0.0) <= 0.98,
    }
    return [name for name, ok in checks.items() if not ok]


def overrides(defaults: Any, pairs: list[str]) -> dict[str, Any]:
    """KEY=VALUE pairs as fields of the dataclass ``defaults``, each converted to its field's type."""
    values: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition('=')
        if not sep or not hasattr(defaults, key):
            raise SystemExit(f'{pair!r}: expected KEY=VALUE with KEY a field of {type(defaults).__name__}')
        kind = type(getattr(defaults, key))
        values[key] = text.lower() in ('1', 'true', 'yes') if kind is bool else kind(text)
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seeds', default='0,1,2,3,4')
    parser.add_argument('--panels', type=int, default=7)
    parser.add_argument('--jobs', type=int, default=2, help='campaigns at once (one core each)')
    parser.add_argument('--scenario', default=None, help='a scenario file merged over the default')
    parser.add_argument('--working-kernel', choices=('ard', 'se'), default=GprConfig().working_kernel)
    parser.add_argument('--gpr', action='append', default=[], metavar='KEY=VALUE',
                        help='a GprConfig field, e.g. noise_floor_mm=0.03 (repeatable)')
    parser.add_argument('--procedure', action='append', default=[], metavar='KEY=VALUE',
                        help='a ProcedureConfig field, e.g. decision_std=f (repeatable)')
    parser.add_argument('--random-draws', type=int, default=0, metavar='K',
                        help='also run K campaigns per seed with random inspections at the active budget')
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    gpr = {'working_kernel': args.working_kernel, **overrides(GprConfig(), args.gpr)}
    procedure = overrides(ProcedureConfig(), args.procedure)
    with concurrent.futures.ProcessPoolExecutor(max(1, args.jobs)) as pool:
        rows = list(pool.map(functools.partial(campaign, draws=args.random_draws), seeds, [args.panels] * len(seeds),
                             [args.scenario] * len(seeds), [gpr] * len(seeds), [procedure] * len(seeds)))
    print(f'{"seed":>4} {"model":>5} {"reduction":>9} {"after initial, panels 2-":<24} {"drift":>5} {"max|e|":>6} '
          f'{"|e| low/high std":>16} {"cov":>5} {"z2 non/insp":>11} {"sf drift":>8} {"P(max)":>6}  failed')
    for row in rows:
        for m in (1, 2):
            x = row[f'model{m}']
            drift = f'{x["drifted_ratio"]:.2f}' if x['drifted_ratio'] is not None else '-'
            halves = '/'.join(f'{v:.3f}' for v in x['mean_abs_error_by_std_half_mm'] or [])
            per_panel = ' '.join(map(str, x['after_initial_per_panel']))
            print(f'{row["seed"]:4d} {m:5d} {x["reduction"]:9.3f} {per_panel:<24} '
                  f'{drift:>5} {x["max_abs_error_noninspected_mm"] or 0:6.3f} {halves:>16} '
                  f'{x["coverage_2std_y_noninspected"] or 0:5.3f} '
                  f'{x["mean_z2_noninspected"] or 0:5.2f}/{x["mean_z2_inspected"] or 0:<5.2f} '
                  f'{x["std_f_drifted_over_reference"] or 0:8.2f} {x["p_max_error_by_chance"] or 0:6.2f}  '
                  f'{", ".join(x["failed"])}')
    failed = sum(len(row[f'model{m}']['failed']) for row in rows for m in (1, 2))
    print(f'failed checks: {failed} of {6 * 2 * len(rows)}')
    for m in (1, 2):
        failed_max = sum('max_error' in row[f'model{m}']['failed'] for row in rows)
        by_chance = sum(row[f'model{m}']['p_max_error_by_chance'] or 0.0 for row in rows)
        failed_informative = sum('informative_std' in row[f'model{m}']['failed'] for row in rows)
        informative = sum(1.0 - (row[f'model{m}']['p_informative_by_chance'] or 0.0) for row in rows)
        print(f'Model {m}: the max-error check failed {failed_max} of {len(rows)}, the informative-std check '
              f'{failed_informative}; with errors exactly as std_y says they would fail {by_chance:.1f} and '
              f'{informative:.1f} of {len(rows)} by chance')
    if args.random_draws:
        print('max |error| of the non-inspected, active against random inspections at the same budget:')
        for m in (1, 2):
            beaten = sum(row[f'model{m}']['random_draws_beaten'] for row in rows)
            per_seed = ', '.join(
                f'{row["seed"]}: {row[f"model{m}"]["max_abs_error_noninspected_mm"] or math.nan:.3f} / '
                f'{float(np.nanmedian(row[f"model{m}"]["random_max_abs_error_noninspected_mm"])):.3f}'
                for row in rows)
            print(f'  Model {m}: active beats {beaten} of {args.random_draws * len(rows)} draws; per seed, active / '
                  f'random median (mm): {per_seed}')
    print(json.dumps({'seeds': seeds, 'working_kernel': args.working_kernel, 'scenario': args.scenario,
                      'gpr': gpr, 'procedure': procedure,
                      'failed_checks': failed, 'checks': 12 * len(rows), 'per_seed': rows}))


if __name__ == '__main__':
    main()
