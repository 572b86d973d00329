"""The sweep: the replay under a grid of settings around the paper's operating point, in parallel,
and its table (redecide.csv and a terminal view).

The random policy is drawn ``RANDOM_DRAWS`` times at each theta's budget: the maximum of a couple
of hundred errors is a tail figure, and one draw of which holes to inspect says little about the
policy (on the committed bag one draw at theta 0.06 gave Model 1 0.133 mm, eight gave
0.133-0.216). The active policy is compared with their median, and the draws it beats are counted
(:func:`versus_random`)."""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import os
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from cell_campaign.redecide.recorded import RecordedCampaign, RedecideError, load_campaign
from cell_campaign.redecide.replay import PAPER_INITIAL, PAPER_THETA_MM, Setting, replay
from orchestrator.procedure import (
    MIN_FEATURE_SUBSET,
    MODEL_TARGETS,
    ProcedureConfig,
)

# The sweep: thetas for both models together, then initial sizes and feature subsets at the paper's theta.
SWEEP_THETAS_MM = (0.045, 0.05, 0.055, 0.06, 0.07, 0.08)  # around the models' noise (std_y never falls below it)
SWEEP_INITIAL_SIZES = (20, 80)
SWEEP_FEATURE_SUBSETS = (10, 40)
RANDOM_DRAWS = 5  # of the random policy at each theta, seeds 1..RANDOM_DRAWS


def sweep_settings(recorded: ProcedureConfig) -> list[Setting]:
    """The active settings of the sweep (the random ones follow from their budgets)."""
    settings = [Setting(theta1_mm=t, theta2_mm=t, initial_dataset_size=PAPER_INITIAL) for t in SWEEP_THETAS_MM]
    settings += [Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=n)
                 for n in SWEEP_INITIAL_SIZES]
    settings += [Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=PAPER_INITIAL,
                         min_feature_subset=k) for k in SWEEP_FEATURE_SUBSETS]
    # The other parametrisation of the models, side by side with the default at the paper's point.
    other = next(t for t in MODEL_TARGETS if t != recorded.model_target)
    settings.append(Setting(theta1_mm=PAPER_THETA_MM, theta2_mm=PAPER_THETA_MM, initial_dataset_size=PAPER_INITIAL,
                            model_target=other))
    return settings


def _replay_in_worker(bag: str, holes: int, setting: Setting) -> dict[str, Any]:
    campaign = _worker_campaign(bag, holes)
    outcome = replay(campaign, setting)
    return {'row': outcome.row(), 'budget': (outcome.later_inspections[1], outcome.later_inspections[2])}


_CAMPAIGNS: dict[tuple[str, int], RecordedCampaign] = {}


def _worker_campaign(bag: str, holes: int) -> RecordedCampaign:
    key = (bag, holes)
    if key not in _CAMPAIGNS:
        _CAMPAIGNS[key] = load_campaign(bag, holes=holes)
    return _CAMPAIGNS[key]


def sweep(bag: str | os.PathLike[str], *, holes: int = 0, jobs: int = 0, settings: Sequence[Setting] | None = None,
          progress: Callable[[str], None] | None = None,
          campaign: RecordedCampaign | None = None) -> list[dict[str, Any]]:
    """Every active setting, then ``RANDOM_DRAWS`` draws of the random policy at each theta's budget;
    rows of the table.

    Settings run in ``jobs`` processes (0: one per CPU) that each read the bag once; ``campaign``
    is the bag's first ``holes`` holes when the caller has read them already.
    """
    if jobs < 0:
        raise RedecideError(f'jobs must be >= 0 (0: one per CPU), got {jobs}')
    campaign = campaign or load_campaign(bag, holes=holes)
    active = list(settings) if settings is not None else sweep_settings(campaign.config)
    jobs = jobs or os.cpu_count() or 1
    say = progress or (lambda text: None)
    rows: list[dict[str, Any]] = []
    # The random policy beside each theta of the paper's initial size and feature subset.
    with_random = [s for s in active if s.min_feature_subset == MIN_FEATURE_SUBSET
                   and s.initial_dataset_size == PAPER_INITIAL and s.model_target is None]
    total = len(active) + RANDOM_DRAWS * len(with_random)
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs) as pool:
        def run(batch: list[Setting]) -> list[dict[str, Any]]:
            futures = {pool.submit(_replay_in_worker, str(bag), holes, s): s for s in batch}
            done: dict[Setting, dict[str, Any]] = {}
            for future in concurrent.futures.as_completed(futures):
                done[futures[future]] = future.result()
                rows_done = len(rows) + len(done)
                say(f'[{rows_done}/{total}] {futures[future].label(campaign.config)}')
            return [done[s] for s in batch]

        first = run(active)
        rows += [r['row'] for r in first]
        budgets = {s: r['budget'] for s, r in zip(active, first, strict=True)}
        rows += [r['row'] for r in run([dataclasses.replace(s, policy='random', budget=budgets[s], seed=draw)
                                        for s in with_random for draw in range(1, RANDOM_DRAWS + 1)])]
    return rows


