"""The physics of the signals: energy, time in cut, spectral lines, the encoder, bad signals."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal as sps

from cell_sim.geometry import removed_volume_mm3
from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import Scenario, load_scenario
from cell_sim.signals import channel_range, corrupt, cutting_state, synthesize, timeline

RATES = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}


@pytest.fixture(scope='module')
def scenario() -> Scenario:
    return load_scenario(overrides={'signals': {'bad_signal_fraction': 0.0}})


def cut_of(scenario: Scenario, target: float, *, second: bool = False) -> CutOutcome:
    world = CellWorld(ProcessModel(scenario))
    first = world.cut(3, 17, target if not second else 2.0)
    return world.cut(3, 17, target) if second else first


@pytest.mark.parametrize(('target', 'second'), [(1.6, False), (2.0, False), (2.5, False), (2.7, True)])
def test_cutting_energy_tracks_the_removed_volume(scenario: Scenario, target: float, second: bool) -> None:
    cut = cut_of(scenario, target, second=second)
    power = synthesize(scenario, cut, RATES)['spindle_power']
    tool = scenario.tool
    removed = (removed_volume_mm3(cut.engaged_depth_mm, pilot_diameter_mm=tool.pilot_diameter_mm,
                                  included_angle_deg=tool.included_angle_deg)
               - removed_volume_mm3(cut.engage_depth_mm, pilot_diameter_mm=tool.pilot_diameter_mm,
                                    included_angle_deg=tool.included_angle_deg))
    energy_j = float(np.sum(power - scenario.signals.idle_power_w)) / RATES['spindle_power']
    expected_j = scenario.signals.specific_energy_j_per_mm3 * cut.energy_factor * removed
    # The lag moves energy in time but keeps it; noise and the record's end cost a little.
    assert energy_j == pytest.approx(expected_j, rel=0.03)


@pytest.mark.parametrize(('target', 'second'), [(1.6, False), (2.2, False), (2.7, True)])
def test_time_in_cut_is_depth_increment_over_feed(scenario: Scenario, target: float, second: bool) -> None:
    cut = cut_of(scenario, target, second=second)
    rate = RATES['ae_rms']
    t = np.arange(int(timeline(scenario, cut.target_mm).end_s * rate)) / rate
    removal, thrust = cutting_state(scenario, cut, t)
    time_in_cut = np.count_nonzero(removal) / rate
    expected = (cut.engaged_depth_mm - cut.engage_depth_mm) / scenario.process.feed_mm_per_s
    assert time_in_cut == pytest.approx(expected, abs=2.0 / rate)
    assert np.all((removal > 0) == (thrust > 0))


def test_tooth_passing_and_spindle_lines_are_where_they_should_be(scenario: Scenario) -> None:
    cut = cut_of(scenario, 2.4)
    accel = synthesize(scenario, cut, RATES)['accel_z']
    rate = RATES['accel_z']
    phases = timeline(scenario, cut.target_mm)
    cutting = accel[int(phases.feed_start_s * rate) + int(0.2 * rate):int(phases.feed_end_s * rate)]
    frequencies, psd = sps.welch(cutting, fs=rate, nperseg=8192)
    spindle_hz = scenario.process.spindle_speed_rpm / 60.0
    tooth_hz = spindle_hz * scenario.tool.flutes
    resolution = frequencies[1]
    band = (frequencies > 60) & (frequencies < 600)
    peak = frequencies[band][np.argmax(psd[band])]
    assert peak == pytest.approx(tooth_hz, abs=resolution)  # 165.9 Hz dominates while cutting
    near_spindle = (frequencies > spindle_hz - 3 * resolution) & (frequencies < spindle_hz + 3 * resolution)
    floor = np.median(psd[band])
    assert psd[near_spindle].max() > 20 * floor


def test_structural_mode_follows_the_pose(scenario: Scenario) -> None:
    model = ProcessModel(scenario)
    stiff = min((model.site(1, h) for h in range(1, 45)), key=lambda s: model.pose_effects(s).compliance_ratio)
    soft = max((model.site(1, h) for h in range(1, 45)), key=lambda s: model.pose_effects(s).compliance_ratio)
    peaks = []
    for site in (stiff, soft):
        cut = model.cut(site, 1, 2.4, engage_depth_mm=0.0)
        accel = synthesize(scenario, cut, RATES)['accel_x']
        frequencies, psd = sps.welch(accel, fs=RATES['accel_x'], nperseg=2**14)
        band = (frequencies > 5) & (frequencies < 60)
        peaks.append(frequencies[band][np.argmax(psd[band])])
    assert peaks[0] > peaks[1] + 3.0  # the stiffer pose rings higher


def test_encoder_shows_the_clamp_step_and_the_stroke(scenario: Scenario) -> None:
    cut = cut_of(scenario, 2.3)
    encoder = synthesize(scenario, cut, RATES)['encoder']
    process = scenario.process
    assert encoder[0] == pytest.approx(process.home_position_mm - process.foot_travel_mm, abs=0.01)
    clamp_end = int(process.clamp_time_s * RATES['encoder'])
    assert encoder[clamp_end] == pytest.approx(process.home_position_mm, abs=0.01)
    assert encoder.max() == pytest.approx(cut.target_mm, abs=0.01)  # the drive's own scale
    assert encoder[-1] == pytest.approx(process.home_position_mm, abs=0.01)


def test_every_channel_stays_in_its_range_and_has_its_length(scenario: Scenario) -> None:
    cut = cut_of(scenario, 2.0)
    duration = timeline(scenario, cut.target_mm).end_s
    for channel, values in synthesize(scenario, cut, RATES).items():
        low, high = channel_range(scenario, channel)
        assert values.min() >= low and values.max() <= high
        assert values.size == pytest.approx(duration * RATES[channel], abs=1)


@pytest.mark.parametrize('kind', ['dropout', 'saturation', 'disconnected'])
@pytest.mark.parametrize('channel', ['accel_z', 'spindle_power'])
def test_bad_signals_are_detectable(scenario: Scenario, kind: str, channel: str) -> None:
    cut = dataclasses.replace(cut_of(scenario, 2.0), bad_signal_kind=kind, bad_signal_channel=channel)
    bad = synthesize(scenario, cut, RATES)[channel]
    good = synthesize(scenario, dataclasses.replace(cut, bad_signal_kind=''), RATES)[channel]
    low, high = channel_range(scenario, channel)
    if kind == 'dropout':
        runs = np.diff(np.flatnonzero(np.diff(np.concatenate([[1], (bad == 0).astype(int), [1]]))))
        assert runs.max() > 0.1 * bad.size and np.count_nonzero(good == 0) < 0.01 * good.size
    elif kind == 'saturation':
        assert np.mean((bad <= low) | (bad >= high)) > 0.01
        assert np.mean((good <= low) | (good >= high)) == 0
    else:
        assert np.ptp(bad) == 0.0 and np.std(good) > 0.0


def test_unknown_bad_signal_kind_is_refused(scenario: Scenario) -> None:
    with pytest.raises(ValueError, match='unknown bad-signal kind'):
        corrupt(scenario, {'accel_z': np.zeros(4)}, 'gremlins', 'accel_z', np.random.default_rng(0))
