"""The campaign report: the paper's Figs 6-11, ``summary.json`` and ``report.html`` from ``holes.csv``.

By role: :mod:`.holes_csv` (the input's contract and ``run.json``), :mod:`.summary` (the figures
of merit), :mod:`.figures` (the plots; the only module that imports matplotlib), :mod:`.html`
(report.html), :mod:`.writer` (:func:`write_report` and the ``cell report`` verb).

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

from cell_campaign.report.figures import FIGURE_FILES, FIGURES
from cell_campaign.report.holes_csv import (
    COLUMN_TYPES,
    CUTS,
    HOLE_COLUMNS,
    MODELS,
    ReportError,
    ReportParameters,
    format_value,
    normalize_rows,
    parse_value,
    read_holes_csv,
    read_run_json,
    write_holes_csv,
    write_run_json,
)
from cell_campaign.report.html import STUDIES_DIR
from cell_campaign.report.summary import PAPER, summarize, summary_text, time_rows
from cell_campaign.report.writer import report_main, write_report

__all__ = [
    'COLUMN_TYPES', 'CUTS', 'FIGURES', 'FIGURE_FILES', 'HOLE_COLUMNS', 'MODELS', 'PAPER', 'STUDIES_DIR',
    'ReportError', 'ReportParameters', 'format_value', 'normalize_rows', 'parse_value', 'read_holes_csv',
    'read_run_json', 'report_main', 'summarize', 'summary_text', 'time_rows', 'write_holes_csv', 'write_report',
    'write_run_json',
]
