"""holes.csv and run.json: the contract between a campaign and its report.

One row per hole in campaign order, with the columns of :data:`HOLE_COLUMNS` (:data:`COLUMN_TYPES`
is the single source of truth of the layout), written by :func:`write_holes_csv` and read back,
typed, by :func:`read_holes_csv`; rows straight from a campaign (already typed) are accepted too.
``run.json`` holds the :class:`ReportParameters` fields as one JSON object (keys not among the
fields are ignored).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import pathlib
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from cell_bringup.errors import CellError
from orchestrator.procedure import HOLES_PER_PANEL, Verdict
from orchestrator.procedure import PAPER as PAPER_PARAMETERS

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
    holes_per_panel: int = HOLES_PER_PANEL
    rows: int = 4
    columns: int = 11
    wall_time_s: float | None = None
    seed: int | None = None
    panels: int | None = None
    campaign_id: str = ''
    protocol: str = ''  # the procedure's protocol (cell run --protocol); '' when not recorded
    drifted_panel: int = 5  # the scenario's different material batch (the paper's panel 5)
    decision_std: str = 'y'  # the predictive std the threshold rule compared with theta ('y' or 'f')
    # Nodes the launcher restarted during the run, and which, when and for how long they were down.
    restarts: int = 0
    restarts_detail: str = ''
    # Where the time went: CPU seconds of each process of the graph over the run (the launcher's
    # node names, and 'cell run' itself), and the orchestrator's wall seconds and calls per step.
    node_cpu_s: dict[str, float] = dataclasses.field(default_factory=dict)
    step_wall_s: dict[str, float] = dataclasses.field(default_factory=dict)
    step_calls: dict[str, float] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ('d1_mm', 'd2_mm', 'theta1_mm', 'theta2_mm', 'delta_mm', 'sigma_p_mm'):
            if not math.isfinite(getattr(self, name)):  # JSON's NaN and Infinity read as floats
                raise ReportError(f'{name} must be finite, got {getattr(self, name)!r}')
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
            if typing.get_origin(hint) is dict:  # a mapping of names to numbers
                if not (isinstance(value, dict) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                                        for v in value.values())):
                    raise ReportError(f'{where}: {field.name} must map names to numbers, got {value!r}')
                values[field.name] = {str(k): float(v) for k, v in value.items()}
                continue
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
        try:
            return cls(**values)
        except ReportError as error:  # a value out of range: say where it came from
            raise ReportError(f'{where}: {error}') from error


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
    """The typed rows of a holes.csv; columns beyond :data:`HOLE_COLUMNS` are kept as strings.

    A file without a header, or with a row of more or fewer fields than the header (a copy cut
    short), is refused: read as missing values it would make a wrong report.
    """
    try:
        with path.open(newline='') as stream:
            reader = csv.reader(stream)
            header = next(reader, None)
            if not header:
                raise ReportError(f'{path}: no header line (empty file?)')
            missing = [column for column in HOLE_COLUMNS if column not in header]
            if missing:
                raise ReportError(f'{path}: missing columns: {", ".join(missing)}')
            records = [(reader.line_num, fields) for fields in reader if fields]  # blank lines hold nothing
    except (OSError, UnicodeDecodeError, csv.Error) as error:
        raise ReportError(f'{path}: cannot read: {error}') from error
    rows = []
    lines: dict[tuple[Any, Any], int] = {}  # (panel, hole) -> its line
    for line, fields in records:
        if len(fields) != len(header):
            cut = ' (truncated?)' if len(fields) < len(header) else ''
            raise ReportError(f'{path}:{line}: {len(fields)} of {len(header)} fields{cut}')
        try:
            row = {k: parse_value(k, v) for k, v in zip(header, fields, strict=True)}
        except ValueError as error:
            raise ReportError(f'{path}:{line}: {error}') from error
        # One row per hole, as the campaign writes it: a second would count the hole twice.
        first = lines.setdefault((row['panel'], row['hole']), line)
        if first != line:
            raise ReportError(f'{path}:{line}: panel {row["panel"]} hole {row["hole"]} again (first on line {first})')
        rows.append(row)
    return rows


# --- the campaign as arrays --------------------------------------------------------------------


def _write_text_atomically(path: pathlib.Path, text: str) -> None:
    temporary = path.with_name(path.name + '.tmp')
    try:
        temporary.write_text(text)
        os.replace(temporary, path)
    except OSError as error:
        raise ReportError(f'{path}: cannot write: {error}') from error
