"""The paper's Figs 6-11 for a campaign, as PNG files: the only module of the report that imports
matplotlib (its Agg canvas, no display)."""

from __future__ import annotations

import os
import pathlib
from typing import TYPE_CHECKING, Any

import numpy as np

from cell_campaign.report.holes_csv import CUTS, MODELS
from cell_campaign.report.summary import _Campaign, _Cut, _heatmap, _source_label

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FIGURES = (
    ('fig6_depths.png', 'Depths after cut 1 and after the final cut',
     'Fig. 6: countersink depths after the first (blue) and second (red) cuts; D1, D2 dashed, '
     'panels dotted. First cuts scattered over D1 (perturbation, calibration error), final depths '
     'all within +-0.2 mm of D2 = 2.74 mm.'),
    ('fig7_std.png', 'Predicted std of the latent function and the threshold',
     'Fig. 7: predicted standard deviations (blue bars) of a) Model 1, b) Model 2 against the '
     'threshold theta = 0.06 mm (red line); most below it.'),
    ('fig8_inspections.png', 'Inspections requested per hole',
     'Fig. 8: indices of the holes inspected as requested by a) Model 1, b) Model 2; final '
     'datasets 154 and 134 cuts, more inspections at the start of Panels 5-7.'),
    ('fig9_heatmap.png', 'Inspections per position on the panel',
     'Fig. 9: number of inspections per hole position across the 7 panels, b) Model 1, '
     'c) Model 2; 1 to 6 per position, top half 165 vs bottom half 123.'),
    ('fig10_error_vs_std.png', 'Prediction error against predicted std',
     'Fig. 10: prediction error against predicted std, a) Model 1, b) Model 2; every error '
     'beyond +-0.2 mm had a std above theta (red dashed).'),
    ('fig11_error_hist.png', 'Prediction errors, inspected and not',
     'Fig. 11: histograms of prediction errors, inspected (blue) and non-inspected (orange); '
     'non-inspected within [-0.2, 0.2] mm (Model 1) and [-0.15, 0.15] mm (Model 2).'),
)
FIGURE_FILES = tuple(name for name, _, _ in FIGURES)

_DPI = 100
_INSPECTED_COLOUR, _NONINSPECTED_COLOUR, _INITIAL_COLOUR = 'tab:blue', 'tab:orange', '0.6'


def _new_figure(rows: int, columns: int, size: tuple[float, float]) -> tuple[Figure, np.ndarray]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415 - matplotlib only for figures
    from matplotlib.figure import Figure  # noqa: PLC0415

    figure = Figure(figsize=size, dpi=_DPI, layout='constrained')
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, columns, squeeze=False)
    return figure, axes.ravel()


def _save(figure: Figure, path: pathlib.Path) -> None:
    temporary = path.with_name(path.name + '.tmp')
    figure.savefig(temporary, dpi=_DPI, format='png')
    os.replace(temporary, path)


def _no_data(axes: Axes, text: str) -> None:
    axes.text(0.5, 0.5, text, transform=axes.transAxes, ha='center', va='center', color='0.4')


def _legend(axes: Axes, **options: Any) -> None:
    if axes.get_legend_handles_labels()[0]:
        axes.legend(fontsize='small', **options)


def _panel_lines(axes: Axes, campaign: _Campaign, style: str = ':') -> None:
    for x in campaign.panel_boundaries():
        axes.axvline(x, color='0.5', linestyle=style, linewidth=0.8)
    axes.set_xlim(0.5, max(campaign.size, 1) + 0.5)


def _fig6_depths(campaign: _Campaign, path: pathlib.Path) -> None:
    p = campaign.parameters
    figure, (axes,) = _new_figure(1, 1, (11, 4.5))
    axes.axhspan(p.d2_mm - p.delta_mm, p.d2_mm + p.delta_mm, color='tab:red', alpha=0.1,
                 label=f'D2 ± delta ({p.delta_mm:g} mm)')
    axes.axhline(p.d1_mm, color='tab:blue', linestyle='--', linewidth=1, label=f'D1 = {p.d1_mm:g} mm')
    axes.axhline(p.d2_mm, color='tab:red', linestyle='--', linewidth=1, label=f'D2 = {p.d2_mm:g} mm')
    _panel_lines(axes, campaign)
    kept, x = ~campaign.excluded, campaign.index
    series = (
        (campaign.cuts[1].depth_mm, kept, dict(color='tab:blue', marker='o', s=10), 'after cut 1'),
        (campaign.cuts[2].depth_mm, kept & ~campaign.third_cut, dict(color='tab:red', marker='o', s=10),
         'after cut 2 (final)'),
        (campaign.cuts[2].depth_mm, kept & campaign.third_cut, dict(color='tab:red', marker='o', s=10, alpha=0.35),
         'after cut 2, before a third cut'),
        (campaign.cuts[3].depth_mm, kept & campaign.third_cut, dict(color='tab:green', marker='^', s=22),
         'after cut 3 (final)'),
        (campaign.cuts[2].depth_mm, campaign.excluded, dict(color='0.3', marker='x', s=18), 'fault / aborted'),
    )
    plotted = False
    for depth, mask, style, label in series:
        shown = mask & np.isfinite(depth)
        if shown.any():
            axes.scatter(x[shown], depth[shown], label=f'{label} ({int(shown.sum())})', **style)
            plotted = True
    if not plotted:
        _no_data(axes, 'no depths (no truth, evaluation or inspection)')
    source, _ = _source_label(np.concatenate([campaign.cuts[n].depth_source for n in CUTS]))
    axes.set(xlabel='hole index', ylabel='countersink depth, mm',
             title=f'Fig. 6: depths per hole ({source or "none"}); dotted lines: panels')
    _legend(axes, loc='center left', bbox_to_anchor=(1.0, 0.5))
    _save(figure, path)