def versus_random(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per theta with random draws beside it and per model: the active policy's maximum
    non-inspected |error|, the random draws' median, lowest and highest, and how many draws the
    active policy beats (a draw whose maximum is larger)."""
    def key(row: dict[str, Any]) -> tuple[Any, ...]:
        return (row['theta1_mm'], row['theta2_mm'], row['initial_dataset_size'], row['min_feature_subset'],
                row['model_target'])

    draws: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for row in rows:
        if row['policy'] == 'random':
            draws.setdefault(key(row), []).append(row)
    table = []
    for row in rows:
        if row['policy'] != 'active' or key(row) not in draws:
            continue
        entry: dict[str, Any] = {'theta1_mm': row['theta1_mm'], 'theta2_mm': row['theta2_mm'],
                                 'draws': len(draws[key(row)])}
        for n in (1, 2):
            column = f'max_abs_error_noninspected_mm_model{n}'
            mine = row[column]
            theirs = [r[column] for r in draws[key(row)] if r[column] is not None]
            entry[f'inspections_model{n}'] = row[f'inspections_model{n}']
            entry[f'active_mm_model{n}'] = mine
            entry[f'random_median_mm_model{n}'] = statistics.median(theirs) if theirs else None
            entry[f'random_min_mm_model{n}'] = min(theirs, default=None)
            entry[f'random_max_mm_model{n}'] = max(theirs, default=None)
            entry[f'active_beats_model{n}'] = sum(mine < t for t in theirs) if mine is not None else None
        table.append(entry)
    return sorted(table, key=lambda e: (e['theta1_mm'], e['theta2_mm']))


def versus_random_text(rows: Sequence[dict[str, Any]]) -> str:
    """The active policy's maximum non-inspected |error| beside the random draws', for a terminal."""
    lines = ['max |error| of the non-inspected (mm), active against random draws at the same budget:',
             f'{"theta":>11s} {"model":>5s} {"insp":>5s} {"active":>7s} {"random median (range)":>24s} {"beats":>6s}']
    for entry in versus_random(rows):
        theta = f'{entry["theta1_mm"]:g}/{entry["theta2_mm"]:g}'
        for n in (1, 2):
            median, low, high = (_fmt(entry[f'random_{what}_mm_model{n}'], '.3f') for what in ('median', 'min', 'max'))
            spread = f'{median} ({low}-{high})' if entry[f'random_median_mm_model{n}'] is not None else '-'
            beaten = entry[f'active_beats_model{n}']
            beats = f'{beaten}/{entry["draws"]}' if beaten is not None else '-'  # (every cut inspected)
            lines.append(f'{theta:>11s} {n:5d} {entry[f"inspections_model{n}"]:5d} '
                         f'{_fmt(entry[f"active_mm_model{n}"], "7.3f")} {spread:>24s} {beats:>6s}')
    return '\n'.join(lines)


def write_table(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    columns = list(rows[0]) if rows else []
    with path.open('w', newline='') as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: '' if v is None else v for k, v in row.items()})


def _fmt(value: Any, spec: str) -> str:
    return '-' if value is None or value == '' else format(value, spec)


def table_text(rows: Sequence[dict[str, Any]]) -> str:
    """The sweep's table for a terminal."""
    lines = [f'{"setting":44s} {"insp M1":>7s} {"insp M2":>7s} {"max|e| M1":>9s} {"max|e| M2":>9s} '
             f'{"cov2 M1":>7s} {"cov2 M2":>7s} {"final ok":>8s}']
    for r in rows:
        lines.append(
            f'{r["label"]:44s} {r["inspections_model1"]:7d} {r["inspections_model2"]:7d} '
            f'{_fmt(r["max_abs_error_noninspected_mm_model1"], "9.3f")} '
            f'{_fmt(r["max_abs_error_noninspected_mm_model2"], "9.3f")} '
            f'{_fmt(r["coverage2_pct_model1"], "6.1f")}% {_fmt(r["coverage2_pct_model2"], "6.1f")}% '
            f'{_fmt(r["final_in_tol_pct"], "7.1f")}%')
    return '\n'.join(lines)
