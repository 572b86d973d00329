"""Writing a run's report, and the ``cell report RUN_DIR`` verb."""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from cell_bringup.errors import CellError
from cell_campaign.report.figures import FIGURE_FILES, FIGURE_WRITERS
from cell_campaign.report.holes_csv import (
    ReportError,
    ReportParameters,
    _write_text_atomically,
    read_holes_csv,
    read_run_json,
)
from cell_campaign.report.html import STUDIES_DIR, _html, _studies_html
from cell_campaign.report.summary import _campaign, _summary, summary_text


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
        for writer, name in zip(FIGURE_WRITERS, FIGURE_FILES, strict=True):
            writer(campaign, run_dir / name)
    except OSError as error:
        raise ReportError(f'{run_dir}: cannot write a figure: {error}') from error
    _write_text_atomically(run_dir / 'summary.json', json.dumps(summary, indent=2, allow_nan=False) + '\n')
    _write_text_atomically(run_dir / 'report.html', _html(summary, _studies_html(run_dir)))
    return summary


def _run_studies(run_dir: pathlib.Path) -> None:
    # redecide fits GP models: torch is imported only when the studies are asked for.
    try:
        from cell_campaign.redecide import redecide_main  # noqa: PLC0415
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
        holes = run_dir / 'holes.csv'
        if not run_dir.is_dir():
            raise ReportError(f'{run_dir}: no such run folder')
        if not holes.is_file():
            raise ReportError(f'{holes}: not a file' if holes.exists() else f'{run_dir}: no holes.csv')
        # Every input is read before anything is written: a bad one leaves the report as it was.
        rows = read_holes_csv(holes)
        run_json = run_dir / 'run.json'
        parameters = read_run_json(run_json) if run_json.exists() else ReportParameters()
        if args.studies:
            _run_studies(run_dir)
        summary = write_report(run_dir, rows, parameters)
    except CellError as error:
        print(f'cell report: error: {error}', file=sys.stderr, flush=True)
        return 2
    print(summary_text(summary))
    print(f'report: {run_dir / "report.html"}', flush=True)
    return 0
