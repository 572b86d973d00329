"""The campaign report: figures of merit on a hand-made campaign, holes.csv types, every figure written,
and finite JSON for campaigns without predictions, truth or with faults.

A toy but honest procedure (paper table 2 with numpy GP models of fixed hyperparameters) makes the
synthetic campaigns: decisions use only the models' std and the requested inspections, never the truth.
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
import re
import time
from typing import Any

import numpy as np
import pytest

from cell_campaign import report
from cell_campaign.report import (
    FIGURE_FILES,
    HOLE_COLUMNS,
    ReportError,
    ReportParameters,
    read_holes_csv,
    summarize,
    summary_text,
    time_rows,
    write_holes_csv,
    write_report,
)
from cell_campaign.report.summary import TIME_ACCOUNTS

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
HOLE_PITCH_MM = (30.0, 21.0)  # x between columns, y between rows


class ToyGp:
    """Exact GP regression with an SE kernel of fixed hyperparameters: the stand-in for Models 1 and 2."""

    def __init__(self, *, lengthscales: np.ndarray, signal_std_mm: float, noise_std_mm: float) -> None:
        self.lengthscales, self.signal_var, self.noise_var = lengthscales, signal_std_mm ** 2, noise_std_mm ** 2
        self.features: list[np.ndarray] = []
        self.depths: list[float] = []

    def __len__(self) -> int:
        return len(self.depths)

    def _kernel(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        scaled = (a[:, None, :] - b[None, :, :]) / self.lengthscales
        return self.signal_var * np.exp(-0.5 * np.sum(scaled ** 2, axis=-1))

    def add(self, features: np.ndarray, depth_mm: float) -> None:
        self.features.append(features)
        self.depths.append(depth_mm)
        inputs, outputs = np.array(self.features), np.array(self.depths)
        self._mean = outputs.mean()
        gram = self._kernel(inputs, inputs) + self.noise_var * np.eye(len(outputs))
        self._cholesky = np.linalg.cholesky(gram)
        self._alpha = np.linalg.solve(self._cholesky.T, np.linalg.solve(self._cholesky, outputs - self._mean))

    def predict(self, features: np.ndarray) -> tuple[float, float, float]:
        """Mean, std of the latent function and std of a new observation, mm."""
        cross = self._kernel(features[None, :], np.array(self.features))[0]
        v = np.linalg.solve(self._cholesky, cross)
        var_f = max(self.signal_var - float(v @ v), 1e-12)
        return self._mean + float(cross @ self._alpha), math.sqrt(var_f), math.sqrt(var_f + self.noise_var)


def toy_cut(n: int, *, target_mm: float, depth_mm: float, features: np.ndarray, model: ToyGp | None,
            p: ReportParameters, rng: np.random.Generator, truth: bool, evaluation: bool,
            ) -> tuple[dict[str, Any], float]:
    """The columns of cut ``n`` and the depth error the procedure goes on with (E_n or E-hat_n)."""
    cut: dict[str, Any] = {f'target{n}_mm': target_mm, f'features_valid{n}': True, f'added{n}': False,
                           f'predicted{n}': False, f'inspection_valid{n}': None}
    if truth:
        cut[f'true_depth{n}_mm'] = depth_mm
    if evaluation:
        cut[f'evaluation{n}_mm'] = depth_mm + rng.normal(0.0, 0.01)
    inspect = model is None or len(model) < p.initial_dataset_size  # cut 3 has no model
    if model is not None and not inspect:
        predicted_mm, std_f, std_y = model.predict(features)
        inspect = std_f > p.theta_mm(n)
        cut.update({f'predicted{n}': True, f'pred{n}_mm': predicted_mm, f'std_f{n}_mm': std_f,
                    f'std_y{n}_mm': std_y, f'threshold{n}_mm': p.theta_mm(n), f'dataset_size{n}': len(model)})
    if inspect:
        measured_mm = depth_mm + rng.normal(0.0, 0.01)
        cut.update({f'inspected{n}': True, f'inspection_valid{n}': True, f'measured{n}_mm': measured_mm,
                    f'error_estimated{n}': False})
        error_mm = measured_mm - p.nominal_mm(n)
        if model is not None:
            model.add(features, measured_mm)
            cut[f'added{n}'] = True
    else:
        cut.update({f'inspected{n}': False, f'error_estimated{n}': True})
        error_mm = cut[f'pred{n}_mm'] - p.nominal_mm(n)
    cut[f'error{n}_mm'] = error_mm
    return cut, error_mm


def toy_campaign(panels: int, *, seed: int = 7, initial: int = 43, evaluation: bool = True,
                 truth: bool = True) -> tuple[list[dict[str, Any]], ReportParameters]:
    """Rows of a simulated campaign: the two-step procedure with toy models, a tool calibration error
    (paper section 4.3), a per-position robot error and a per-panel change of process conditions."""
    parameters = ReportParameters(initial_dataset_size=initial, wall_time_s=9.5 * 44 * panels, seed=seed,
                                  panels=panels, campaign_id=f'toy-{seed}')
    p, rng = parameters, np.random.default_rng(seed)
    calibration_mm = 0.15
    models = {n: ToyGp(lengthscales=np.array([0.3, 1.0, 1.0, 0.6]), signal_std_mm=0.4, noise_std_mm=0.02)
              for n in (1, 2)}
    rows = []
    for panel in range(1, panels + 1):
        condition = rng.normal(0.0, 0.6)
        for hole in range(1, p.holes_per_panel + 1):
            row_index, column_index = divmod(hole - 1, p.columns)
            x_mm, y_mm = column_index * HOLE_PITCH_MM[0], row_index * HOLE_PITCH_MM[1]
            systematic_mm = 0.04 * math.sin(x_mm / 50.0) + 0.02 * y_mm / 63.0 + 0.03 * condition
            perturbation_mm = rng.normal(0.0, p.sigma_p_mm)
            row: dict[str, Any] = {'panel': panel, 'hole': hole, 'x_mm': x_mm, 'y_mm': y_mm,
                                   'perturbation_mm': perturbation_mm, 'third_cut': False}
            target_mm = p.d1_mm + perturbation_mm
            error_mm = 0.0
            for n in (1, 2, 3):
                if n == 2:
                    target_mm = p.d2_mm - error_mm + perturbation_mm
                elif n == 3:
                    target_mm = target_mm - error_mm
                depth_mm = target_mm + calibration_mm + systematic_mm + rng.normal(0.0, 0.015)
                features = np.array([target_mm, x_mm / 300.0, y_mm / 63.0, condition])
                cut, error_mm = toy_cut(n, target_mm=target_mm, depth_mm=depth_mm, features=features,
                                        model=models.get(n), p=p, rng=rng, truth=truth, evaluation=evaluation)
                row.update(cut)
                if n == 2 and error_mm >= -p.delta_mm:
                    break
                row['third_cut'] = n >= 2
            row['final_error_mm'] = error_mm
            row['final_error_estimated'] = not row[f'inspected{3 if row["third_cut"] else 2}']
            row['verdict'] = ('in_tolerance' if abs(error_mm) <= p.delta_mm else
                              'out_of_tolerance_deep' if error_mm > 0 else 'out_of_tolerance_shallow')
            row['verdict_detail'] = ''
            rows.append(row)
    return rows, parameters


def hand_made_campaign() -> tuple[list[dict[str, Any]], ReportParameters]:
    """Four holes on two panels of 2 x 1 positions whose figures of merit are worked out by hand."""
    parameters = ReportParameters(initial_dataset_size=2, holes_per_panel=2, rows=2, columns=1,
                                  wall_time_s=100.0, panels=2)
    initial = {'predicted1': False, 'inspected1': True, 'inspection_valid1': True, 'added1': True,
               'predicted2': False, 'inspected2': True, 'inspection_valid2': True, 'added2': True}
    rows: list[dict[str, Any]] = [
        {'panel': 1, 'hole': 1, **initial, 'measured1_mm': 2.10, 'true_depth1_mm': 2.11,
         'measured2_mm': 2.74, 'true_depth2_mm': 2.75, 'third_cut': False, 'verdict': 'in_tolerance'},
        {'panel': 1, 'hole': 2, **initial, 'measured1_mm': 1.91, 'true_depth1_mm': 1.90,
         'measured2_mm': 2.93, 'true_depth2_mm': 2.95, 'third_cut': False, 'verdict': 'out_of_tolerance_deep'},
        # Model 1 unsure (inspected, error +0.05 within 1 std_y), Model 2 sure (error -0.08, within 2 std_y).
        {'panel': 2, 'hole': 1,
         'predicted1': True, 'pred1_mm': 2.00, 'std_f1_mm': 0.08, 'std_y1_mm': 0.09, 'inspected1': True,
         'inspection_valid1': True, 'measured1_mm': 2.06, 'added1': True, 'true_depth1_mm': 2.05,
         'predicted2': True, 'pred2_mm': 2.70, 'std_f2_mm': 0.03, 'std_y2_mm': 0.05, 'inspected2': False,
         'added2': False, 'true_depth2_mm': 2.62, 'third_cut': False, 'verdict': 'in_tolerance'},
        # Both sure: Model 1 error -0.10 (within 2 std_y), Model 2 +0.03 (within 1); estimated E2 = -0.24
        # asks for a third cut, measured, whose depth has no truth, only an evaluation measurement.
        {'panel': 2, 'hole': 2,
         'predicted1': True, 'pred1_mm': 2.20, 'std_f1_mm': 0.04, 'std_y1_mm': 0.06, 'inspected1': False,
         'added1': False, 'true_depth1_mm': 2.10,
         'predicted2': True, 'pred2_mm': 2.50, 'std_f2_mm': 0.05, 'std_y2_mm': 0.05, 'inspected2': False,
         'added2': False, 'true_depth2_mm': 2.53,
         'inspected3': True, 'inspection_valid3': True, 'measured3_mm': 2.77, 'evaluation3_mm': 2.76,
         'third_cut': True, 'verdict': 'in_tolerance'},
    ]
    return rows, parameters


def strict_json(text: str) -> Any:
    def refuse(constant: str) -> None:
        raise AssertionError(f'{constant} in JSON')
    return json.loads(text, parse_constant=refuse)


def same_value(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    return type(a) is type(b) and a == b


# --- figures of merit --------------------------------------------------------------------------

def test_holes_with_bad_signals_are_left_out_of_the_reduction_as_the_paper_did() -> None:
    rows, parameters = hand_made_campaign()
    rows[3] = {**rows[3], 'features_valid2': False}
    s = summarize(rows, dataclasses.replace(parameters, protocol='paper'))
    assert (s['holes'], s['holes_usable'], s['holes_bad_signals'], s['protocol']) == (4, 3, 1, 'paper')
    usable_inspections = s['inspections_usable_model1']
    assert s['reduction_pct_model1'] == pytest.approx(100.0 * (3 - usable_inspections) / 3)
    assert s['reduction_pct_all_holes_model1'] == 25.0
    assert 'protocol' in summary_text(s) and 'paper' in summary_text(s)


def test_inspections_per_panel_the_drifted_panel_and_the_error_by_std_half() -> None:
    parameters = ReportParameters(initial_dataset_size=1, holes_per_panel=2, rows=2, columns=1, panels=4)
    second = {'predicted2': False, 'inspected2': True, 'inspection_valid2': True, 'true_depth2_mm': 2.74,
              'third_cut': False, 'verdict': 'in_tolerance'}

    def hole(panel: int, number: int, std_y: float, error: float, inspected: bool) -> dict[str, Any]:
        return {'panel': panel, 'hole': number, 'predicted1': True, 'pred1_mm': 2.0, 'std_f1_mm': std_y / 2,
                'std_y1_mm': std_y, 'inspected1': inspected, 'inspection_valid1': True if inspected else None,
                'true_depth1_mm': 2.0 + error, **second}

    rows = [hole(2, 1, 0.09, 0.0, True), hole(2, 2, 0.04, 0.02, False),
            hole(3, 1, 0.05, -0.03, False), hole(3, 2, 0.07, 0.20, False),
            hole(4, 1, 0.06, 0.05, False), hole(5, 1, 0.08, 0.0, True), hole(5, 2, 0.08, 0.0, True)]
    s = summarize(rows, parameters)
    assert s['inspections_after_initial_per_panel_model1'] == {'2': 1, '3': 0, '4': 0, '5': 2}
    # Panel 5 asked for 2 of 2, panels 2-4 for 1 of 5.
    assert s['drifted_panel_inspection_ratio_model1'] == pytest.approx(5.0)
    # Not inspected, by std_y: 0.04 (0.02), 0.05 (0.03) | 0.06 (0.05), 0.07 (0.20).
    assert s['mean_abs_error_noninspected_by_std_half_mm_model1'] == pytest.approx([0.025, 0.125])
    assert s['coverage_2std_y_noninspected_pct_model1'] == pytest.approx(75.0)
    # Were the four non-inspected errors N(0, std_y^2): P(some |e| > 0.2 mm) = 1 - prod(1 - P(|z| > 0.2 / std_y)),
    # 5.7e-7, 6.3e-5, 8.6e-4 and 4.27e-3 for std_y 0.04, 0.05, 0.06, 0.07: 0.519 %.
    assert s['chance_beyond_paper_range_noninspected_pct_model1'] == pytest.approx(0.519, abs=1e-3)
    assert s['coverage_2std_y_pct_model1'] == pytest.approx(100.0 * 6 / 7, abs=1e-3)  # rounded to 1e-3 %


def test_hand_made_campaign_gives_the_figures_worked_out_by_hand() -> None:
    rows, parameters = hand_made_campaign()
    s = summarize(rows, parameters)
    assert s['holes'] == 4 and s['panels'] == 2 and s['wall_time_per_hole_s'] == 25.0
    assert (s['inspections_model1'], s['inspections_initial_model1'], s['inspections_predicted_model1']) == (3, 2, 1)
    assert (s['inspections_model2'], s['inspections_initial_model2'], s['inspections_predicted_model2']) == (2, 2, 0)
    assert s['reduction_pct_model1'] == 25.0 and s['reduction_pct_model2'] == 50.0
    assert s['final_dataset_model1'] == 3 and s['final_dataset_model2'] == 2
    assert s['predictions_model1'] == 2 and s['predictions_model2'] == 2
    # Errors are reference - prediction, rounded to 1e-6 mm in the summary.
    assert s['max_abs_error_noninspected_mm_model1'] == pytest.approx(0.10, abs=1e-6)
    assert s['error_range_noninspected_mm_model1'] == pytest.approx([-0.10, -0.10], abs=1e-6)
    assert s['error_range_inspected_mm_model1'] == pytest.approx([0.05, 0.05], abs=1e-6)
    assert s['max_abs_error_noninspected_mm_model2'] == pytest.approx(0.08, abs=1e-6)
    assert s['error_range_noninspected_mm_model2'] == pytest.approx([-0.08, 0.03], abs=1e-6)
    assert s['error_range_inspected_mm_model2'] is None
    assert s['noninspected_beyond_delta_model1'] == 0
    for m in (1, 2):
        assert (s[f'coverage_1std_y_pct_model{m}'], s[f'coverage_2std_y_pct_model{m}']) == (50.0, 100.0)
        assert s[f'reference_source_model{m}'] == 'truth'
    # Final depths 2.75, 2.95 (0.21 over), 2.62 and the third cut's 2.76 (evaluation).
    assert (s['final_in_tol'], s['final_depths'], s['final_in_tol_pct']) == (3, 4, 75.0)
    assert s['final_depth_source'] == 'truth+evaluation'
    assert s['final_depth_sources'] == {'truth': 3, 'evaluation': 1}
    assert s['final_depth_range_mm'] == pytest.approx([2.62, 2.95], abs=1e-6)
    assert (s['third_cuts'], s['inspections_cut3'], s['manual_inspections'], s['faults']) == (1, 1, 0, 0)
    # Position 1 (top row): Model 1 inspected it on both panels, Model 2 on panel 1 only.
    assert s['heatmap_model1'] == [[2], [1]] and s['heatmap_model2'] == [[1], [1]]
    assert (s['inspections_top_half'], s['inspections_bottom_half']) == (3, 2)
    assert s['verdicts'] == {'in_tolerance': 3, 'out_of_tolerance_deep': 1}
    assert s['paper_reduction_pct_model1'] == 49.3 and s['paper_final_dataset_model2'] == 134
    strict_json(json.dumps(s, allow_nan=False))


def test_fault_rows_are_counted_and_listed_but_left_out_of_depth_statistics() -> None:
    rows, parameters = hand_made_campaign()
    rows.append({'panel': 3, 'hole': 1, 'predicted1': True, 'pred1_mm': 2.0, 'std_f1_mm': 0.01,
                 'std_y1_mm': 0.02, 'inspected1': False, 'true_depth1_mm': 3.0, 'true_depth2_mm': 1.0,
                 'verdict': 'fault', 'verdict_detail': 'spindle stalled in cut 2'})
    rows.append({'panel': 3, 'hole': 2, 'inspected1': True, 'verdict': 'aborted'})
    s = summarize(rows, parameters)
    assert (s['holes'], s['holes_evaluated'], s['faults'], s['aborted']) == (6, 4, 1, 1)
    assert s['inspections_model1'] == 4  # the aborted hole's inspection was paid for
    assert s['reduction_pct_all_holes_model1'] == pytest.approx(100 * (1 - 4 / 6), abs=1e-3)
    # Over the usable holes (as the paper counts): the faulted and aborted ones are not.
    assert s['holes_usable'] == 4 and s['reduction_pct_model1'] == pytest.approx(100 * (1 - 3 / 4), abs=1e-3)
    assert s['max_abs_error_noninspected_mm_model1'] == pytest.approx(0.10, abs=1e-6)  # not the fault's 1.0
    assert (s['final_in_tol'], s['final_depths']) == (3, 4)
    assert s['excluded_holes'] == [
        {'index': 5, 'panel': 3, 'hole': 1, 'verdict': 'fault', 'verdict_detail': 'spindle stalled in cut 2'},
        {'index': 6, 'panel': 3, 'hole': 2, 'verdict': 'aborted', 'verdict_detail': ''}]


def test_rows_as_strings_give_the_same_summary_as_typed_rows(tmp_path: pathlib.Path) -> None:
    rows, parameters = hand_made_campaign()
    as_strings = [{c: report.format_value(c, row.get(c)) for c in HOLE_COLUMNS} for row in rows]
    assert summarize(as_strings, parameters) == summarize(rows, parameters)
    write_holes_csv(tmp_path / 'holes.csv', rows)
    assert summarize(read_holes_csv(tmp_path / 'holes.csv'), parameters) == summarize(rows, parameters)


def test_toy_campaign_figures_are_consistent() -> None:
    rows, parameters = toy_campaign(3)
    s = summarize(rows, parameters)
    assert s['holes'] == 132 and s['panels'] == 3
    for m in (1, 2):
        # The initial phase inspects the first 43 cuts of each model; then the model decides.
        assert s[f'inspections_initial_model{m}'] == 43
        assert s[f'inspections_model{m}'] == 43 + s[f'inspections_predicted_model{m}']
        assert 0 < s[f'inspections_predicted_model{m}'] < s[f'predictions_model{m}']
        assert s[f'final_dataset_model{m}'] == s[f'inspections_model{m}']
        assert s[f'reduction_pct_model{m}'] == pytest.approx(100 * (1 - s[f'inspections_model{m}'] / 132), abs=1e-3)
        assert sum(map(sum, s[f'heatmap_model{m}'])) == s[f'inspections_model{m}']
        # A confident toy model is right to within a few of its noise std (0.02 mm).
        assert s[f'max_abs_error_noninspected_mm_model{m}'] < 0.15
        low, high = s[f'error_range_noninspected_mm_model{m}']
        assert low <= high and max(-low, high) == s[f'max_abs_error_noninspected_mm_model{m}']
    assert s['final_depth_source'] == 'truth' and s['final_in_tol_pct'] >= 95.0


# --- holes.csv ---------------------------------------------------------------------------------

def test_holes_csv_round_trip_keeps_every_value_and_type(tmp_path: pathlib.Path) -> None:
    rows, _ = toy_campaign(1, initial=30)
    path = tmp_path / 'holes.csv'
    write_holes_csv(path, rows)
    header = path.read_text().splitlines()[0]
    assert header == ','.join(HOLE_COLUMNS)
    back = read_holes_csv(path)
    assert len(back) == len(rows)
    expected = report.normalize_rows(rows)
    for original, read in zip(expected, back, strict=True):
        assert set(read) == set(HOLE_COLUMNS)
        for column in HOLE_COLUMNS:
            assert same_value(original[column], read[column]), (column, original[column], read[column])
    first = back[0]
    assert type(first['panel']) is int and type(first['dataset_size1']) is type(None)
    assert first['inspected1'] is True and first['predicted1'] is False
    assert math.isnan(first['pred1_mm']) and first['inspected3'] is None and first['verdict'] == 'in_tolerance'
    predicted = next(r for r in back if r['predicted1'])
    assert isinstance(predicted['std_f1_mm'], float) and isinstance(predicted['dataset_size1'], int)


def test_holes_csv_refuses_overwrite_unknown_columns_and_bad_values(tmp_path: pathlib.Path) -> None:
    path = tmp_path / 'holes.csv'
    write_holes_csv(path, [{'panel': 1, 'hole': 1}])
    with pytest.raises(ReportError, match='never overwritten'):
        write_holes_csv(path, [])
    write_holes_csv(path, [{'panel': 1, 'hole': 2}], overwrite=True)
    assert read_holes_csv(path)[0]['hole'] == 2
    with pytest.raises(ReportError, match=r'not in holes\.csv: pred_1'):
        write_holes_csv(tmp_path / 'other.csv', [{'pred_1': 2.0}])
    path.write_text(path.read_text().replace('\n1,2,', '\n1,two,'))
    with pytest.raises(ReportError, match=r'holes\.csv:2: column hole: .two. is not a int'):
        read_holes_csv(path)
    (tmp_path / 'short.csv').write_text('panel,hole\n1,1\n')
    with pytest.raises(ReportError, match='missing columns: x_mm'):
        read_holes_csv(tmp_path / 'short.csv')


# --- the written report ------------------------------------------------------------------------

def check_written_report(run_dir: pathlib.Path, summary: dict[str, Any]) -> None:
    for name in FIGURE_FILES:
        data = (run_dir / name).read_bytes()
        assert data.startswith(PNG_SIGNATURE) and len(data) > 8000, (name, len(data))
    page = (run_dir / 'report.html').read_text()
    for name in FIGURE_FILES:
        assert f'<img src="{name}"' in page
    assert strict_json((run_dir / 'summary.json').read_text()) == summary
    assert not list(run_dir.glob('*.tmp'))


def test_write_report_writes_every_figure_the_page_and_the_summary(tmp_path: pathlib.Path) -> None:
    rows, parameters = toy_campaign(3)
    summary = write_report(tmp_path / 'run', rows, parameters)
    check_written_report(tmp_path / 'run', summary)
    page = (tmp_path / 'run' / 'report.html').read_text()
    assert 'Fig. 9' in page and '49.3 %' in page and 'toy-7' in page


def no_predictions() -> tuple[list[dict[str, Any]], ReportParameters]:
    rows, parameters = toy_campaign(1)
    return rows[:10], parameters  # inside the initial phase of 43


def no_truth_no_evaluation() -> tuple[list[dict[str, Any]], ReportParameters]:
    return toy_campaign(1, initial=20, truth=False, evaluation=False)


def evaluation_only() -> tuple[list[dict[str, Any]], ReportParameters]:
    return toy_campaign(1, initial=20, truth=False)


def with_faults_and_nans() -> tuple[list[dict[str, Any]], ReportParameters]:
    rows, parameters = toy_campaign(1, initial=20)
    rows[25].update({'verdict': 'fault', 'verdict_detail': 'camera timeout', 'true_depth2_mm': math.nan})
    rows[30].update({'verdict': 'aborted', 'pred1_mm': math.nan, 'std_f1_mm': math.inf})
    rows[35].update({'true_depth1_mm': math.nan, 'std_y2_mm': math.nan, 'hole': None, 'panel': None})
    return rows, parameters


def empty_campaign() -> tuple[list[dict[str, Any]], ReportParameters]:
    return [], ReportParameters()


# (campaign, whether to draw it too: the figures' empty paths are covered by no predictions and no holes)
@pytest.mark.parametrize(('campaign', 'draw'), [
    (no_predictions, True), (no_truth_no_evaluation, True), (evaluation_only, False),
    (with_faults_and_nans, True), (empty_campaign, True)])
def test_edge_cases_give_finite_json_with_nulls(tmp_path: pathlib.Path, campaign: Any, draw: bool) -> None:
    rows, parameters = campaign()
    if draw:
        summary = write_report(tmp_path, rows, parameters)
        check_written_report(tmp_path, summary)
    else:
        summary = strict_json(json.dumps(summarize(rows, parameters), allow_nan=False))
    assert summary['holes'] == len(rows)
    if campaign is no_predictions:
        assert summary['predictions_model1'] == summary['predictions_model2'] == 0
        assert summary['reduction_pct_model1'] == 0.0
        assert summary['max_abs_error_noninspected_mm_model1'] is None
        assert summary['error_range_noninspected_mm_model2'] is None
        assert summary['coverage_1std_y_pct_model1'] is None
    if campaign is no_truth_no_evaluation:
        assert summary['final_in_tol_pct'] is None and summary['final_depth_source'] is None
        assert summary['max_abs_error_noninspected_mm_model1'] is None
        assert summary['predictions_model1'] > 0
    if campaign is evaluation_only:
        assert summary['final_depth_source'] == 'evaluation' and summary['final_in_tol_pct'] is not None
        assert summary['reference_source_model1'] == 'evaluation'
    if campaign is with_faults_and_nans:
        assert (summary['faults'], summary['aborted']) == (1, 1)
        assert [h['index'] for h in summary['excluded_holes']] == [26, 31]
        assert summary['heatmap_unplaced_model1'] == int(rows[35]['inspected1'])
    if campaign is empty_campaign:
        assert summary['reduction_pct_model1'] is None and summary['final_in_tol_pct'] is None
    assert 'n/a' in summary_text(summary)


def test_report_main_reads_the_run_directory_and_prints_the_table(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows, parameters = toy_campaign(2, initial=43)
    write_holes_csv(tmp_path / 'holes.csv', rows)
    report.write_run_json(tmp_path / 'run.json', parameters)
    assert report.report_main([str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'reduction of inspections (usable holes), Model 1' in out and '49.3 %' in out and '55.9 %' in out
    summary = strict_json((tmp_path / 'summary.json').read_text())
    run_json = json.loads((tmp_path / 'run.json').read_text())
    assert summary['parameters'] == {k: v for k, v in run_json.items() if k not in TIME_ACCOUNTS}
    assert all(summary[k] == run_json[k] for k in TIME_ACCOUNTS)  # the time accounts stand on their own
    assert summary['wall_time_s'] == parameters.wall_time_s
    check_written_report(tmp_path, summary)


def test_report_main_names_a_missing_or_malformed_input_with_exit_2(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert report.report_main([str(tmp_path)]) == 2
    assert 'no holes.csv' in capsys.readouterr().err
    write_holes_csv(tmp_path / 'holes.csv', [])
    (tmp_path / 'run.json').write_text('{"d2_mm": "deep"}')
    assert report.report_main([str(tmp_path)]) == 2
    assert 'd2_mm must be float' in capsys.readouterr().err
    assert not (tmp_path / 'summary.json').exists()


@pytest.mark.parametrize(('layout', 'message'), [
    pytest.param({}, r'nowhere: no such run folder', id='no folder'),
    pytest.param({'run.json': '{}'}, r'run: no holes\.csv', id='no holes.csv'),
    pytest.param({'holes.csv/': ''}, r'holes\.csv: not a file', id='holes.csv a folder'),
])
def test_report_main_says_whether_the_folder_or_its_holes_csv_is_missing(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str], layout: dict[str, str], message: str) -> None:
    run_dir = tmp_path / ('run' if layout else 'nowhere')
    for name, text in layout.items():
        (run_dir / name).parent.mkdir(parents=True, exist_ok=True)
        if name.endswith('/'):
            (run_dir / name).mkdir()
        else:
            (run_dir / name).write_text(text)
    assert report.report_main([str(run_dir)]) == 2
    assert re.search(message, capsys.readouterr().err)
    assert run_dir.exists() == bool(layout)  # a missing folder is not made


def truncated(text: bytes) -> bytes:
    return text[:-40]  # a copy cut short inside the last row


def with_a_row_twice(text: bytes) -> bytes:
    lines = text.split(b'\r\n')
    return b'\r\n'.join([*lines[:3], lines[2], *lines[3:]])


def with_an_extra_field(text: bytes) -> bytes:
    lines = text.split(b'\r\n')
    lines[3] += b',extra'
    return b'\r\n'.join(lines)


# (damage to a good holes.csv of 44 rows, and the error it gets)
@pytest.mark.parametrize(('damage', 'message'), [
    pytest.param(lambda text: b'', r'holes\.csv: no header line', id='empty'),
    pytest.param(truncated, r'holes\.csv:45: \d+ of 58 fields \(truncated\?\)', id='truncated'),
    pytest.param(with_an_extra_field, r'holes\.csv:4: 59 of 58 fields$', id='extra field'),
    pytest.param(with_a_row_twice, r'holes\.csv:4: panel 1 hole 2 again \(first on line 3\)$', id='a hole twice'),
    pytest.param(lambda text: PNG_SIGNATURE + text, r'holes\.csv: cannot read: .utf-8. codec', id='binary'),
    # A stray quote runs to the end of the file: one field, beyond the csv module's limit.
    pytest.param(lambda text: text + b'"' + b'x' * 200_000, r'holes\.csv: cannot read: field larger',
                 id='runaway quote'),
])
def test_a_damaged_holes_csv_is_refused_in_one_line_and_the_report_is_kept(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str], damage: Any, message: str) -> None:
    rows, _ = toy_campaign(1, initial=20)
    holes = tmp_path / 'holes.csv'
    write_holes_csv(holes, rows)
    holes.write_bytes(damage(holes.read_bytes()))
    (tmp_path / 'summary.json').write_text('{"holes": 44}')  # the report of the good file
    for studies in ([], ['--studies']):  # the studies wait for readable inputs too
        assert report.report_main([str(tmp_path), *studies]) == 2
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and re.search(message, err.strip()), err
    assert (tmp_path / 'summary.json').read_text() == '{"holes": 44}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['holes.csv', 'summary.json']


def test_studies_need_a_bag_and_appear_in_the_report_when_written(
        tmp_path: pathlib.Path, capsys: pytest.CaptureFixture[str]) -> None:
    rows, _ = toy_campaign(1, initial=10)
    write_holes_csv(tmp_path / 'holes.csv', rows)
    assert report.report_main([str(tmp_path), '--studies']) == 2
    assert 'no bag/ to study' in capsys.readouterr().err
    assert not (tmp_path / 'report.html').exists()  # refused before anything was written
    (tmp_path / 'studies').mkdir()
    (tmp_path / 'studies' / 'redecide.csv').write_text(
        'label,policy,inspections_model1,inspections_model2\nactive theta 0.01/0.01 initial 43 fs 20,active,82,177\n')
    assert report.report_main([str(tmp_path)]) == 0
    html = (tmp_path / 'report.html').read_text()
    assert 'Studies: the same campaign redecided offline' in html
    assert '<td>active theta 0.01/0.01 initial 43 fs 20</td><td>82</td><td>177</td>' in html


def test_report_parameters_from_run_json() -> None:
    parameters = ReportParameters.from_mapping(
        {'d2_mm': 3, 'seed': None, 'panels': 7, 'wall_time_s': 12.5, 'campaign_id': 'c1', 'written_by': 'x'})
    assert parameters.d2_mm == 3.0 and isinstance(parameters.d2_mm, float)
    assert (parameters.seed, parameters.panels, parameters.wall_time_s) == (None, 7, 12.5)
    with pytest.raises(ReportError, match='panels must be int'):
        ReportParameters.from_mapping({'panels': 7.5})
    with pytest.raises(ReportError, match='rows, columns'):
        ReportParameters(rows=0)


@pytest.mark.parametrize(('text', 'message'), [
    ('{"theta1_mm": NaN}', 'theta1_mm must be finite, got nan'),
    ('{"theta2_mm": Infinity}', 'theta2_mm must be finite, got inf'),
    ('{"delta_mm": NaN}', 'delta_mm must be finite'),
    ('{"holes_per_panel": 0}', 'holes_per_panel must be >= 1'),
], ids=['theta1 NaN', 'theta2 inf', 'delta NaN', 'holes_per_panel 0'])
def test_run_json_values_out_of_range_are_refused_naming_the_file(
        tmp_path: pathlib.Path, text: str, message: str) -> None:
    path = tmp_path / 'run.json'
    path.write_text(text)
    with pytest.raises(ReportError, match=f'^{re.escape(str(path))}: .*{message}'):
        report.read_run_json(path)


def test_summary_text_sets_ours_beside_the_papers() -> None:
    rows, parameters = hand_made_campaign()
    text = summary_text(summarize(rows, parameters))
    line = next(t for t in text.splitlines() if t.startswith('reduction of inspections (usable holes), Model 2'))
    assert '50.0 %' in line and '55.9 %' in line
    line = next(t for t in text.splitlines() if t.startswith('final depths within'))
    assert '75.0 %' in line and '3/4' in line
    assert '[-0.080, 0.030] mm' in text and '[-0.15, 0.15] mm' in text and '100 s (25.0 s/hole)' in text


def test_a_full_campaign_of_308_holes_is_reported_within_seconds(tmp_path: pathlib.Path) -> None:
    rows, parameters = toy_campaign(7)
    write_holes_csv(tmp_path / 'holes.csv', rows)
    # CPU time of this process, so that other work on the machine does not fail the test.
    start = time.process_time()
    summary = write_report(tmp_path, read_holes_csv(tmp_path / 'holes.csv'), parameters)
    elapsed_s = time.process_time() - start
    assert summary['holes'] == 308
    assert elapsed_s < 6.0, f'report of 308 holes took {elapsed_s:.2f} s of CPU (target about 3 s)'


def test_where_the_time_goes_per_step_and_per_process(tmp_path: pathlib.Path) -> None:
    rows, parameters = toy_campaign(1)
    parameters = dataclasses.replace(parameters, wall_time_s=100.0, node_cpu_s={'gpr': 12.0, 'daq': 30.0},
                                     step_wall_s={'cut': 8.8, 'pivot': 17.6}, step_calls={'cut': 88, 'pivot': 176})
    summary = write_report(tmp_path / 'run', rows, parameters)
    assert list(summary['node_cpu_s']) == ['daq', 'gpr'] and list(summary['step_wall_s']) == ['pivot', 'cut']
    steps, nodes = time_rows(summary)
    assert steps[0] == ('pivot', 176, 17.6, pytest.approx(1000 * 17.6 / summary['holes']))
    assert nodes == [('daq', 30.0, 30.0), ('gpr', 12.0, 12.0)]
    page = (tmp_path / 'run' / 'report.html').read_text()
    assert 'Where the time goes' in page and '<td>pivot</td><td>176</td>' in page and '30.0 %' in page
    assert 'node_cpu_s' not in summary['parameters']
    again = ReportParameters.from_mapping(json.loads(json.dumps(dataclasses.asdict(parameters))))
    assert again.node_cpu_s == {'gpr': 12.0, 'daq': 30.0} and again.step_calls['cut'] == 88.0
    with pytest.raises(ReportError, match='node_cpu_s must map names to numbers'):
        ReportParameters.from_mapping({'node_cpu_s': {'gpr': 'much'}})
