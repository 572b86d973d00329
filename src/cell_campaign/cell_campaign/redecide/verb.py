"""The ``cell redecide BAG`` verb: one replay beside the recorded run, or the sweep."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from cell_campaign.redecide.plots import write_plots
from cell_campaign.redecide.recorded import RedecideError, load_campaign
from cell_campaign.redecide.replay import POLICIES, Outcome, Setting, check_feature_subset, replay, replay_check
from cell_campaign.redecide.sweep import _fmt, sweep, table_text, versus_random_text, write_table
from cell_common.errors import CellError
from orchestrator.procedure import (
    MIN_FEATURE_SUBSET,
    MODEL_TARGETS,
)


def _compare_text(outcome: Outcome, recorded: dict[str, Any]) -> str:
    new = outcome.row()
    lines = [f'{"":40s} {"recorded run":>16s} {"redecided":>16s}']
    for key, label, spec in (
            ('inspections_model1', 'inspections, Model 1', 'd'), ('inspections_model2', 'inspections, Model 2', 'd'),
            ('max_abs_error_noninspected_mm_model1', 'max |error| non-inspected, M1 (mm)', '.3f'),
            ('max_abs_error_noninspected_mm_model2', 'max |error| non-inspected, M2 (mm)', '.3f'),
            ('coverage2_pct_model1', 'coverage of +-2 std_y, M1 (%)', '.1f'),
            ('coverage2_pct_model2', 'coverage of +-2 std_y, M2 (%)', '.1f'),
            ('final_in_tol_pct', 'final depths within +-delta (%)', '.1f'),
            ('third_cuts', 'third cuts', 'd'), ('manual_inspections', 'manual inspections', 'd')):
        lines.append(f'{label:40s} {_fmt(recorded.get(key), spec):>16s} {_fmt(new.get(key), spec):>16s}')
    return '\n'.join(lines)


def _count(text: str) -> int:
    """``--holes`` and ``--jobs``: a whole number >= 0 (0 is all holes, or one process per CPU)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected a whole number, got {text!r}') from None
    if value < 0:
        raise argparse.ArgumentTypeError(f'expected a whole number >= 0, got {text!r}')
    return value


# The options of one setting, which --sweep does not take.
SETTING_OPTIONS = ('theta', 'theta1', 'theta2', 'initial_dataset_size', 'min_feature_subset', 'model_target',
                   'policy', 'seed')


def _check_options(args: argparse.Namespace) -> None:
    """RedecideError naming the first option that makes no sense, before the bag is read (a replay
    at the recorded parameters comes first, and takes a while)."""
    for option, value in (('--theta', args.theta), ('--theta1', args.theta1), ('--theta2', args.theta2)):
        if value is not None and not 0 <= value < math.inf:
            raise RedecideError(f'{option} must be finite and >= 0, got {value:g}')
    if args.initial_dataset_size is not None:
        from gpr_service.model import GprConfig  # noqa: PLC0415 (torch: only when the option is given)
        fewest = GprConfig().min_fit_samples  # the GP's first fit refuses fewer rows (a fault mid-replay)
        if args.initial_dataset_size < fewest:
            raise RedecideError(f'--initial-dataset-size must be >= {fewest} (the GP models\' min_fit_samples), '
                                f'got {args.initial_dataset_size}')
    if args.min_feature_subset < 1:
        raise RedecideError(f'--min-feature-subset must be >= 1, got {args.min_feature_subset}')
    if args.seed < 0:
        raise RedecideError(f'--seed must be >= 0, got {args.seed}')
    if args.output is not None and not args.sweep:
        raise RedecideError('-o/--output is the folder of the sweep\'s table and plots: give it with --sweep')
    if args.jobs and not args.sweep:
        raise RedecideError('--jobs is the sweep\'s processes: give it with --sweep')
    if args.sweep:  # it replays settings of its own: one given here would be ignored without a word
        parser = _parser()
        given = [f'--{name.replace("_", "-")}' for name in SETTING_OPTIONS
                 if getattr(args, name) != parser.get_default(name)]
        if given:
            raise RedecideError(f'--sweep replays settings of its own (README: "Studies offline"); '
                                f'{", ".join(given)} would be ignored: give them without --sweep')


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='cell redecide', description='Run the two-step active-learning procedure offline on a campaign bag '
        'whose every cut was measured, with other parameters, and report what they would have done.')
    parser.add_argument('bag', help='a campaign bag whose every cut was measured (cell run --protocol paper or '
                        'closed-loop)')
    parser.add_argument('--theta', type=float, help='theta of both models, mm')
    parser.add_argument('--theta1', type=float, help='theta of Model 1, mm (default: as recorded)')
    parser.add_argument('--theta2', type=float, help='theta of Model 2, mm (default: as recorded)')
    parser.add_argument('--initial-dataset-size', type=int, help='cuts per model before predicting (default: as '
                        'recorded)')
    parser.add_argument('--min-feature-subset', type=int, default=MIN_FEATURE_SUBSET,
                        help='the GPR\'s minimum feature subset (default %(default)s, the cell\'s)')
    parser.add_argument('--model-target', choices=MODEL_TARGETS,
                        help='what the models learn: offset (Y - T, the default) or depth (default: as recorded)')
    parser.add_argument('--policy', choices=POLICIES, default='active',
                        help='active (inspect when the predictive std > theta, the paper\'s) or random: the same '
                        'budget at random holes')
    parser.add_argument('--seed', type=int, default=1, help='seed of the random policy (default 1)')
    parser.add_argument('--holes', type=_count, default=0, help='only the first N holes (default 0: all)')
    parser.add_argument('--sweep', action='store_true',
                        help='the sweep: thetas, initial sizes, feature subsets and the random policy beside; writes '
                        'redecide.csv and redecide_tradeoff.png')
    parser.add_argument('--jobs', type=_count, default=0, help='processes of the sweep (default 0: one per CPU)')
    parser.add_argument('-o', '--output', type=Path, help='with --sweep: folder of its table and plots (default: '
                        'redecide/ beside the bag)')
    return parser