def _initial_span(cut: _Cut) -> float | None:
    """Last hole index (1-based) of the leading run of cuts inspected without a prediction."""
    if not cut.initial.size or not cut.initial[0]:
        return None
    ends = np.flatnonzero(~cut.initial)
    return float(ends[0]) if ends.size else float(cut.initial.size)


def _decision_std(campaign: _Campaign, cut: _Cut) -> tuple[np.ndarray, str]:
    """The predicted std the procedure compared with theta, and its name."""
    if campaign.parameters.decision_std == 'f':
        return cut.std_f_mm, 'std_f'
    return cut.std_y_mm, 'std_y'


def _fig7_std(campaign: _Campaign, path: pathlib.Path) -> None:
    figure, axes_list = _new_figure(2, 1, (11, 6))
    for axes, model in zip(axes_list, MODELS, strict=True):
        cut, theta = campaign.cuts[model], campaign.parameters.theta_mm(model)
        std, name = _decision_std(campaign, cut)
        shown = cut.predicted & np.isfinite(std)
        last_initial = _initial_span(cut)
        if last_initial is not None:
            axes.axvspan(0.5, last_initial + 0.5, color=_INITIAL_COLOUR, alpha=0.2,
                         label='initial phase (no prediction)')
        if shown.any():
            axes.vlines(campaign.index[shown], 0, std[shown], color='tab:blue', linewidth=1.2,
                        label=f'predicted {name} ({int(shown.sum())})')
        else:
            _no_data(axes, 'no predictions')
        axes.axhline(theta, color='red', linewidth=1.2, label=f'theta{model} = {theta:g} mm')
        _panel_lines(axes, campaign, '--')
        axes.set(ylabel=f'{name}, mm', title=f'Fig. 7{"ab"[model - 1]}: Model {model}')
        axes.set_ylim(bottom=0)
        _legend(axes, loc='upper right')
    axes_list[-1].set_xlabel('hole index')
    _save(figure, path)


def _fig8_inspections(campaign: _Campaign, path: pathlib.Path) -> None:
    figure, axes_list = _new_figure(2, 1, (11, 4.5))
    for axes, model in zip(axes_list, MODELS, strict=True):
        cut = campaign.cuts[model]
        requested = cut.inspected & cut.predicted
        _, name = _decision_std(campaign, cut)
        for mask, colour, label in ((cut.initial, _INITIAL_COLOUR, 'initial phase / no prediction'),
                                    (requested, 'tab:blue', f'requested: {name} > theta')):
            if mask.any():
                axes.vlines(campaign.index[mask], 0, 1, color=colour, linewidth=1.0,
                            label=f'{label} ({int(mask.sum())})')
        if not cut.inspected.any():
            _no_data(axes, 'no inspections')
        _panel_lines(axes, campaign, '--')
        axes.set_ylim(0, 1.05)
        axes.set_yticks([])
        axes.set_title(f'Fig. 8{"ab"[model - 1]}: inspections for Model {model}: {int(cut.inspected.sum())} '
                       f'of {campaign.size} holes')
        _legend(axes, loc='center left', bbox_to_anchor=(1.0, 0.5))
    axes_list[-1].set_xlabel('hole index')
    _save(figure, path)


