"""The simulated process's statistics without ROS: how hard is the scenario, set beside the paper.

The same code as the graph's, in one process: the process model, the DAQ's signal synthesis
(``cell_sim.signals`` at the DAQ's default rates) and the feature extractor
(``orchestrator.features``); the camera, where asked, as the camera node renders it and the
inspector measures it (``cell_sim.renderer``, ``inspection.measure``). A campaign is cut with the
paper's protocol (every cut measured, T2 = D2 - E1 + P with the measured E1). The measurement that
corrects cut 2 here is the gauge's reading without rendering (the depth the rim the camera sees
implies, ``gauge_depth_mm``): rendering every cut would take minutes, and
:func:`camera_errors` checks on rendered images that the camera reads what that stand-in says.

The figures (:func:`process_statistics`) are those the paper reports or implies: first cuts
mostly deeper than D1 (its Fig. 6), final depths within +-0.2 mm of D2, the camera's error (its
+-0.05 mm), and what the signals cannot explain: the cross-validated error of a ridge fit of the
depth error Y - T from the features (trained on panel 1, judged on panels 2-4, the best of a
range of penalties) and the largest correlation of any one feature with Y - T.

This is the simulator's own check: it reads the truth, which the system under test never does.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from cell_sim import camera_view
from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import Scenario
from cell_sim.signals import channel_range, synthesize
from inspection.measure import measure_countersink
from orchestrator.features import ChannelData, FeatureConfig, Record, extract_features, feature_names
from orchestrator.procedure import PAPER, perturbation_mm

# The DAQ node's default sample rates, Hz.
RATES_HZ = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}
RIDGE_PENALTIES = (1.0, 10.0, 100.0, 1e3, 1e4, 1e5)


@dataclasses.dataclass(frozen=True)
class SimulatedCut:
    outcome: CutOutcome  # the truth
    gauge_depth_mm: float  # what the camera's gauge reads (the rim it sees), without its image noise
    features: np.ndarray
    signals_valid: bool


@dataclasses.dataclass(frozen=True)
class SimulatedHole:
    panel: int
    hole: int
    perturbation_mm: float
    cuts: tuple[SimulatedCut, SimulatedCut]

    @property
    def usable(self) -> bool:
        return all(cut.signals_valid for cut in self.cuts)


def feature_config(scenario: Scenario) -> FeatureConfig:
    """What the feature extractor knows of the cell: the scenario's nominal values."""
    process = scenario.process
    return FeatureConfig(feed_mm_per_s=process.feed_mm_per_s, rapid_speed_mm_per_s=process.rapid_speed_mm_per_s,
                         foot_travel_mm=process.foot_travel_mm, clamp_time_s=process.clamp_time_s,
                         spindle_speed_rpm=process.spindle_speed_rpm, flutes=scenario.tool.flutes,
                         columns=scenario.layout.columns, power_lag_s=scenario.signals.power_lag_s,
                         pilot_diameter_mm=scenario.tool.pilot_diameter_mm,
                         included_angle_deg=scenario.tool.included_angle_deg)


def gauge_depth_mm(model: ProcessModel, outcome: CutOutcome) -> float:
    """The depth that the rim a camera sees implies after ``outcome`` (the camera node renders that rim)."""
    return camera_view.gauge_depth_mm(model, outcome.site.panel, outcome.site.hole, outcome.cut, outcome.depth_mm)


def _features(scenario: Scenario, config: FeatureConfig, outcome: CutOutcome) -> tuple[np.ndarray, bool]:
    signals = synthesize(scenario, outcome, RATES_HZ)
    channels = {name: ChannelData(values.astype(np.float32).astype(np.float64), RATES_HZ[name],
                                  *channel_range(scenario, name)) for name, values in signals.items()}
    features = extract_features(Record(outcome.site.hole_id, outcome.site.panel, outcome.site.hole, outcome.cut, 0,
                                       channels), config)
    return features.values, features.signal_valid


def simulate_campaign(scenario: Scenario, *, seed: int = 0, panels: int | None = None, d1_mm: float = PAPER.d1_mm,
                      d2_mm: float = PAPER.d2_mm, sigma_p_mm: float = PAPER.sigma_p_mm,
                      limit_sigma: float = PAPER.perturbation_limit_sigma) -> list[SimulatedHole]:
    """Every hole of ``panels`` panels cut twice under the paper's protocol (P from ``seed``, as cell run)."""
    model = ProcessModel(scenario)
    world = CellWorld(model)
    config = feature_config(scenario)

    def cut(panel: int, hole: int, target_mm: float) -> SimulatedCut:
        outcome = world.cut(panel, hole, target_mm)
        values, valid = _features(scenario, config, outcome)
        return SimulatedCut(outcome, gauge_depth_mm(model, outcome), values, valid)

    holes = []
    for panel in range(1, (panels or scenario.layout.panels) + 1):
        for hole in range(1, scenario.layout.holes_per_panel + 1):
            perturbation = perturbation_mm(seed, panel, hole, sigma_p_mm, limit_sigma)
            first = cut(panel, hole, d1_mm + perturbation)
            second = cut(panel, hole, d2_mm - (first.gauge_depth_mm - d1_mm) + perturbation)
            holes.append(SimulatedHole(panel, hole, perturbation, (first, second)))
    return holes


