"""report.html: the figures of merit, the figures beside the paper's, and the studies if any."""

from __future__ import annotations

import csv
import html
import pathlib
from collections.abc import Mapping
from typing import Any

from cell_campaign.report.figures import FIGURES
from cell_campaign.report.summary import _comparison, time_rows
from orchestrator.procedure import PAPER as PAPER_PARAMETERS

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
the paper's operating point is theta {PAPER_PARAMETERS.theta1_mm} mm, initial dataset
{PAPER_PARAMETERS.initial_dataset_size}. Full table: {STUDIES_DIR}/redecide.csv.</p>
<img src="{STUDIES_DIR}/redecide_tradeoff.png" alt="trade-off" width="1200">
<table><tr>{head}</tr>
{body}
</table>
'''


# The paper's campaign (section 4.2: 7 panels of 4 x 11 pre-drilled holes, panel 5 the odd batch of
# Fig. 8) where ProcedureConfig has no field; and the run's own figures, which the paper has none of.
PAPER_CAMPAIGN = {'panels': 7, 'holes_per_panel': 44, 'rows': 4, 'columns': 11, 'drifted_panel': 5}
RUN_ONLY = {'seed', 'campaign_id', 'wall_time_s', 'restarts', 'restarts_detail'}


def _paper_value(name: str) -> str:
    """The paper's value of a run parameter, or n/a (one it does not fix: the seed, the run's id)."""
    if name in RUN_ONLY:
        return 'n/a'
    if name in PAPER_CAMPAIGN:
        return str(PAPER_CAMPAIGN[name])
    value = getattr(PAPER_PARAMETERS, name, None)
    return 'n/a' if value is None else str(value)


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
    parameter_rows = '\n'.join(f'<tr><td>{e(k)}</td><td>{e(str(v))}</td><td>{e(_paper_value(k))}</td></tr>'
                               for k, v in parameters.items())
    steps, nodes = time_rows(summary)
    timing = ''
    if steps or nodes:
        step_rows = ''.join(f'<tr><td>{e(step)}</td><td>{c}</td><td>{t:.1f}</td><td>{m:.0f}</td></tr>'
                            for step, c, t, m in steps)
        node_rows = ''.join(f'<tr><td>{e(n)}</td><td>{c:.1f}</td><td>{p:.1f} %</td></tr>' for n, c, p in nodes)
        timing = f'''<h2>Where the time goes</h2>
<table><tr><td>
<table><tr><th>step (the orchestrator's wall time)</th><th>calls</th><th>s</th><th>ms per hole</th></tr>
{step_rows}</table></td><td>
<table><tr><th>process</th><th>CPU s</th><th>of one core</th></tr>
{node_rows}</table></td></tr></table>'''
    return f'''<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<title>Countersinking campaign {e(summary["campaign_id"])}</title>
<style>body{{font-family:sans-serif;max-width:1400px;margin:1em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:4px 8px;vertical-align:top}}</style>
</head><body>
<h1>Two-step active-learning campaign {e(summary["campaign_id"])}</h1>
<p>{summary["holes"]} holes on {summary["panels"]} panels, beside Leco et al. (2022), sections 4.3 and 5.</p>
<h2>Parameters</h2>
<table><tr><th>parameter</th><th>ours</th><th>the paper's</th></tr>
{parameter_rows}
</table>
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
{timing}
{studies}</body></html>
'''