def _fig9_heatmap(campaign: _Campaign, path: pathlib.Path) -> None:
    rows, columns = campaign.parameters.rows, campaign.parameters.columns
    figure, axes_list = _new_figure(1, 3, (15, 0.45 * rows + 1.4))
    numbers = np.arange(1, rows * columns + 1).reshape(rows, columns)
    layout = axes_list[0]
    layout.imshow(np.zeros_like(numbers), cmap='Greys', vmin=0, vmax=1)
    for (r, c), number in np.ndenumerate(numbers):
        layout.text(c, r, str(number), ha='center', va='center', fontsize=8)
    layout.set_title('a) panel layout: hole numbers, row by row')
    grids = [_heatmap(campaign, campaign.cuts[m].inspected)[0] for m in MODELS]
    top = max(1, *(int(g.max()) for g in grids))
    for axes, model, grid in zip(axes_list[1:], MODELS, grids, strict=True):
        image = axes.imshow(grid, cmap='viridis', vmin=0, vmax=top)
        for (r, c), count in np.ndenumerate(grid):
            axes.text(c, r, str(count), ha='center', va='center', fontsize=8,
                      color='white' if count < 0.6 * top else 'black')
        axes.set_title(f'{"bc"[model - 1]}) Model {model}: {int(grid.sum())} inspections')
        figure.colorbar(image, ax=axes, shrink=0.8, label='inspections')
    for axes in axes_list:
        axes.set_xticks(range(columns), [str(c + 1) for c in range(columns)], fontsize=7)
        axes.set_yticks(range(rows), [str(r + 1) for r in range(rows)], fontsize=7)
    figure.suptitle(f'Fig. 9: inspections per position across {len(set(campaign.panel.tolist()) - {-1})} panel(s) '
                    '(all requested inspections, initial phase included)')
    _save(figure, path)


def _fig10_error_vs_std(campaign: _Campaign, path: pathlib.Path) -> None:
    delta = campaign.parameters.delta_mm
    figure, axes_list = _new_figure(1, 2, (11, 4.5))
    for axes, model in zip(axes_list, MODELS, strict=True):
        cut, theta = campaign.cuts[model], campaign.parameters.theta_mm(model)
        error = np.where(campaign.excluded, np.nan, cut.error_mm)
        std, name = _decision_std(campaign, cut)
        judged = np.isfinite(error) & np.isfinite(std)
        for mask, colour, label in ((judged & cut.inspected, _INSPECTED_COLOUR, 'inspected'),
                                    (judged & ~cut.inspected, _NONINSPECTED_COLOUR, 'not inspected')):
            if mask.any():
                axes.scatter(std[mask], error[mask], s=12, color=colour, label=f'{label} ({int(mask.sum())})')
        if not judged.any():
            _no_data(axes, 'no predictions with a reference depth')
        axes.axvline(theta, color='red', linestyle='--', linewidth=1.2, label=f'theta = {theta:g} mm')
        for sign in (-1, 1):
            axes.axhline(sign * delta, color='0.3', linestyle=':', linewidth=1)
        axes.axhline(0, color='0.7', linewidth=0.6)
        axes.set(xlabel=f'predicted {name}, mm', ylabel='prediction error (reference - predicted), mm',
                 title=f'Fig. 10{"ab"[model - 1]}: Model {model} (dotted: ±{delta:g} mm)')
        _legend(axes, loc='upper right')
    _save(figure, path)


def _fig11_error_hist(campaign: _Campaign, path: pathlib.Path) -> None:
    delta = campaign.parameters.delta_mm
    figure, axes_list = _new_figure(1, 2, (11, 4.2))
    for axes, model in zip(axes_list, MODELS, strict=True):
        cut = campaign.cuts[model]
        error = np.where(campaign.excluded, np.nan, cut.error_mm)
        judged = np.isfinite(error)
        if judged.any():
            low, high = min(float(error[judged].min()), -delta), max(float(error[judged].max()), delta)
            bins = np.linspace(low, high, 31)
            for mask, colour, label in ((judged & cut.inspected, _INSPECTED_COLOUR, 'inspected'),
                                        (judged & ~cut.inspected, _NONINSPECTED_COLOUR, 'not inspected')):
                if mask.any():
                    axes.hist(error[mask], bins=bins, color=colour, alpha=0.65, label=f'{label} ({int(mask.sum())})')
            _legend(axes, loc='upper right')
        else:
            _no_data(axes, 'no predictions with a reference depth')
        for sign in (-1, 1):
            axes.axvline(sign * delta, color='0.3', linestyle=':', linewidth=1)
        axes.set(xlabel='prediction error (reference - predicted), mm', ylabel='cuts',
                 title=f'Fig. 11{"ab"[model - 1]}: Model {model} (dotted: ±{delta:g} mm)')
    _save(figure, path)


FIGURE_WRITERS = (_fig6_depths, _fig7_std, _fig8_inspections, _fig9_heatmap, _fig10_error_vs_std, _fig11_error_hist)
