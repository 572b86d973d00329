"""The process model's statistics, with perfect measurements and the paper's two-step correction."""

from __future__ import annotations

import numpy as np
import pytest

from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import load_scenario

D1, D2, SIGMA_P, TOLERANCE = 2.0, 2.74, 0.25, 0.2


def two_step_campaign(seed: int) -> dict[str, np.ndarray]:
    """Every hole of the default campaign, corrected with perfect measurements (paper eqs. 1-8)."""
    scenario = load_scenario(overrides={'seed': seed})
    world = CellWorld(ProcessModel(scenario))
    rng = np.random.default_rng(seed)
    first, final = [], []
    for panel in range(1, scenario.layout.panels + 1):
        for hole in range(1, scenario.layout.holes_per_panel + 1):
            perturbation = rng.normal(0.0, SIGMA_P)
            cut1 = world.cut(panel, hole, D1 + perturbation)
            error1 = cut1.depth_mm - D1
            cut2 = world.cut(panel, hole, D2 - error1 + perturbation)
            first.append(error1 - perturbation)
            final.append(cut2.depth_mm - D2)
    return {'first': np.array(first), 'final': np.array(final)}


@pytest.mark.parametrize('seed', [2022, 7])
def test_two_step_correction_removes_the_systematic_error(seed: int) -> None:
    errors = two_step_campaign(seed)
    # First cuts: the calibration offset makes them deeper than their target, less the spring-back.
    budget = load_scenario().errors
    assert errors['first'].mean() > 0.05
    assert errors['first'].mean() == pytest.approx(budget.calibration_offset_mm - budget.springback_mean_mm, abs=0.04)
    # Final depths: the systematic part is gone (paper eq. 8), spread well inside +-0.2 mm.
    assert abs(errors['final'].mean()) < 0.02
    assert errors['final'].std() < 0.05
    assert np.mean(np.abs(errors['final']) <= TOLERANCE) >= 0.98


def test_most_first_cuts_exceed_d1() -> None:
    scenario = load_scenario()
    world = CellWorld(ProcessModel(scenario))
    rng = np.random.default_rng(1)
    depths = [world.cut(p, h, D1 + rng.normal(0, SIGMA_P)).depth_mm for p in range(1, 8) for h in range(1, 45)]
    assert 0.6 < np.mean(np.array(depths) > D1) < 0.95


def test_draws_do_not_depend_on_the_order_of_the_holes() -> None:
    model = ProcessModel(load_scenario())
    forward = [model.cut(model.site(1, h), 1, 2.0, engage_depth_mm=0.0).depth_mm for h in range(1, 45)]
    backward = [model.cut(model.site(1, h), 1, 2.0, engage_depth_mm=0.0).depth_mm for h in range(44, 0, -1)]
    assert forward == backward[::-1]


def test_pose_effects_are_smooth_and_tie_the_mode_to_the_deflection() -> None:
    model = ProcessModel(load_scenario())
    effects = [model.pose_effects(model.site(1, h)) for h in range(1, 45)]
    deflections = np.array([e.deflection_mm for e in effects]).reshape(4, 11)
    # Neighbouring holes differ by a small fraction of the range over the panel.
    assert np.max(np.abs(np.diff(deflections, axis=1))) < 0.3 * np.ptp(deflections)
    assert np.ptp(deflections) > 0.03
    ratio = np.array([e.compliance_ratio for e in effects])
    frequency = np.array([e.mode_frequency_hz for e in effects])
    # A more compliant pose deflects more and rings lower: the signals carry B_i.
    assert np.corrcoef(ratio, deflections.ravel())[0, 1] > 0.99
    assert np.corrcoef(ratio, frequency)[0, 1] < -0.99


def test_the_two_cuts_of_a_hole_share_b_and_differ_in_load() -> None:
    world = CellWorld(ProcessModel(load_scenario()))
    first = world.cut(2, 10, 2.0)
    second = world.cut(2, 10, 2.6)
    assert first.systematic_mm == second.systematic_mm
    assert second.load_mm < first.load_mm < 0  # more thrust at the deeper target pushes back more
    assert second.engage_depth_mm == first.depth_mm
    assert first.reclamp_mm == 0.0 and second.reclamp_mm != 0.0


