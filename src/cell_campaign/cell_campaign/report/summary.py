"""The campaign's figures of merit beside the paper's: ``summary.json`` and the terminal table.

What they use (Leco et al. 2022, sections 4.3 and 5) is in the package's docstring.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from cell_campaign.report.holes_csv import CUTS, EXCLUDED_VERDICTS, MODELS, ReportParameters, normalize_rows
from orchestrator.procedure import Verdict

# The paper's non-inspected prediction errors: most within +-0.2 mm (Model 1), +-0.15 mm (Model 2).
PAPER_ERROR_LIMIT_MM = {1: 0.2, 2: 0.15}
PAPER = {
    'paper_holes': 304,  # of 308 machined: 4 left out for bad signal quality
    'paper_holes_machined': 308,
    'paper_panels': 7,
    'paper_final_dataset_model1': 154,
    'paper_final_dataset_model2': 134,
    'paper_reduction_pct_model1': 49.3,
    'paper_reduction_pct_model2': 55.9,
    'paper_error_range_noninspected_mm_model1': [-PAPER_ERROR_LIMIT_MM[1], PAPER_ERROR_LIMIT_MM[1]],
    'paper_error_range_noninspected_mm_model2': [-PAPER_ERROR_LIMIT_MM[2], PAPER_ERROR_LIMIT_MM[2]],
    'paper_final_in_tol_pct': 100.0,  # section 4.3: every final depth within +-0.2 mm of D2 (Fig. 6)
    'paper_inspections_top_half': 165,
    'paper_inspections_bottom_half': 123,
    'paper_heatmap_range': [1, 6],
}

# (file, title, the paper's figure it stands beside)
_TOLERANCE_EPS_MM = 1e-9  # a depth exactly delta from D2 is within tolerance despite rounding


def _floats(rows: Sequence[Mapping[str, Any]], column: str) -> np.ndarray:
    return np.array([row[column] for row in rows], dtype=float).reshape(len(rows))


def _flags(rows: Sequence[Mapping[str, Any]], column: str) -> np.ndarray:
    return np.array([row[column] is True for row in rows], dtype=bool).reshape(len(rows))


def _first_of(*candidates: tuple[np.ndarray, str]) -> tuple[np.ndarray, np.ndarray]:
    """Element-wise the first finite value of the candidates, and the name of its source ('' if none)."""
    size = len(candidates[0][0])
    value, source = np.full(size, np.nan), np.full(size, '', dtype=object)
    for candidate, name in candidates:
        take = np.isnan(value) & np.isfinite(candidate)
        value[take], source[take] = candidate[take], name
    return value, source


@dataclasses.dataclass(frozen=True)
class _Cut:
    """Cut ``n`` of every hole, as arrays over the holes in campaign order."""

    predicted: np.ndarray
    inspected: np.ndarray
    added: np.ndarray
    pred_mm: np.ndarray
    std_f_mm: np.ndarray
    std_y_mm: np.ndarray
    depth_mm: np.ndarray  # truth, else evaluation, else the requested inspection
    depth_source: np.ndarray
    reference_mm: np.ndarray  # truth, else evaluation
    reference_source: np.ndarray

    @property
    def initial(self) -> np.ndarray:
        """Inspected without a prediction: the initial phase (or a model that could not predict)."""
        return self.inspected & ~self.predicted

    @property
    def error_mm(self) -> np.ndarray:
        """Prediction error, reference - prediction, mm (NaN without a prediction or a reference)."""
        error = self.reference_mm - self.pred_mm
        return np.where(self.predicted, error, np.nan)


def _cut(rows: Sequence[Mapping[str, Any]], n: int) -> _Cut:
    truth, evaluation = _floats(rows, f'true_depth{n}_mm'), _floats(rows, f'evaluation{n}_mm')
    measured = _floats(rows, f'measured{n}_mm')
    valid = np.array([row[f'inspection_valid{n}'] is not False for row in rows], dtype=bool).reshape(len(rows))
    measured = np.where(valid & _flags(rows, f'inspected{n}'), measured, np.nan)
    depth, depth_source = _first_of((truth, 'truth'), (evaluation, 'evaluation'), (measured, 'measured'))
    reference, reference_source = _first_of((truth, 'truth'), (evaluation, 'evaluation'))
    predicted = _flags(rows, f'predicted{n}') & np.isfinite(_floats(rows, f'pred{n}_mm'))
    return _Cut(
        predicted=predicted, inspected=_flags(rows, f'inspected{n}'), added=_flags(rows, f'added{n}'),
        pred_mm=_floats(rows, f'pred{n}_mm'), std_f_mm=_floats(rows, f'std_f{n}_mm'),
        std_y_mm=_floats(rows, f'std_y{n}_mm'), depth_mm=depth, depth_source=depth_source,
        reference_mm=reference, reference_source=reference_source)


@dataclasses.dataclass(frozen=True)
class _Campaign:
    rows: list[dict[str, Any]]
    parameters: ReportParameters
    cuts: dict[int, _Cut]
    index: np.ndarray  # hole index in campaign order, 1-based
    panel: np.ndarray  # panel number, -1 when missing
    hole: np.ndarray  # hole number in its panel, 1-based, -1 when missing
    excluded: np.ndarray  # verdict fault or aborted
    usable: np.ndarray  # not excluded, and both cuts' signals valid (the paper's 304 of 308)
    third_cut: np.ndarray
    final_mm: np.ndarray  # cut 3's depth after a third cut, else cut 2's (truth, else evaluation)
    final_source: np.ndarray

    @property
    def size(self) -> int:
        return len(self.rows)

    def panel_boundaries(self) -> list[float]:
        """Hole-index positions (half-way) where the panel changes; a hole without a panel changes nothing."""
        known = np.flatnonzero(self.panel >= 0)
        change = np.flatnonzero(self.panel[known][1:] != self.panel[known][:-1])
        return [float(self.index[known[i]] + self.index[known[i + 1]]) / 2 for i in change]


def _campaign(rows: Iterable[Mapping[str, Any]], parameters: ReportParameters) -> _Campaign:
    typed = normalize_rows(rows)
    cuts = {n: _cut(typed, n) for n in CUTS}
    third_cut = _flags(typed, 'third_cut')
    final_mm = np.where(third_cut, cuts[3].reference_mm, cuts[2].reference_mm)
    final_source = np.where(third_cut, cuts[3].reference_source, cuts[2].reference_source)

    def number(column: str) -> np.ndarray:
        return np.array([-1 if row[column] is None else row[column] for row in typed], dtype=int).reshape(len(typed))

    excluded = np.array([row['verdict'] in EXCLUDED_VERDICTS for row in typed], dtype=bool).reshape(len(typed))
    # A row that does not say counts as usable; one whose signals were judged bad does not.
    signals_valid = np.array([row['features_valid1'] is not False and row['features_valid2'] is not False
                              for row in typed], dtype=bool).reshape(len(typed))
    return _Campaign(
        rows=typed, parameters=parameters, cuts=cuts, index=np.arange(1, len(typed) + 1),
        panel=number('panel'), hole=number('hole'), excluded=excluded, usable=~excluded & signals_valid,
        third_cut=third_cut, final_mm=final_mm, final_source=final_source)


# --- summary -----------------------------------------------------------------------------------

def _number(value: Any, digits: int = 6) -> float | int | None:
    """A JSON-safe number: NaN and infinities become None, numpy scalars Python ones."""
    if value is None:
        return None
    if isinstance(value, bool | np.bool_):
        return int(value)
    if isinstance(value, int | np.integer):
        return int(value)
    value = float(value)
    return round(value, digits) if math.isfinite(value) else None


def _range(values: np.ndarray) -> list[float | int | None] | None:
    values = values[np.isfinite(values)]
    return [_number(values.min()), _number(values.max())] if values.size else None


def _pct(count: float, total: float) -> float | int | None:
    return _number(100.0 * count / total, 3) if total else None


def _source_label(sources: np.ndarray) -> tuple[str | None, dict[str, int]]:
    """The one source of a set of values ('truth', 'evaluation', ...), 'a+b' when mixed, and counts."""
    counts = Counter(str(s) for s in sources if s)
    order = ('truth', 'evaluation', 'measured')
    names = [name for name in order if counts[name]]
    return ('+'.join(names) or None), {name: counts[name] for name in names}


def _heatmap(campaign: _Campaign, inspected: np.ndarray) -> tuple[np.ndarray, int]:
    """Inspections per panel position (rows x columns, holes numbered row by row from 1), unplaced count."""
    rows, columns = campaign.parameters.rows, campaign.parameters.columns
    grid = np.zeros((rows, columns), dtype=int)
    holes = campaign.hole[inspected]
    placed = (holes >= 1) & (holes <= rows * columns)
    np.add.at(grid, ((holes[placed] - 1) // columns, (holes[placed] - 1) % columns), 1)
    return grid, int((~placed).sum())


def chance_of_an_error_beyond(limit_mm: float, std_mm: np.ndarray) -> float | None:
    """P(some |error| > limit_mm) were each error N(0, std^2): near 1, a largest error beyond the
    limit says nothing against the std. None without stds."""
    if not std_mm.size:
        return None
    within = [1.0 - math.erfc(limit_mm / (std * math.sqrt(2.0))) for std in std_mm]
    return 1.0 - math.prod(within)


def _model_summary(campaign: _Campaign, model: int) -> dict[str, Any]:
    cut, holes, kept = campaign.cuts[model], campaign.size, ~campaign.excluded
    error = np.where(kept, cut.error_mm, np.nan)
    judged = np.isfinite(error)
    noninspected = judged & ~cut.inspected
    inspected = judged & cut.inspected
    abs_noninspected = np.abs(error[noninspected])
    with_std = judged & np.isfinite(cut.std_y_mm) & (cut.std_y_mm > 0)
    ratio = np.abs(error[with_std]) / cut.std_y_mm[with_std]
    ratio_non = np.abs(error[with_std & noninspected]) / cut.std_y_mm[with_std & noninspected]
    reference_source, _ = _source_label(cut.reference_source[judged])
    chance_beyond = chance_of_an_error_beyond(PAPER_ERROR_LIMIT_MM[model], cut.std_y_mm[with_std & noninspected])
    grid, unplaced = _heatmap(campaign, cut.inspected)
    inspections = int(cut.inspected.sum())
    # As the paper counts: over the holes whose signals were usable (its 304 of 308).
    usable, inspections_usable = int(campaign.usable.sum()), int((cut.inspected & campaign.usable).sum())
    delta = campaign.parameters.delta_mm
    m = f'_model{model}'
    # After the initial phase, per panel: how often the model asked (the paper's Fig. 8).
    later = {int(p): (int((cut.predicted & cut.inspected & (campaign.panel == p)).sum()),
                      int((cut.predicted & (campaign.panel == p)).sum()))
             for p in sorted(set(campaign.panel[cut.predicted].tolist()))}
    drifted = later.get(campaign.parameters.drifted_panel)
    others = [later[p] for p in later if p != campaign.parameters.drifted_panel and 2 <= p <= 4]
    others_rate = sum(a for a, _ in others) / max(sum(b for _, b in others), 1)
    drift_ratio = drifted[0] / drifted[1] / others_rate if drifted and drifted[1] and others_rate else None
    # Is the predicted std informative: the mean |error| of the non-inspected half with the larger std
    # against that of the other half (the paper's Fig. 10: large errors only at high std).
    halves = None
    with_std_non = noninspected & np.isfinite(cut.std_y_mm)
    if with_std_non.sum() >= 2:
        order = np.argsort(cut.std_y_mm[with_std_non], kind='stable')
        errors_by_std = np.abs(error[with_std_non])[order]
        half = errors_by_std.size // 2
        halves = [_number(errors_by_std[:half].mean()), _number(errors_by_std[half:].mean())]
    return {
        f'inspections_after_initial_per_panel{m}': {str(p): a for p, (a, _) in later.items()},
        f'drifted_panel_inspection_ratio{m}': _number(drift_ratio, 3),
        f'mean_abs_error_noninspected_by_std_half_mm{m}': halves,
        f'predictions{m}': int(cut.predicted.sum()),
        f'inspections{m}': inspections,
        f'inspections_usable{m}': inspections_usable,
        f'inspections_initial{m}': int(cut.initial.sum()),
        f'inspections_predicted{m}': int((cut.inspected & cut.predicted).sum()),
        f'final_dataset{m}': int(cut.added.sum()),
        f'reduction_pct{m}': _pct(usable - inspections_usable, usable),
        f'reduction_pct_all_holes{m}': _pct(holes - inspections, holes),
        f'predictions_judged{m}': int(judged.sum()),
        f'reference_source{m}': reference_source,
        f'noninspected_judged{m}': int(noninspected.sum()),
        f'max_abs_error_noninspected_mm{m}': _number(abs_noninspected.max()) if abs_noninspected.size else None,
        f'error_range_noninspected_mm{m}': _range(error[noninspected]),
        f'error_range_inspected_mm{m}': _range(error[inspected]),
        f'chance_beyond_paper_range_noninspected_pct{m}': _pct(chance_beyond, 1.0) if chance_beyond is not None
        else None,
        f'noninspected_beyond_delta{m}': int((abs_noninspected > delta + _TOLERANCE_EPS_MM).sum()),
        f'rmse_noninspected_mm{m}': _number(np.sqrt(np.mean(abs_noninspected ** 2))) if abs_noninspected.size
        else None,
        f'coverage_1std_y_pct{m}': _pct(int((ratio <= 1.0).sum()), ratio.size),
        f'coverage_2std_y_pct{m}': _pct(int((ratio <= 2.0).sum()), ratio.size),
        f'coverage_2std_y_noninspected_pct{m}': _pct(int((ratio_non <= 2.0).sum()), ratio_non.size),
        f'coverage_count{m}': int(ratio.size),
        f'heatmap{m}': grid.tolist(),
        f'heatmap_range{m}': [int(grid.min()), int(grid.max())],
        f'heatmap_unplaced{m}': unplaced,
    }


def summarize(rows: Iterable[Mapping[str, Any]], parameters: ReportParameters) -> dict[str, Any]:
    """The campaign's figures of merit beside the paper's (the content of summary.json).

    JSON-safe: every missing or undefined figure is None, never NaN.
    """
    return _summary(_campaign(rows, parameters))


def _summary(campaign: _Campaign) -> dict[str, Any]:
    parameters, holes, kept = campaign.parameters, campaign.size, ~campaign.excluded
    final = kept & np.isfinite(campaign.final_mm)
    deviation = campaign.final_mm[final] - parameters.d2_mm
    in_tol = int((np.abs(deviation) <= parameters.delta_mm + _TOLERANCE_EPS_MM).sum())
    final_source, final_sources = _source_label(campaign.final_source[final])
    verdicts = Counter(row['verdict'] or 'missing' for row in campaign.rows)
    panels = parameters.panels if parameters.panels is not None else len(set(campaign.panel.tolist()) - {-1})
    top = parameters.rows // 2
    summary: dict[str, Any] = {
        'report_version': 1,
        'campaign_id': parameters.campaign_id,
        'protocol': parameters.protocol or None,
        'holes': holes,
        'holes_evaluated': int(kept.sum()),
        'holes_usable': int(campaign.usable.sum()),
        'holes_bad_signals': int((kept & ~campaign.usable).sum()),
        'panels': panels,
        'wall_time_s': _number(parameters.wall_time_s, 3),
        'wall_time_per_hole_s': _number(parameters.wall_time_s / holes, 3)
        if parameters.wall_time_s is not None and holes else None,
        'node_restarts': parameters.restarts,
        'node_restarts_detail': parameters.restarts_detail,
        # Where the time went (see ReportParameters): CPU s per process, wall s and calls per step.
        'node_cpu_s': {k: round(v, 2) for k, v in sorted(parameters.node_cpu_s.items(), key=lambda kv: -kv[1])},
        'step_wall_s': {k: round(v, 3) for k, v in sorted(parameters.step_wall_s.items(), key=lambda kv: -kv[1])},
        'step_calls': {k: int(v) for k, v in parameters.step_calls.items()},
    }
    for model in MODELS:
        summary.update(_model_summary(campaign, model))
    heatmaps = np.array(summary['heatmap_model1']) + np.array(summary['heatmap_model2'])
    summary.update({
        'heatmap_counts': 'all inspections requested by the algorithm, initial phase included',
        'inspections_top_half': int(heatmaps[:top].sum()),
        'inspections_bottom_half': int(heatmaps[top:].sum()),
        'inspections_cut3': int(campaign.cuts[3].inspected.sum()),
        'final_depths': int(final.sum()),
        'final_in_tol': in_tol,
        'final_in_tol_pct': _pct(in_tol, int(final.sum())),
        'final_depth_source': final_source,
        'final_depth_sources': final_sources,
        'final_depth_mean_mm': _number(deviation.mean() + parameters.d2_mm) if deviation.size else None,
        'final_depth_std_mm': _number(deviation.std()) if deviation.size else None,
        'final_depth_range_mm': _range(campaign.final_mm[final]),
        'third_cuts': int(campaign.third_cut.sum()),
        'manual_inspections': verdicts[Verdict.MANUAL_INSPECTION.label],
        'faults': verdicts[Verdict.FAULT.label],
        'aborted': verdicts[Verdict.ABORTED.label],
        'verdicts': dict(sorted(verdicts.items())),
        'excluded_holes': [
            {'index': int(campaign.index[i]), 'panel': campaign.rows[i]['panel'], 'hole': campaign.rows[i]['hole'],
             'verdict': campaign.rows[i]['verdict'], 'verdict_detail': campaign.rows[i]['verdict_detail']}
            for i in np.flatnonzero(campaign.excluded)],
        **PAPER,
        'parameters': {k: _number(v) if isinstance(v, float) else v
                       for k, v in dataclasses.asdict(parameters).items() if k not in TIME_ACCOUNTS},
    })
    return summary


TIME_ACCOUNTS = ('node_cpu_s', 'step_wall_s', 'step_calls')  # in the summary on their own, not as parameters


def time_rows(summary: Mapping[str, Any]) -> tuple[list[tuple[str, int, float, float]], list[tuple[str, float, float]]]:
    """(step, calls, wall s, ms per hole) the slowest first, and (process, CPU s, % of one core over
    the run's wall time) the busiest first; empty where the run did not record them."""
    holes, wall = summary['holes'] or 1, summary['wall_time_s']
    steps = [(step, summary['step_calls'].get(step, 0), seconds, 1000.0 * seconds / holes)
             for step, seconds in summary.get('step_wall_s', {}).items()]
    nodes = [(name, seconds, 100.0 * seconds / wall if wall else math.nan)
             for name, seconds in summary.get('node_cpu_s', {}).items()]
    return steps, nodes


# --- text and HTML -----------------------------------------------------------------------------

def _fmt(value: Any, spec: str = '.1f', unit: str = '') -> str:
    if value is None:
        return 'n/a'
    if isinstance(value, list):
        return '[' + ', '.join(_fmt(v, spec) for v in value) + ']' + unit
    return f'{value:{spec}}{unit}' if isinstance(value, float) else f'{value}{unit}'


def _comparison(summary: Mapping[str, Any]) -> list[tuple[str, str, str]]:
    """(figure, ours, the paper's) rows of the comparison table."""
    s = summary
    wall = s['wall_time_s']
    wall_text = 'n/a' if wall is None else f'{wall:.0f} s ({_fmt(s["wall_time_per_hole_s"], ".1f")} s/hole)'
    lines = [('protocol', s['protocol'] or 'not recorded', 'paper (every cut measured, section 5)'),
             ('holes usable of machined (panels)', f'{s["holes_usable"]} of {s["holes"]} ({s["panels"]})',
              f'{s["paper_holes"]} of {s["paper_holes_machined"]} ({s["paper_panels"]})')]
    if s.get('node_restarts'):  # each with its time and downtime in summary.json and the log
        nodes = Counter(part.split(' at ', 1)[0] for part in s['node_restarts_detail'].split('; '))
        lines.append(('node restarts', f'{s["node_restarts"]} (' + ', '.join(
            f'{name}{f" x{count}" if count > 1 else ""}' for name, count in nodes.items()) + ')', 'n/a'))
    for m in MODELS:
        lines += [
            (f'inspections, Model {m}', f'{s[f"inspections_model{m}"]} (dataset {s[f"final_dataset_model{m}"]})',
             str(s[f'paper_final_dataset_model{m}'])),
            (f'reduction of inspections (usable holes), Model {m}', _fmt(s[f'reduction_pct_model{m}'], '.1f', ' %'),
             _fmt(s[f'paper_reduction_pct_model{m}'], '.1f', ' %')),
            (f'error range of non-inspected predictions, Model {m}',
             _fmt(s[f'error_range_noninspected_mm_model{m}'], '.3f', ' mm'),
             _fmt(s[f'paper_error_range_noninspected_mm_model{m}'], '.2f', ' mm (most)')),
            (f'max |error| non-inspected, Model {m}', _fmt(s[f'max_abs_error_noninspected_mm_model{m}'], '.3f', ' mm'),
             'n/a'),
            (f'chance of an |error| beyond {PAPER_ERROR_LIMIT_MM[m]:g} mm, were errors '
             f'as std_y says, Model {m}', _fmt(s[f'chance_beyond_paper_range_noninspected_pct_model{m}'], '.0f', ' %'),
             'n/a'),
            (f'inspections after the initial phase per panel, Model {m}',
             ' '.join(f'{p}:{n}' for p, n in s[f'inspections_after_initial_per_panel_model{m}'].items()) or 'n/a',
             'some on every panel (Fig. 8)'),
            (f'drifted panel\'s inspection rate / panels 2-4\'s, Model {m}',
             _fmt(s[f'drifted_panel_inspection_ratio_model{m}'], '.2f'), 'higher (panel 5, Fig. 8)'),
            (f'mean |error| non-inspected, low / high std half, Model {m}',
             _fmt(s[f'mean_abs_error_noninspected_by_std_half_mm_model{m}'], '.3f', ' mm'),
             'large errors at high std (Fig. 10)'),
            (f'coverage of +-1 / +-2 std_y, Model {m}',
             f'{_fmt(s[f"coverage_1std_y_pct_model{m}"], ".1f")} / {_fmt(s[f"coverage_2std_y_pct_model{m}"], ".1f")} %',
             '(68.3 / 95.4 % if calibrated)'),
            (f'coverage of +-2 std_y, non-inspected, Model {m}',
             _fmt(s[f'coverage_2std_y_noninspected_pct_model{m}'], '.1f', ' %'), 'n/a'),
        ]
    lines += [
        ('inspections per position, top / bottom half', f'{s["inspections_top_half"]} / {s["inspections_bottom_half"]}',
         f'{s["paper_inspections_top_half"]} / {s["paper_inspections_bottom_half"]}'),
        ('final depths within +-delta of D2',
         f'{_fmt(s["final_in_tol_pct"], ".1f", " %")} ({s["final_in_tol"]}/{s["final_depths"]}, '
         f'{s["final_depth_source"] or "no depths"})',
         f'{_fmt(s["paper_final_in_tol_pct"], ".0f", " %")} (Fig. 6)'),
        ('third cuts / manual inspections / faults / aborted',
         f'{s["third_cuts"]} / {s["manual_inspections"]} / {s["faults"]} / {s["aborted"]}', 'n/a'),
        ('wall time', wall_text, 'n/a'),
    ]
    return lines


def summary_text(summary: Mapping[str, Any]) -> str:
    """A terminal table setting the campaign's figures beside the paper's."""
    lines = _comparison(summary)
    width = [max(len(line[i]) for line in [*lines, ('', 'ours', 'paper')]) for i in range(3)]
    text = [f'{"":{width[0]}}  {"ours":>{width[1]}}  {"paper":>{width[2]}}']
    text += [f'{name:{width[0]}}  {ours:>{width[1]}}  {paper:>{width[2]}}' for name, ours, paper in lines]
    return '\n'.join(text)
