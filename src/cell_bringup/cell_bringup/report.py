"""The campaign report: the paper's Figs 6-11, ``summary.json`` and ``report.html`` from ``holes.csv``.

A pure module (numpy and matplotlib's Agg canvas, no rclpy). Its input is one row per hole in
campaign order, with the columns of :data:`HOLE_COLUMNS`, as written by :func:`write_holes_csv`
and read back, typed, by :func:`read_holes_csv`; rows straight from a campaign (already typed)
are accepted too.

What the figures and figures of merit use (Leco et al. 2022, sections 4.3 and 5):

- *depth of a cut*: the simulator's truth when the row has it, else the evaluation
  measurement (protocols paper and closed-loop), else (Fig. 6 only) the inspection the algorithm requested;
- *reference* of a prediction: truth, else the evaluation measurement (never the requested
  inspection, so inspected and non-inspected cuts are judged alike); prediction error =
  reference - predicted depth (the paper's model error M = Y - Y-hat);
- *inspections of a model*: cuts whose inspection the algorithm requested, initial phase
  included (the paper's final dataset sizes 154 and 134 of 304 holes, reductions 49.3 % and
  55.9 %); Fig. 9 counts the same (its totals, 165 + 123 = 288 = 154 + 134, include Panel 1);
- *final depth*: cut 3's when there was a third cut, else cut 2's.

Holes whose verdict is ``fault`` or ``aborted`` are counted and listed, and left out of every
depth and prediction-error statistic (their cuts may be incomplete); their inspections still
count, as they were paid for.

``run.json`` in a run directory holds the :class:`ReportParameters` fields as one JSON object
(keys not among the fields are ignored); :func:`report_main` is the ``cell report RUN_DIR`` verb.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import html
import json
import math
import os
import pathlib
import sys
import typing
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from cell_bringup.errors import CellError
from orchestrator.procedure import PAPER as PAPER_PARAMETERS
from orchestrator.procedure import Verdict

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

CUTS = (1, 2, 3)
MODELS = (1, 2)  # Model n predicts cut n; cut 3 has no model
VERDICTS = tuple(v.label for v in Verdict)
EXCLUDED_VERDICTS = frozenset({Verdict.FAULT.label, Verdict.ABORTED.label})

_CUT_COLUMNS: tuple[tuple[str, type], ...] = (
    ('target{n}_mm', float), ('predicted{n}', bool), ('pred{n}_mm', float), ('std_f{n}_mm', float),
    ('std_y{n}_mm', float), ('threshold{n}_mm', float), ('dataset_size{n}', int), ('inspected{n}', bool),
    ('inspection_valid{n}', bool), ('measured{n}_mm', float), ('added{n}', bool),
    ('evaluation{n}_mm', float), ('error{n}_mm', float), ('error_estimated{n}', bool),
    ('features_valid{n}', bool), ('true_depth{n}_mm', float),
)
#: The type of every column of holes.csv, in file order: the single source of truth of its layout.
COLUMN_TYPES: dict[str, type] = {
    'panel': int, 'hole': int, 'x_mm': float, 'y_mm': float, 'perturbation_mm': float,
    **{pattern.format(n=n): kind for n in CUTS for pattern, kind in _CUT_COLUMNS},
    'third_cut': bool, 'final_error_mm': float, 'final_error_estimated': bool,
    'verdict': str, 'verdict_detail': str,
}
HOLE_COLUMNS: tuple[str, ...] = tuple(COLUMN_TYPES)

# The paper's figures (sections 5.1 and 5.2) that ours are set beside.
PAPER = {
    'paper_holes': 304,  # of 308 machined: 4 left out for bad signal quality
    'paper_holes_machined': 308,
    'paper_panels': 7,
    'paper_final_dataset_model1': 154,
    'paper_final_dataset_model2': 134,
    'paper_reduction_pct_model1': 49.3,
    'paper_reduction_pct_model2': 55.9,
    'paper_error_range_noninspected_mm_model1': [-0.2, 0.2],
    'paper_error_range_noninspected_mm_model2': [-0.15, 0.15],
    'paper_final_in_tol_pct': 100.0,  # section 4.3: every final depth within +-0.2 mm of D2 (Fig. 6)
    'paper_inspections_top_half': 165,
    'paper_inspections_bottom_half': 123,
    'paper_heatmap_range': [1, 6],
}

# (file, title, the paper's figure it stands beside)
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
_TOLERANCE_EPS_MM = 1e-9  # a depth exactly delta from D2 is within tolerance despite rounding


class ReportError(CellError):
    """holes.csv or run.json is missing or malformed, or a report file cannot be written."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class ReportParameters:
    """What the report needs to know of the campaign besides its rows (``run.json``).

    Depths and thresholds in mm, times in s; the defaults are the paper's.
    """

    d1_mm: float = PAPER_PARAMETERS.d1_mm
    d2_mm: float = PAPER_PARAMETERS.d2_mm
    theta1_mm: float = PAPER_PARAMETERS.theta1_mm
    theta2_mm: float = PAPER_PARAMETERS.theta2_mm
    delta_mm: float = PAPER_PARAMETERS.delta_mm
    sigma_p_mm: float = PAPER_PARAMETERS.sigma_p_mm
    initial_dataset_size: int = PAPER_PARAMETERS.initial_dataset_size
    holes_per_panel: int = 44
    rows: int = 4
    columns: int = 11
    wall_time_s: float | None = None
    seed: int | None = None
    panels: int | None = None
    campaign_id: str = ''
    protocol: str = ''  # the procedure's protocol (cell run --protocol); '' when not recorded
    drifted_panel: int = 5  # the scenario's different material batch (the paper's panel 5)
    decision_std: str = 'y'  # the predictive std the threshold rule compared with theta ('y' or 'f')

    def __post_init__(self) -> None:
        if self.rows < 1 or self.columns < 1 or self.holes_per_panel < 1:
            raise ReportError(f'rows, columns and holes_per_panel must be >= 1, got {self.rows}, '
                              f'{self.columns}, {self.holes_per_panel}')
        if self.delta_mm <= 0:
            raise ReportError(f'delta_mm must be > 0, got {self.delta_mm}')

    def theta_mm(self, model: int) -> float:
        """The uncertainty threshold of Model ``model`` (1 or 2), mm."""
        return self.theta1_mm if model == 1 else self.theta2_mm

    def nominal_mm(self, cut: int) -> float:
        """The nominal depth D_n of cut ``cut``, mm (cut 3 aims at D2 too)."""
        return self.d1_mm if cut == 1 else self.d2_mm

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], *, where: str = 'run.json') -> ReportParameters:
        """Parameters from a mapping of field names (run.json); other keys are ignored."""
        hints = typing.get_type_hints(cls)
        values: dict[str, Any] = {}
        for field in dataclasses.fields(cls):
            if field.name not in data:
                continue
            value, hint = data[field.name], hints[field.name]
            optional = type(None) in typing.get_args(hint)
            kind = next((k for k in typing.get_args(hint) if k is not type(None)), hint)
            if value is None and optional:
                values[field.name] = None
                continue
            exact = (kind is str and isinstance(value, str)) or (
                kind is int and isinstance(value, int) and not isinstance(value, bool))
            if exact:
                values[field.name] = value
            elif kind is float and isinstance(value, int | float) and not isinstance(value, bool):
                values[field.name] = float(value)
            else:
                raise ReportError(f'{where}: {field.name} must be {kind.__name__}, got {value!r}')
        return cls(**values)


