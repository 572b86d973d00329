"""The sweep's trade-off figure (redecide_tradeoff.png): the only module of redecide that imports
matplotlib."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cell_campaign.redecide.replay import PAPER_INITIAL, PAPER_THETA_MM
from orchestrator.procedure import MIN_FEATURE_SUBSET


def write_plots(directory: Path, rows: Sequence[dict[str, Any]]) -> list[Path]:
    """inspections vs theta; max non-inspected error vs inspections (active and random); coverage."""
    import matplotlib  # noqa: PLC0415
    matplotlib.use('Agg')
    from matplotlib.figure import Figure  # noqa: PLC0415

    def theta_rows(policy: str) -> list[dict[str, Any]]:
        chosen = [r for r in rows if r['policy'] == policy and r['min_feature_subset'] == MIN_FEATURE_SUBSET
                  and r['initial_dataset_size'] == PAPER_INITIAL and r['theta1_mm'] == r['theta2_mm']
                  and not r.get('model_target')]
        return sorted(chosen, key=lambda r: r['theta1_mm'])

    def number(value: Any) -> float:
        return math.nan if value is None or value == '' else float(value)

    paths = []
    active, random_rows = theta_rows('active'), theta_rows('random')
    figure = Figure(figsize=(11, 3.6), layout='constrained')
    axes = figure.subplots(1, 3)
    for n, style in ((1, 'o-'), (2, 's-')):
        thetas = [r['theta1_mm'] for r in active]
        axes[0].plot(thetas, [r[f'inspections_model{n}'] for r in active], style, label=f'Model {n}')
        by_budget = sorted(active, key=lambda r: r[f'inspections_model{n}'])
        axes[1].plot([r[f'inspections_model{n}'] for r in by_budget],
                     [number(r[f'max_abs_error_noninspected_mm_model{n}']) for r in by_budget], style,
                     label=f'Model {n} active')
        # The random draws at each budget: their median, and a bar from the lowest to the highest.
        draws: dict[int, list[float]] = {}
        for r in random_rows:
            value = number(r[f'max_abs_error_noninspected_mm_model{n}'])
            if math.isfinite(value):  # (none where the draw inspected every cut)
                draws.setdefault(int(r[f'inspections_model{n}']), []).append(value)
        budgets = sorted(draws)
        medians = [float(np.median(draws[b])) for b in budgets]
        axes[1].errorbar(budgets, medians, fmt='x--', capsize=3,
                         yerr=[[m - min(draws[b]) for b, m in zip(budgets, medians, strict=True)],
                               [max(draws[b]) - m for b, m in zip(budgets, medians, strict=True)]],
                         label=f'Model {n} random (median, range of draws)')
        axes[2].plot(thetas, [number(r[f'coverage2_pct_model{n}']) for r in active], style, label=f'Model {n}')
    for ax in axes[[0, 2]]:
        ax.axvline(PAPER_THETA_MM, color='grey', ls=':', label='paper theta')
    axes[0].set(xlabel='theta (mm)', ylabel='inspections', title='inspections vs theta')
    for ax in axes[[0, 2]]:
        ax.set_xscale('log')
        ax.set_xticks([r['theta1_mm'] for r in active], [f'{r["theta1_mm"]:g}' for r in active], fontsize=7)
        ax.minorticks_off()
    axes[1].axhline(0.2, color='red', ls=':', label='delta')
    axes[1].set(xlabel='inspections', ylabel='max |error| non-inspected (mm)',
                title='risk vs inspections (same budget)')
    axes[2].axhline(95.4, color='grey', ls='--', label='calibrated')
    axes[2].set(xlabel='theta (mm)', ylabel='% within +-2 std_y', title='coverage of +-2 std_y')
    for ax in axes:
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    path = directory / 'redecide_tradeoff.png'
    figure.savefig(path, dpi=110)
    paths.append(path)
    return paths