def redecide_main(argv: Sequence[str] | None = None) -> int:
    """``cell redecide BAG [options]``; exit codes 0 done, 2 a bad bag or option."""
    args = _parser().parse_args(argv)
    began = time.monotonic()
    try:
        _check_options(args)
        if args.sweep:
            # The bag first: a bad one leaves no output folder behind.
            campaign = load_campaign(args.bag, holes=args.holes)
            output = args.output or Path(args.bag).resolve().parent / 'redecide'
            try:
                output.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise RedecideError(f'{output}: cannot create: {error}') from error
            rows = sweep(args.bag, holes=args.holes, jobs=args.jobs, campaign=campaign,
                         progress=lambda text: print(f'[cell redecide] {text}', flush=True))
            write_table(output / 'redecide.csv', rows)
            plots = write_plots(output, rows)
            print(table_text(rows))
            print(versus_random_text(rows))
            print(f'[cell redecide] {len(rows)} settings in {time.monotonic() - began:.0f} s: '
                  f'{output / "redecide.csv"}, {", ".join(str(p) for p in plots)}', flush=True)
            return 0
        campaign = load_campaign(args.bag, holes=args.holes)
        check_feature_subset(campaign, args.min_feature_subset)  # before the replay at the recorded parameters
        theta1 = args.theta1 if args.theta1 is not None else args.theta
        theta2 = args.theta2 if args.theta2 is not None else args.theta
        setting = Setting(theta1_mm=theta1, theta2_mm=theta2, initial_dataset_size=args.initial_dataset_size,
                          min_feature_subset=args.min_feature_subset, model_target=args.model_target)
        setting.config(campaign.config)  # the merged parameters, checked before the first replay
        recorded_outcome = replay(campaign, Setting())
        active = recorded_outcome if setting == Setting() else replay(campaign, setting)
        outcome = active
        if args.policy == 'random':
            outcome = replay(campaign, dataclasses.replace(
                setting, policy='random', seed=args.seed,
                budget=(active.later_inspections[1], active.later_inspections[2])))
        differences = replay_check(campaign, recorded_outcome)
        judged = 'the truth' if campaign.has_truth else 'the evaluation measurements'
        print(f'{len(campaign.holes)} holes of {campaign.campaign_id}; recorded parameters: theta '
              f'{campaign.config.theta1_mm:g}/{campaign.config.theta2_mm:g} mm, initial dataset '
              f'{campaign.config.initial_dataset_size}; judged on {judged}')
        same = ('the same decisions as the run' if not differences else
                f'{len(differences)} decisions differ, e.g. ' + '; '.join(differences[:3]))
        print(f'replay at the recorded parameters: {same}')
        print(f'redecided: {outcome.label}')
        print(_compare_text(outcome, recorded_outcome.row()))
        print(json.dumps(outcome.row()))
        return 0
    except (RedecideError, CellError) as error:
        print(f'cell: error: {error}', file=sys.stderr, flush=True)
        return 2