def test_a_target_above_the_cone_cuts_air() -> None:
    world = CellWorld(ProcessModel(load_scenario()))
    first = world.cut(1, 1, 2.5)
    again = world.cut(1, 1, 1.0)
    assert again.depth_mm == first.depth_mm


def test_panel_conditions_change_the_panel() -> None:
    model = ProcessModel(load_scenario())
    normal = model.cut(model.site(4, 3), 1, 2.0, engage_depth_mm=0.0)
    batch = model.cut(model.site(5, 3), 1, 2.0, engage_depth_mm=0.0)
    assert batch.ae_factor > normal.ae_factor
    assert batch.energy_factor > 1.1 > normal.energy_factor


def test_the_laminates_stiffness_is_seen_in_the_energy_and_sets_the_spring_back() -> None:
    scenario = load_scenario()
    model = ProcessModel(scenario)
    cuts = [model.cut(model.site(p, h), 1, 2.0, engage_depth_mm=0.0) for p in (2, 3, 4) for h in range(1, 45)]
    energy = np.array([c.energy_factor for c in cuts])
    ae = np.array([c.ae_factor for c in cuts])
    springback = np.array([c.springback_mm for c in cuts])
    # One stiffness drives the energy, the AE and part of the spring-back; the rest is unseen.
    assert np.corrcoef(energy, ae)[0, 1] > 0.95
    assert 0.6 < np.corrcoef(energy, springback)[0, 1] < 0.95
    assert energy.std() == pytest.approx(scenario.errors.stiffness_std, rel=0.25)
    # The laminate is the hole's: a second cut sees the same stiffness.
    first = model.cut(model.site(3, 7), 1, 2.0, engage_depth_mm=0.0)
    second = model.cut(model.site(3, 7), 2, 2.74, engage_depth_mm=first.depth_mm)
    assert second.ae_factor == first.ae_factor
    # Nothing of it without a stiffness spread (the previous scenario's uniform laminate).
    uniform = ProcessModel(load_scenario(overrides={'errors': {'stiffness_std': 0.0}}))
    assert {uniform.cut(uniform.site(2, h), 1, 2.0, engage_depth_mm=0.0).ae_factor for h in range(1, 10)} == {1.0}


def test_the_drifted_batch_is_stiffer_and_springs_back_more() -> None:
    model = ProcessModel(load_scenario())
    def mean_springback(panel: int) -> float:
        return float(np.mean([model.cut(model.site(panel, h), 1, 2.0, engage_depth_mm=0.0).springback_mm
                              for h in range(1, 45)]))
    assert mean_springback(5) > mean_springback(4) + 0.04


def test_material_batches_give_each_panel_a_stiffness_of_its_own_and_change_nothing_else() -> None:
    batches = ProcessModel(load_scenario(overrides={'errors': {'panel_stiffness_std': 0.05}}))
    plain = ProcessModel(load_scenario())
    def cuts(model: ProcessModel, panel: int) -> list[CutOutcome]:
        return [model.cut(model.site(panel, h), 1, 2.0, engage_depth_mm=0.0) for h in range(1, 45)]
    # AE = batch factor x (1 + stiffness): a panel's batch adds one shift to every hole's stiffness.
    shifts = [np.mean([b.ae_factor - a.ae_factor for a, b in zip(cuts(plain, p), cuts(batches, p), strict=True)])
              for p in range(1, 8)]
    assert 0.02 < np.std(shifts) < 0.1
    for panel in (1, 4):
        for a, b in zip(cuts(plain, panel), cuts(batches, panel), strict=True):
            # The same panel shift for every hole of a panel; every draw but the stiffness's the same.
            assert b.ae_factor - a.ae_factor == pytest.approx(shifts[panel - 1], abs=1e-9)
            assert (b.random_mm, b.systematic_mm, b.signal_seed) == (a.random_mm, a.systematic_mm, a.signal_seed)