def read_run_json(path: pathlib.Path) -> ReportParameters:
    """The parameters of a run from its ``run.json``."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ReportError(f'{path}: cannot read run parameters: {error}') from error
    if not isinstance(data, dict):
        raise ReportError(f'{path}: expected a JSON object of report parameters')
    return ReportParameters.from_mapping(data, where=str(path))


def write_run_json(path: pathlib.Path, parameters: ReportParameters) -> None:
    """Write ``run.json``: the fields of ``parameters`` as one JSON object."""
    _write_text_atomically(path, json.dumps(dataclasses.asdict(parameters), indent=2) + '\n')


# --- holes.csv ---------------------------------------------------------------------------------

def parse_value(column: str, value: Any) -> Any:
    """One holes.csv value as its column's type; empty or None is missing (NaN, None or '').

    Columns not in :data:`HOLE_COLUMNS` are returned unchanged.

    >>> parse_value('pred1_mm', '2.05'), parse_value('inspected2', 'true'), parse_value('panel', '3')
    (2.05, True, 3)
    >>> parse_value('pred3_mm', ''), parse_value('inspected3', ''), parse_value('verdict_detail', '')
    (nan, None, '')
    """
    kind = COLUMN_TYPES.get(column)
    if kind is None:
        return value
    missing = value is None or (isinstance(value, str) and not value.strip()) or (
        isinstance(value, float) and math.isnan(value) and kind is not float)
    if missing:
        return math.nan if kind is float else ('' if kind is str else None)
    try:
        return _PARSERS[kind](value)
    except (TypeError, ValueError) as error:
        raise ValueError(f'column {column}: {value!r} is not a {kind.__name__}') from error


def _as_bool(value: Any) -> bool:
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, str) and value.strip().lower() in ('true', 'false'):
        return value.strip().lower() == 'true'
    raise ValueError(value)


def _as_int(value: Any) -> int:
    if isinstance(value, bool):
        raise TypeError(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    if isinstance(value, str):
        return int(value.strip())
    raise TypeError(value)


def _as_float(value: Any) -> float:
    if isinstance(value, bool):
        raise TypeError(value)
    return float(value)


_PARSERS: dict[type, Any] = {bool: _as_bool, int: _as_int, float: _as_float, str: str}


def format_value(column: str, value: Any) -> str:
    """One value as holes.csv writes it: 'true'/'false', full-precision floats, '' when missing."""
    value = parse_value(column, value)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ''
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def normalize_rows(rows: Iterable[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows with every column of :data:`HOLE_COLUMNS`, typed (strings parsed, absent = missing)."""
    normalized = []
    for index, row in enumerate(rows, start=1):
        try:
            typed = {column: parse_value(column, row.get(column)) for column in HOLE_COLUMNS}
        except ValueError as error:
            raise ReportError(f'hole row {index}: {error}') from error
        typed.update({k: v for k, v in row.items() if k not in COLUMN_TYPES})
        normalized.append(typed)
    return normalized


