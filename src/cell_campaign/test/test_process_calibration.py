"""The default scenario is as hard as the paper's process: its statistics, on 308 simulated holes.

No ROS: the process model, the signal synthesis and the feature extractor in one process
(cell_campaign.process_study), 15 s; the camera on 40 rendered images, 4 s. The targets are those
of the paper (section 4.3, Fig. 6, the gauge's +-0.05 mm) or implied by its results (some 0.04 to
0.06 mm of depth variation per cut that the signals cannot explain).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cell_campaign.process_study import SimulatedHole, camera_errors, process_statistics, simulate_campaign
from cell_sim.scenario import Scenario, default_scenario_path, load_scenario


@pytest.fixture(scope='module')
def scenario() -> Scenario:
    return load_scenario(overrides={'seed': 0})  # as `make run` (cell run --seed 0)


@pytest.fixture(scope='module')
def holes(scenario: Scenario) -> list[SimulatedHole]:
    return simulate_campaign(scenario)


@pytest.fixture(scope='module')
def stats(holes: list[SimulatedHole]) -> dict[str, Any]:
    return process_statistics(holes)


def test_a_paper_sized_campaign_with_a_few_bad_signals(stats: dict[str, Any]) -> None:
    assert stats['holes'] == 308
    assert 300 <= stats['holes_usable'] < 308  # the paper: 304 of 308


def test_most_first_cuts_are_deeper_than_d1(stats: dict[str, Any]) -> None:
    assert 0.6 <= stats['first_cut_frac_deeper_than_d1'] <= 0.9


def test_final_depths_are_within_tolerance_with_the_papers_spread(stats: dict[str, Any]) -> None:
    assert stats['final_frac_in_tolerance'] == 1.0
    assert 0.04 <= stats['final_error_std_mm'] <= 0.06


def test_the_camera_errs_as_a_gauge_of_plus_minus_0_05_mm(scenario: Scenario, holes: list[SimulatedHole],
                                                        stats: dict[str, Any]) -> None:
    errors = camera_errors(scenario, holes, 40)
    assert np.all(np.isfinite(errors))  # every image measured
    assert 0.015 <= float(np.sqrt(np.mean(errors**2))) <= 0.025
    # The stand-in reading that corrects cut 2 in the study is what the camera reads.
    assert 0.015 <= stats['gauge_error_rms_mm'] <= 0.025


@pytest.mark.parametrize('cut', [1, 2])
def test_the_signals_cannot_explain_every_error(stats: dict[str, Any], cut: int) -> None:
    # Cross-validated (panel 1 -> panels 2-4), the best ridge penalty's: at least 0.03 mm left.
    assert stats[f'unexplained_mm_cut{cut}'] >= 0.03
    # No feature is a sensor of the depth error by itself.
    assert stats[f'max_abs_r_cut{cut}'] < 0.9, stats[f'max_r_feature_cut{cut}']


def test_the_drifted_batch_shows_in_the_signals(stats: dict[str, Any]) -> None:
    assert stats['drift_sigmas_ae_rms.td.mean'] >= 2.0


def test_the_easy_scenario_is_the_earlier_nearly_deterministic_process() -> None:
    easy = load_scenario(default_scenario_path().parent / 'scenario_easy.yaml')
    stats = process_statistics(simulate_campaign(easy, panels=4))
    # A camera as good as the truth, half the final spread, and one feature (where cutting
    # starts) that tells most of a first cut's error.
    assert stats['gauge_error_rms_mm'] < 0.001
    assert stats['final_error_std_mm'] < 0.03
    assert stats['max_abs_r_cut1'] > 0.8 and stats['max_r_feature_cut1'] in ('cut_start_stroke_mm', 'cut_start_s')