def camera_errors(scenario: Scenario, holes: Sequence[SimulatedHole], count: int) -> np.ndarray:
    """Measured minus true depth, mm, of ``count`` rendered images (first cuts, then second, in order)."""
    model = ProcessModel(scenario)
    errors: list[float] = []
    for cut in [h.cuts[0] for h in holes] + [h.cuts[1] for h in holes]:
        if len(errors) == count:
            break
        outcome = cut.outcome
        rendered = camera_view.render_view(model, outcome.site.panel, outcome.site.hole, outcome.cut,
                                           outcome.depth_mm)
        measured = measure_countersink(rendered.image, scenario.camera.mm_per_pixel)
        errors.append(measured.depth_mm - outcome.depth_mm if measured.valid else math.nan)
    return np.array(errors)


def unexplained_mm(x: np.ndarray, y: np.ndarray, train: np.ndarray, test: np.ndarray) -> float:
    """RMS error on ``test`` of a ridge fit of ``y`` on z-scored ``x[train]``, the best penalty's, mm."""
    mean, spread = x[train].mean(0), x[train].std(0)
    spread = np.where(spread > 1e-12, spread, 1.0)
    z = (x - mean) / spread
    a, b = z[train], y[train] - y[train].mean()
    best = math.inf
    for penalty in RIDGE_PENALTIES:
        weights = np.linalg.solve(a.T @ a + penalty * np.eye(a.shape[1]), a.T @ b)
        residual = y[test] - (z[test] @ weights + y[train].mean())
        best = min(best, float(np.sqrt(np.mean(residual**2))))
    return best


def _max_correlation(x: np.ndarray, y: np.ndarray) -> tuple[float, int]:
    varying = np.flatnonzero(x.std(0) > 1e-12)
    r = np.array([np.corrcoef(x[:, j], y)[0, 1] for j in varying])
    best = int(np.argmax(np.abs(r)))
    return float(r[best]), int(varying[best])


def process_statistics(holes: Sequence[SimulatedHole], *, d1_mm: float = PAPER.d1_mm, d2_mm: float = PAPER.d2_mm,
                       tolerance_mm: float = PAPER.delta_mm, drifted_panel: int = 5) -> dict[str, float | int | str]:
    """The figures of merit of a simulated campaign (module docstring), JSON-able."""
    usable = [h for h in holes if h.usable]
    names = feature_names()
    first = np.array([h.cuts[0].outcome.depth_mm for h in holes])
    final_error = np.array([h.cuts[1].outcome.depth_mm - d2_mm for h in holes])
    gauge = np.array([c.gauge_depth_mm - c.outcome.depth_mm for h in holes for c in h.cuts])
    panel = np.array([h.panel for h in usable])
    train, test = panel == 1, (panel >= 2) & (panel <= 4)
    stats: dict[str, float | int | str] = {
        'holes': len(holes), 'holes_usable': len(usable),
        'first_cut_frac_deeper_than_d1': float(np.mean(first > d1_mm)),
        'final_error_std_mm': float(final_error.std()),
        'final_max_abs_error_mm': float(np.abs(final_error).max()),
        'final_frac_in_tolerance': float(np.mean(np.abs(final_error) <= tolerance_mm)),
        'gauge_error_rms_mm': float(np.sqrt(np.mean(gauge**2))),
    }
    for n in (1, 2):
        x = np.array([h.cuts[n - 1].features for h in usable])
        offset = np.array([h.cuts[n - 1].outcome.offset_mm for h in usable])
        r, column = _max_correlation(x, offset)
        stats |= {f'offset_std_mm_cut{n}': float(offset.std()),
                  f'unexplained_mm_cut{n}': unexplained_mm(x, offset, train, test),
                  f'max_abs_r_cut{n}': abs(r), f'max_r_feature_cut{n}': names[column]}
    # The drifted batch as the signals show it: the cut energy and the AE level of first cuts,
    # in standard deviations of panels 2-4.
    x1 = np.array([h.cuts[0].features for h in usable])
    for feature in ('spindle_power.cut_energy_j', 'ae_rms.td.mean'):
        values = x1[:, names.index(feature)]
        drifted = values[panel == drifted_panel]
        reference = values[test]
        stats[f'drift_sigmas_{feature}'] = float(abs(drifted.mean() - reference.mean()) / reference.std()) \
            if drifted.size and reference.size else math.nan
    return stats