def write_holes_csv(path: pathlib.Path, rows: Iterable[Mapping[str, Any]], *, overwrite: bool = False) -> None:
    """Write rows as holes.csv (header :data:`HOLE_COLUMNS`); refuses to replace a file unless told."""
    rows = list(rows)
    for index, row in enumerate(rows, start=1):
        unknown = sorted(set(row) - set(COLUMN_TYPES))
        if unknown:
            raise ReportError(f'hole row {index}: columns not in holes.csv: {", ".join(unknown)}')
    try:
        lines = [[format_value(column, row.get(column)) for column in HOLE_COLUMNS] for row in rows]
    except ValueError as error:
        raise ReportError(f'{path}: {error}') from error
    try:
        with path.open('w' if overwrite else 'x', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(HOLE_COLUMNS)
            writer.writerows(lines)
    except FileExistsError as error:
        raise ReportError(f'{path} exists; holes.csv is never overwritten') from error
    except OSError as error:
        raise ReportError(f'{path}: cannot write: {error}') from error


def read_holes_csv(path: pathlib.Path) -> list[dict[str, Any]]:
    """The typed rows of a holes.csv; columns beyond :data:`HOLE_COLUMNS` are kept as strings."""
    try:
        with path.open(newline='') as stream:
            reader = csv.DictReader(stream)
            header = reader.fieldnames or []
            missing = [column for column in HOLE_COLUMNS if column not in header]
            if header and missing:
                raise ReportError(f'{path}: missing columns: {", ".join(missing)}')
            raw = list(reader)
    except OSError as error:
        raise ReportError(f'{path}: cannot read: {error}') from error
    rows = []
    for line, row in enumerate(raw, start=2):
        try:
            rows.append({k: parse_value(k, v) for k, v in row.items() if k is not None})
        except ValueError as error:
            raise ReportError(f'{path}:{line}: {error}') from error
    return rows


# --- the campaign as arrays --------------------------------------------------------------------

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
        'manual_inspections': verdicts['manual_inspection'],
        'faults': verdicts['fault'],
        'aborted': verdicts['aborted'],
        'verdicts': dict(sorted(verdicts.items())),
        'excluded_holes': [
            {'index': int(campaign.index[i]), 'panel': campaign.rows[i]['panel'], 'hole': campaign.rows[i]['hole'],
             'verdict': campaign.rows[i]['verdict'], 'verdict_detail': campaign.rows[i]['verdict_detail']}
            for i in np.flatnonzero(campaign.excluded)],
        **PAPER,
        'parameters': {k: _number(v) if isinstance(v, float) else v
                       for k, v in dataclasses.asdict(parameters).items()},
    })
    return summary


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