def test_an_off_nominal_laminate_cuts_less_predictably_when_the_scenario_says_so() -> None:
    spread = ProcessModel(load_scenario(overrides={'errors': {'random_spread_per_stiffness': 10.0}}))
    plain = ProcessModel(load_scenario())
    for panel, hole in ((2, 3), (4, 17), (5, 40)):
        a = plain.cut(plain.site(panel, hole), 1, 2.0, engage_depth_mm=0.0)
        b = spread.cut(spread.site(panel, hole), 1, 2.0, engage_depth_mm=0.0)
        # The same draw, scaled by 1 + 10 |stiffness| (the stiffness is seen as the AE's factor).
        stiffness = a.ae_factor / plain.scenario.condition(panel).ae_factor - 1.0
        assert b.random_mm == pytest.approx(a.random_mm * (1.0 + 10.0 * abs(stiffness)), rel=1e-9)
        assert (b.ae_factor, b.systematic_mm, b.contact_stroke_mm) == (a.ae_factor, a.systematic_mm,
                                                                       a.contact_stroke_mm)


def test_local_defects_scatter_the_depth_and_show_in_the_energy_and_the_ae() -> None:
    defects = ProcessModel(load_scenario(overrides={'errors': {
        'defect_fraction': 0.2, 'defect_depth_std_mm': 0.08, 'defect_energy': 0.4, 'defect_ae': 2.0}}))
    plain = ProcessModel(load_scenario())
    severities = [defects.defect_severity(defects.site(p, h)) for p in range(1, 8) for h in range(1, 45)]
    assert 0.15 < np.mean([s > 0 for s in severities]) < 0.25
    assert all(0.0 <= s <= 1.0 for s in severities)
    scatter = []
    for panel in range(1, 8):
        for hole in range(1, 45):
            severity = defects.defect_severity(defects.site(panel, hole))
            for cut in (1, 2):
                a = plain.cut(plain.site(panel, hole), cut, 2.0, engage_depth_mm=0.0)
                b = defects.cut(defects.site(panel, hole), cut, 2.0, engage_depth_mm=0.0)
                # The hole's own signature, the same for its cuts; a hole without a defect is untouched.
                assert b.energy_factor == pytest.approx(a.energy_factor * (1 - 0.4 * severity), rel=1e-9)
                assert b.ae_factor == pytest.approx(a.ae_factor * (1 + 2.0 * severity), rel=1e-9)
                assert (b.systematic_mm, b.signal_seed, b.contact_stroke_mm) == (
                    a.systematic_mm, a.signal_seed, a.contact_stroke_mm)
                if severity == 0.0:
                    assert b == a
                else:
                    scatter.append((b.random_mm - a.random_mm) / severity)
    # Each cut's extra scatter: N(0, 0.08 x severity), drawn anew for every cut.
    assert 0.06 < np.std(scatter) < 0.10


def test_bad_signal_fraction_is_what_the_scenario_says() -> None:
    model = ProcessModel(load_scenario(overrides={'signals': {'bad_signal_fraction': 0.2}}))
    kinds = [model.cut(model.site(p, h), c, 2.0, engage_depth_mm=0.0).bad_signal_kind
             for p in range(1, 8) for h in range(1, 45) for c in (1, 2)]
    assert 0.15 < np.mean([bool(k) for k in kinds]) < 0.25
    assert {k for k in kinds if k} == {'dropout', 'saturation', 'disconnected'}


def test_hole_sites_follow_the_grid() -> None:
    model = ProcessModel(load_scenario())
    last = model.site(1, 44)
    assert (last.row, last.column) == (3, 10) and last.u == 1.0 and last.v == 1.0
    assert model.site(1, 12).x_mm == 0.0 and model.site(1, 12).y_mm == 45.0
    with pytest.raises(ValueError, match='hole 45'):
        model.site(1, 45)
    with pytest.raises(ValueError, match='panel 8'):
        model.site(8, 1)