STUDIES_DIR = 'studies'  # cell report --studies: redecide.csv and redecide_tradeoff.png


def _studies_html(run_dir: pathlib.Path) -> str:
    """The studies section, from ``studies/redecide.csv`` if the run has one (else nothing)."""
    table = run_dir / STUDIES_DIR / 'redecide.csv'
    if not table.is_file():
        return ''
    e = html.escape
    with table.open(newline='') as stream:
        rows = list(csv.DictReader(stream))
    columns = ('label', 'inspections_model1', 'inspections_model2', 'max_abs_error_noninspected_mm_model1',
               'max_abs_error_noninspected_mm_model2', 'coverage2_pct_model1', 'coverage2_pct_model2',
               'final_in_tol_pct')
    head = ''.join(f'<th>{e(c)}</th>' for c in columns)
    body = '\n'.join('<tr>' + ''.join(f'<td>{e(row.get(c, ""))}</td>' for c in columns) + '</tr>' for row in rows)
    return f'''<h2>Studies: the same campaign redecided offline</h2>
<p>The procedure replayed on this run's recorded features and measurements (cell redecide --sweep) with other
thresholds, initial dataset sizes and feature subsets, and a random policy spending the same inspections;
the paper's operating point is theta 0.06 mm, initial dataset 43. Full table: {STUDIES_DIR}/redecide.csv.</p>
<img src="{STUDIES_DIR}/redecide_tradeoff.png" alt="trade-off" width="1200">
<table><tr>{head}</tr>
{body}
</table>
'''


def _html(summary: Mapping[str, Any], studies: str = '') -> str:
    e = html.escape
    parameters = summary['parameters']
    comparison = '\n'.join(
        f'<tr><td>{e(a)}</td><td>{e(b)}</td><td>{e(c)}</td></tr>' for a, b, c in _comparison(summary))
    figures = '\n'.join(
        f'<tr><td><img src="{e(name)}" alt="{e(title)}" width="640"><br>{e(title)}</td><td>{e(paper)}</td></tr>'
        for name, title, paper in FIGURES)
    excluded = ''.join(
        f'<li>hole {h["index"]} (panel {h["panel"]}, hole {h["hole"]}): {e(str(h["verdict"]))}'
        f'{": " + e(str(h["verdict_detail"])) if h["verdict_detail"] else ""}</li>'
        for h in summary['excluded_holes']) or '<li>none</li>'
    verdicts = ', '.join(f'{e(str(k))}: {v}' for k, v in summary['verdicts'].items()) or 'none'
    parameter_text = ', '.join(f'{e(k)} = {e(str(v))}' for k, v in parameters.items())
    return f'''<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>Countersinking campaign {e(summary["campaign_id"])}</title>
<style>body{{font-family:sans-serif;max-width:1400px;margin:1em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:4px 8px;vertical-align:top}}</style>
</head><body>
<h1>Two-step active-learning campaign {e(summary["campaign_id"])}</h1>
<p>{summary["holes"]} holes on {summary["panels"]} panels, beside Leco et al. (2022), sections 4.3 and 5.
Parameters: {parameter_text}.</p>
<p>Inspections count the cuts whose inspection the algorithm requested, initial phase included;
reduction = 100 (1 - inspections / holes). Prediction error = reference - predicted depth, the reference
being the simulator's truth, else the evaluation measurement (this run: Model 1
{e(str(summary["reference_source_model1"]))}, Model 2 {e(str(summary["reference_source_model2"]))}).
Holes with verdict fault or aborted are left out of depth and error statistics.</p>
<h2>Figures of merit</h2>
<table><tr><th></th><th>ours</th><th>paper</th></tr>
{comparison}
</table>
<p>Verdicts: {verdicts}.</p>
<p>Holes left out of the depth statistics:</p><ul>{excluded}</ul>
<h2>Figures</h2>
<table><tr><th>ours</th><th>the paper's</th></tr>
{figures}
</table>
{studies}</body></html>
'''


# --- figures -----------------------------------------------------------------------------------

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


_FIGURE_WRITERS = (_fig6_depths, _fig7_std, _fig8_inspections, _fig9_heatmap, _fig10_error_vs_std, _fig11_error_hist)


# --- the report --------------------------------------------------------------------------------

def _write_text_atomically(path: pathlib.Path, text: str) -> None:
    temporary = path.with_name(path.name + '.tmp')
    try:
        temporary.write_text(text)
        os.replace(temporary, path)
    except OSError as error:
        raise ReportError(f'{path}: cannot write: {error}') from error


def write_report(
        run_dir: pathlib.Path, rows: Iterable[Mapping[str, Any]], parameters: ReportParameters) -> dict[str, Any]:
    """Write the figures, ``summary.json`` and ``report.html`` into ``run_dir``; return the summary.

    The report's own files are replaced (it is derived data); holes.csv and run.json are not touched.
    """
    run_dir = pathlib.Path(run_dir)
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ReportError(f'{run_dir}: cannot create: {error}') from error
    campaign = _campaign(rows, parameters)
    summary = _summary(campaign)
    try:
        for writer, name in zip(_FIGURE_WRITERS, FIGURE_FILES, strict=True):
            writer(campaign, run_dir / name)
    except OSError as error:
        raise ReportError(f'{run_dir}: cannot write a figure: {error}') from error
    _write_text_atomically(run_dir / 'summary.json', json.dumps(summary, indent=2, allow_nan=False) + '\n')
    _write_text_atomically(run_dir / 'report.html', _html(summary, _studies_html(run_dir)))
    return summary


def _run_studies(run_dir: pathlib.Path) -> None:
    # orchestrator depends on cell_bringup, not the other way round: imported only for the studies.
    try:
        from cell_bringup.redecide import redecide_main  # noqa: PLC0415
    except ImportError as error:
        raise ReportError(f'the studies need the orchestrator package ({error})') from error
    if not (run_dir / 'bag').is_dir():
        raise ReportError(f'{run_dir}: no bag/ to study')
    if redecide_main([str(run_dir / 'bag'), '--sweep', '-o', str(run_dir / STUDIES_DIR)]) != 0:
        raise ReportError(f'{run_dir}: the studies failed (see above)')


def report_main(argv: Sequence[str] | None = None) -> int:
    """``cell report RUN_DIR``: rewrite RUN_DIR's figures, report.html and summary.json, print the table.

    Reads RUN_DIR/holes.csv and, if present, RUN_DIR/run.json (:class:`ReportParameters` fields;
    the paper's defaults otherwise). Exit codes: 0 written, 2 a missing or malformed input.
    """
    parser = argparse.ArgumentParser(
        prog='cell report', description='Rewrite the figures, report.html and summary.json of a run from its '
        "holes.csv (and run.json), and print the figures beside the paper's.")
    parser.add_argument('run_dir', type=pathlib.Path, help='directory of the run (holes.csv, run.json)')
    parser.add_argument('--studies', action='store_true',
                        help="replay the run's bag under other parameters (cell redecide --sweep into "
                        f'RUN_DIR/{STUDIES_DIR}) and add the trade-off to the report')
    args = parser.parse_args(argv)
    run_dir: pathlib.Path = args.run_dir
    try:
        if args.studies:
            _run_studies(run_dir)
        holes = run_dir / 'holes.csv'
        if not holes.is_file():
            raise ReportError(f'{run_dir}: no holes.csv')
        run_json = run_dir / 'run.json'
        parameters = read_run_json(run_json) if run_json.exists() else ReportParameters()
        summary = write_report(run_dir, read_holes_csv(holes), parameters)
    except CellError as error:
        print(f'cell report: error: {error}', file=sys.stderr, flush=True)
        return 2
    print(summary_text(summary))
    print(f'report: {run_dir / "report.html"}', flush=True)
    return 0
