"""The feature library: descriptors with known values, segmentation of simulated cuts, features that
follow the depth, every signal-quality issue, the assembly of blocks, stable names, no NaN ever."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable

import numpy as np
import pytest
from scipy import stats

from cell_sim.process_model import CellWorld, CutOutcome, ProcessModel
from cell_sim.scenario import Scenario, load_scenario
from cell_sim.signals import channel_range, corrupt, synthesize, timeline
from orchestrator.features import (
    CHANNELS,
    DEFAULT_CONFIG,
    Block,
    ChannelData,
    Record,
    RecordAssembler,
    band_edges_hz,
    describe_spectrum,
    describe_time_domain,
    extract_features,
    feature_names,
    hole_position,
    welch_psd,
)

RATES = {'accel_z': 25600.0, 'accel_x': 25600.0, 'ae_rms': 10000.0, 'spindle_power': 1000.0, 'encoder': 1000.0}
BLOCK = 1024


@pytest.fixture(scope='module')
def scenario() -> Scenario:
    return load_scenario(overrides={'signals': {'bad_signal_fraction': 0.0}})


def blocks_of(scenario: Scenario, signals: dict[str, np.ndarray], cut: CutOutcome, record_id: str = 'r',
              start_ns: int = 0) -> list[Block]:
    """The DAQ's blocks of one record, channel after channel."""
    blocks = []
    for channel, values in signals.items():
        low, high = channel_range(scenario, channel)
        samples = values.astype(np.float32)
        rate = RATES[channel]
        for first in range(0, samples.size, BLOCK):
            blocks.append(Block(
                channel, rate, first, record_id, cut.site.panel, cut.site.hole, cut.cut,
                first + BLOCK >= samples.size, low, high, samples[first:first + BLOCK],
                stamp_ns=start_ns + round(first * 1e9 / rate)))
    return blocks


def assemble(blocks: Iterable[Block]) -> Record:
    assembler = RecordAssembler()
    records = [r for r in (assembler.add(b) for b in blocks) if r is not None]
    if not records:
        records = assembler.close_stale(now_s=1e9, timeout_s=1.0)
    assert len(records) == 1
    return records[0]


def simulated(scenario: Scenario, cut: CutOutcome) -> dict[str, np.ndarray]:
    return synthesize(scenario, cut, RATES)


def expected_time_in_cut(scenario: Scenario, cut: CutOutcome) -> float:
    return (cut.engaged_depth_mm - cut.engage_depth_mm) / scenario.process.feed_mm_per_s


# -- descriptors


def test_a_sine_has_its_textbook_descriptors() -> None:
    amplitude, rate = 3.0, 10000.0
    t = np.arange(20000) / rate  # 100 whole periods of 50 Hz
    mean, rms, variance, skewness, kurtosis, peak, peak_to_peak, crest = describe_time_domain(
        amplitude * np.sin(2 * np.pi * 50.0 * t) + 0.0)
    assert abs(mean) < 1e-9 and abs(skewness) < 1e-9
    assert rms == pytest.approx(amplitude / math.sqrt(2), rel=1e-6)
    assert variance == pytest.approx(amplitude**2 / 2, rel=1e-6)
    assert kurtosis == pytest.approx(1.5, rel=1e-6)
    assert peak == pytest.approx(amplitude, rel=1e-6) and peak_to_peak == pytest.approx(2 * amplitude, rel=1e-6)
    assert crest == pytest.approx(math.sqrt(2), rel=1e-6)


def test_moments_agree_with_scipy_and_gaussian_noise_has_kurtosis_3() -> None:
    noise = np.random.default_rng(4).normal(2.0, 0.5, 200000)
    values = describe_time_domain(noise)
    assert values[3] == pytest.approx(stats.skew(noise), abs=1e-9)
    assert values[4] == pytest.approx(stats.kurtosis(noise, fisher=True) + 3.0, abs=1e-9)
    assert values[4] == pytest.approx(3.0, abs=0.05) and abs(values[3]) < 0.02
    assert values[0] == pytest.approx(2.0, abs=0.01) and values[2] == pytest.approx(0.25, rel=0.01)


def test_white_noise_has_a_flat_psd_of_the_right_level() -> None:
    rate, sigma = 10000.0, 0.3
    noise = np.random.default_rng(5).normal(0.0, sigma, 50000)
    frequencies, psd = welch_psd(noise, rate)
    # One-sided density of white noise: 2 sigma^2 / fs; its integral the variance. Within 5 %.
    inner = (frequencies > 0) & (frequencies < rate / 2)
    assert np.mean(psd[inner]) == pytest.approx(2 * sigma**2 / rate, rel=0.05)
    assert np.sum(psd) * frequencies[1] == pytest.approx(sigma**2, rel=0.05)
    for low, high in ((0, 20), (200, 1000), (1000, 5000)):
        band = (frequencies >= low) & (frequencies < high)
        assert np.sum(psd[band]) * frequencies[1] == pytest.approx(sigma**2 * (high - low) / (rate / 2), rel=0.25)


def test_a_line_is_found_in_its_band() -> None:
    rate = 25600.0
    t = np.arange(12000) / rate  # 0.47 s, as long as a first cut
    tooth_hz = DEFAULT_CONFIG.tooth_hz
    accel = 5.0 * np.sin(2 * np.pi * tooth_hz * t) + np.random.default_rng(6).normal(0.0, 0.3, t.size)
    frequencies, psd = welch_psd(accel, rate)
    resolution = frequencies[1]
    edges = band_edges_hz('accel_z', rate)
    low, high = edges['tooth']
    band = (frequencies >= low) & (frequencies < high)
    tooth = describe_spectrum(frequencies[band], psd[band])
    assert tooth[8] == pytest.approx(tooth_hz, abs=resolution)  # the peak frequency
    assert tooth[9] == pytest.approx(tooth_hz, abs=2 * resolution)  # and the centroid
    low, high = edges['effector']
    effector = describe_spectrum(*(a[(frequencies >= low) & (frequencies < high)] for a in (frequencies, psd)))
    assert tooth[5] > 1000 * effector[5]


@pytest.mark.parametrize('values', [np.zeros(0), np.zeros(5), np.full(1000, 7.5), np.array([1e300, -1e300]),
                                    np.array([np.inf, 1.0]), np.array([np.nan, 1.0, 2.0])])
def test_descriptors_are_finite_whatever_the_input(values: np.ndarray) -> None:
    assert np.all(np.isfinite(describe_time_domain(values)))
    frequencies, psd = welch_psd(np.nan_to_num(values), 1000.0)
    assert np.all(np.isfinite(psd)) and np.all(np.isfinite(describe_spectrum(frequencies, psd)))


def test_hole_position_row_by_row() -> None:
    assert [hole_position(h, 11) for h in (1, 11, 12, 44)] == [(1, 1), (1, 11), (2, 1), (4, 11)]
    assert hole_position(0, 11) == (0, 0)


def test_the_defaults_are_the_nominal_cell() -> None:
    process = load_scenario().process
    assert DEFAULT_CONFIG.feed_mm_per_s == pytest.approx(process.feed_mm_per_s)
    assert DEFAULT_CONFIG.rapid_speed_mm_per_s == process.rapid_speed_mm_per_s
    assert DEFAULT_CONFIG.foot_travel_mm == process.foot_travel_mm
    assert DEFAULT_CONFIG.clamp_time_s == process.clamp_time_s
    assert DEFAULT_CONFIG.spindle_speed_rpm == process.spindle_speed_rpm
    assert DEFAULT_CONFIG.flutes == load_scenario().tool.flutes
    assert DEFAULT_CONFIG.columns == load_scenario().layout.columns
    assert DEFAULT_CONFIG.power_lag_s == load_scenario().signals.power_lag_s


# -- names


def test_names_are_many_unique_and_stable(scenario: Scenario) -> None:
    names = feature_names()
    assert len(names) >= 200 and len(set(names)) == len(names)
    assert names == feature_names()
    for name in ('accel_z.td.rms', 'accel_z.psd.band_tooth.mean', 'accel_x.psd.band_mode.peak_frequency_hz',
                 'ae_rms.psd.band_low.kurtosis', 'spindle_power.cut_energy_j', 'encoder.td.crest_factor',
                 'time_in_cut_s', 'hole_number', 'hole_row', 'hole_column', 'cut_number'):
        assert name in names
    cut = CellWorld(ProcessModel(scenario)).cut(1, 13, 2.0)
    features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
    assert features.names == names and features.values.shape == (len(names),)
    assert features.values[names.index('hole_number')] == 13
    assert (features.values[names.index('hole_row')], features.values[names.index('hole_column')]) == (2, 2)
    assert features.values[names.index('cut_number')] == 1


# -- segmentation


@pytest.mark.parametrize(('hole', 'first_mm', 'second_mm'), [(5, 2.0, 2.74), (17, 1.6, 2.5), (40, 2.3, 2.9)])
def test_the_cutting_region_lasts_depth_increment_over_feed(scenario: Scenario, hole: int, first_mm: float,
                                                            second_mm: float) -> None:
    world = CellWorld(ProcessModel(scenario))
    for target in (first_mm, second_mm):
        cut = world.cut(2, hole, target)
        features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
        assert features.signal_valid, features.quality_issues
        segmentation, phases = features.segmentation, timeline(scenario, target)
        # The feed ends where the encoder's feed line meets the dwell: to 2 ms.
        assert segmentation.feed_end_s == pytest.approx(phases.feed_end_s, abs=0.002)
        assert segmentation.clamp_end_s == pytest.approx(phases.clamp_end_s, abs=0.015)
        assert segmentation.feed_rate_mm_per_s == pytest.approx(scenario.process.feed_mm_per_s, rel=0.01)
        assert segmentation.stroke_depth_mm == pytest.approx(target, abs=0.005)
        # The start: a first cut's removal rate grows from zero (AE a little late, up to 6 ms), a
        # second cut starts with a step (to 3 ms).
        tolerance = 0.006 if cut.cut == 1 else 0.003
        assert features.time_in_cut_s == pytest.approx(expected_time_in_cut(scenario, cut), abs=tolerance)
        assert features.values[features.names.index('time_in_cut_s')] == features.time_in_cut_s
        # The stroke where the tool touched material (the cut's contact stroke).
        assert segmentation.cut_start_stroke_mm == pytest.approx(cut.contact_stroke_mm, abs=0.03)


def test_a_2_mm_first_cut_and_its_0_74_mm_second_step(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    first = world.cut(1, 5, 2.0)
    second = world.cut(1, 5, 2.74)
    times = [extract_features(assemble(blocks_of(scenario, simulated(scenario, c), c))).time_in_cut_s
             for c in (first, second)]
    # 2 mm plus the calibration offset (~0.2 mm) at 4.97 mm/s; the second step about 0.74 mm, plus
    # what the first cone sprang back (0.08 mm on average).
    assert 0.40 <= times[0] <= 0.47
    assert 0.13 <= times[1] <= 0.19


def test_the_power_stands_in_for_an_unfit_ae_channel(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    world.cut(1, 8, 2.0)
    cut = world.cut(1, 8, 2.74)
    signals = simulated(scenario, cut)
    corrupt(scenario, signals, 'disconnected', 'ae_rms', np.random.default_rng(1))
    features = extract_features(assemble(blocks_of(scenario, signals, cut)))
    assert not features.signal_valid and features.segmentation.onset_channel == 'spindle_power'
    # The lag undone, a step onset is still found to 10 ms.
    assert features.time_in_cut_s == pytest.approx(expected_time_in_cut(scenario, cut), abs=0.010)


def test_time_in_cut_energy_and_ae_follow_the_depth(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    targets = np.linspace(1.5, 2.7, 9)
    rows = []
    for hole, target in enumerate(targets, start=20):
        # Nominal material: the laminate's stiffness moves the energy and AE levels hole by hole.
        cut = dataclasses.replace(world.cut(4, hole, float(target)), energy_factor=1.0, ae_factor=1.0)
        features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
        assert features.signal_valid, features.quality_issues
        value = dict(zip(features.names, features.values, strict=True))
        rows.append((cut.engaged_depth_mm, value['time_in_cut_s'], value['spindle_power.cut_energy_j'],
                     value['spindle_power.td.mean'], value['ae_rms.td.mean'], value['ae_rms.excess_integral_v_s']))
    depth, *features_of_depth = np.array(rows).T
    correlations = [float(np.corrcoef(depth, f)[0, 1]) for f in features_of_depth]
    # Time in cut is the depth over the feed; the energy grows with the removed volume (~ depth^2..3),
    # mean power and AE with the mean removal rate.
    assert correlations[0] > 0.999
    assert min(correlations[1:]) > 0.95, correlations
    slope = np.polyfit(depth, features_of_depth[0], 1)[0]
    assert slope == pytest.approx(1.0 / scenario.process.feed_mm_per_s, rel=0.03)


def test_the_specific_energy_reads_the_material_whatever_the_depth(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    rows = []
    for hole, (target, factor) in enumerate(zip(np.linspace(1.5, 2.9, 8), [0.9, 1.2, 1.0, 1.3, 0.95, 1.1, 1.25, 1.05],
                                                strict=True), start=30):
        cut = dataclasses.replace(world.cut(4, hole, float(target)), energy_factor=factor)
        features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
        value = dict(zip(features.names, features.values, strict=True))
        rows.append((factor, float(target), value['spindle_power.specific_energy_j_per_mm3']))
    factor, target, specific = np.array(rows).T
    # The material's energy per mm^3, to the several per cent by which the stroke misses the depth
    # (the cut's systematic offset: A(z) is taken at the stroke, the cone is where the tip went).
    ratio = specific / (scenario.signals.specific_energy_j_per_mm3 * factor)
    assert np.corrcoef(specific, factor)[0, 1] > 0.97
    assert np.all(np.abs(ratio / np.median(ratio) - 1.0) < 0.06), ratio
    assert 1.0 < float(np.median(ratio)) < 1.25


# -- quality


def test_a_clean_cut_is_valid(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 1, 2.0)
    features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
    assert features.signal_valid and features.quality_issues == ()
    assert np.all(np.isfinite(features.values))


@pytest.mark.parametrize('channel', ['accel_z', 'accel_x', 'ae_rms', 'spindle_power'])
@pytest.mark.parametrize(('kind', 'words'), [('dropout', 'dropout'), ('saturation', 'saturated'),
                                              ('disconnected', 'flat')])
def test_every_bad_signal_is_found_on_its_channel(scenario: Scenario, kind: str, words: str, channel: str) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 2, 2.0)
    signals = simulated(scenario, cut)
    corrupt(scenario, signals, kind, channel, np.random.default_rng(2))
    features = extract_features(assemble(blocks_of(scenario, signals, cut)))
    assert not features.signal_valid
    assert any(issue.startswith(f'{channel}: {words}') for issue in features.quality_issues), features.quality_issues
    assert not any(issue.startswith(other) for issue in features.quality_issues
                   for other in CHANNELS if other != channel)
    assert np.all(np.isfinite(features.values))


def test_saturation_reports_the_fraction(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 3, 2.0)
    signals = simulated(scenario, cut)
    low, high = channel_range(scenario, 'accel_x')
    signals['accel_x'][: signals['accel_x'].size // 10] = high  # 10 % at the limit
    features = extract_features(assemble(blocks_of(scenario, signals, cut)))
    issue = next(i for i in features.quality_issues if i.startswith('accel_x'))
    assert issue == 'accel_x: saturated (10.0 % of samples at the range limits)'
    assert low < 0


def test_lost_blocks_are_a_dropout(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 4, 2.0)
    blocks = blocks_of(scenario, simulated(scenario, cut), cut)
    ae = [i for i, b in enumerate(blocks) if b.channel == 'ae_rms']
    lost = {ae[3], ae[4], ae[10]}  # two runs: 3 blocks
    record = assemble(b for i, b in enumerate(blocks) if i not in lost)
    channel = record.channels['ae_rms']
    assert channel.missing_samples == 3 * BLOCK and channel.lost_blocks == 3
    assert channel.samples.size == simulated(scenario, cut)['ae_rms'].size  # the time base is kept
    features = extract_features(record)
    assert not features.signal_valid
    assert 'ae_rms: dropout (3 lost blocks, 3072 samples missing)' in features.quality_issues
    # A lost first block is a gap too.
    record = assemble(b for b in blocks if not (b.channel == 'encoder' and b.first_sample_index == 0))
    assert record.channels['encoder'].missing_samples == BLOCK


def test_an_incomplete_record_is_closed_after_its_timeout(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 6, 2.0)
    blocks = [b for b in blocks_of(scenario, simulated(scenario, cut), cut, record_id='p03_h06_c1')
              if not (b.channel == 'accel_x' and b.end_of_record)]
    assembler = RecordAssembler()
    for when, block in enumerate(blocks):
        assert assembler.add(block, now_s=when * 0.01) is None
    last = (len(blocks) - 1) * 0.01
    assert assembler.close_stale(now_s=last + 4.9, timeout_s=5.0) == []
    [record] = assembler.close_stale(now_s=last + 5.1, timeout_s=5.0)
    assert not record.complete and assembler.open_records == ()
    features = extract_features(record)
    assert not features.signal_valid
    assert features.quality_issues == ('record incomplete (no block for 5 s; no end of record on accel_x)',)
    # A late block of the closed record opens nothing.
    assert assembler.add(blocks[-1], now_s=last + 6) is None and assembler.open_records == ()


def test_memory_is_bounded_the_oldest_record_closed_first(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    assembler = RecordAssembler(max_open_records=2)
    starts = []
    for hole in (7, 8, 9):
        cut = world.cut(3, hole, 2.0)
        starts.append(blocks_of(scenario, simulated(scenario, cut), cut, record_id=f'h{hole}')[0])
    for block in starts:
        assert assembler.add(block) is None
    [evicted] = assembler.take_evicted()
    assert evicted.record_id == 'h7' and not evicted.complete and 'more than 2' in evicted.incomplete_reason
    assert assembler.open_records == ('h8', 'h9') and assembler.take_evicted() == []


def test_blocks_out_of_order_and_twice_assemble_the_same(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 10, 2.2)
    blocks = blocks_of(scenario, simulated(scenario, cut), cut, start_ns=12_500_000_000)
    shuffled = [*blocks[:-5], blocks[3], blocks[0]]
    rng = np.random.default_rng(3)
    rng.shuffle(shuffled)
    in_order = assemble(blocks)
    # The end-of-record blocks last, as a stream's last block is.
    record = assemble([b for b in shuffled if not b.end_of_record] + [b for b in shuffled if b.end_of_record]
                      + blocks[-5:])
    assert record.start_stamp_ns == in_order.start_stamp_ns == 12_500_000_000
    for channel in CHANNELS:
        np.testing.assert_array_equal(record.channels[channel].samples, in_order.channels[channel].samples)
    np.testing.assert_array_equal(extract_features(record).values, extract_features(in_order).values)


def test_a_cut_in_air_has_no_cutting_region(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    world.cut(3, 11, 2.5)
    cut = world.cut(3, 11, 1.8)  # shallower than the cone: the tool cuts air
    features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
    assert not features.signal_valid and features.time_in_cut_s == 0.0
    assert any(i.startswith('no cutting region found') for i in features.quality_issues)
    names = features.names
    signal_part = features.values[: names.index('time_in_cut_s')]
    assert np.all(signal_part == 0.0) and features.values[names.index('hole_number')] == 11


def test_a_dead_encoder_leaves_no_feed_phase(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 12, 2.0)
    signals = simulated(scenario, cut)
    signals['encoder'][:] = 1.25
    features = extract_features(assemble(blocks_of(scenario, signals, cut)))
    assert {'encoder: no clamp step found', 'encoder: no feed phase found (no run at the nominal feed rate)'} <= set(
        features.quality_issues)
    assert any(i.startswith('encoder: flat') for i in features.quality_issues)


# -- never NaN


def record_of(channels: dict[str, np.ndarray], *, complete: bool = True) -> Record:
    return Record('x', 1, 3, 1, 0, {
        name: ChannelData(np.asarray(values, dtype=np.float64), RATES[name] if np.size(values) else 0.0, -10.0, 10.0)
        for name, values in channels.items()}, complete=complete, incomplete_reason='' if complete else 'test')


DEGENERATE = {
    'empty': lambda n: np.zeros(0),
    'zeros': np.zeros,
    'constant': lambda n: np.full(n, 3.0),
    'short': lambda n: np.zeros(3),
    'noise': lambda n: np.random.default_rng(0).normal(0.0, 1.0, n),
    'saturated': lambda n: np.where(np.arange(n) % 2, 10.0, -10.0),
}


@pytest.mark.parametrize('kind', DEGENERATE)
def test_no_nan_for_degenerate_channels(kind: str) -> None:
    channels = {name: DEGENERATE[kind](int(RATES[name] * 2.0)) for name in CHANNELS}
    features = extract_features(record_of(channels, complete=False))
    assert features.values.shape == (len(feature_names()),)
    assert np.all(np.isfinite(features.values)) and not features.signal_valid
    assert math.isfinite(features.time_in_cut_s)


def test_a_short_cutting_region_still_gives_finite_spectra(scenario: Scenario) -> None:
    world = CellWorld(ProcessModel(scenario))
    first = world.cut(3, 14, 2.0)
    cut = world.cut(3, 14, first.target_mm + 0.08)  # a step of about 0.08 mm: some 16 ms in cut
    features = extract_features(assemble(blocks_of(scenario, simulated(scenario, cut), cut)))
    assert np.all(np.isfinite(features.values))
    assert features.signal_valid, features.quality_issues
    assert features.time_in_cut_s == pytest.approx(expected_time_in_cut(scenario, cut), abs=0.004)


def test_a_record_takes_milliseconds(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 15, 2.6)
    record = assemble(blocks_of(scenario, simulated(scenario, cut), cut))
    extract_features(record)
    durations = []
    for _ in range(5):
        began = time.perf_counter()
        extract_features(record)
        durations.append(time.perf_counter() - began)
    # About 10 ms on one core; a loaded CI machine gets a generous margin, a quadratic slip does not.
    assert float(np.median(durations)) < 0.25


def test_the_config_changes_values_not_names(scenario: Scenario) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 16, 2.0)
    record = assemble(blocks_of(scenario, simulated(scenario, cut), cut))
    other = extract_features(record, dataclasses.replace(DEFAULT_CONFIG, columns=4))
    assert other.names == feature_names()
    assert other.values[other.names.index('hole_row')] == 4 and other.values[other.names.index('hole_column')] == 4


def test_blocks_received_before_the_clock_started_are_timed_from_its_first_reading(scenario: Scenario) -> None:
    # A use_sim_time node reads time zero until its first /clock: its first record must not look 880 s old
    # when the bag's clock arrives (this closed the first record of a replay, without its encoder).
    cut = CellWorld(ProcessModel(scenario)).cut(3, 6, 2.0)
    blocks = blocks_of(scenario, simulated(scenario, cut), cut, record_id='p03_h06_c1')
    assembler = RecordAssembler()
    assert assembler.add(blocks[0], now_s=None) is None
    assert assembler.close_stale(now_s=880.0, timeout_s=5.0) == []
    assert assembler.close_stale(now_s=884.9, timeout_s=5.0) == []
    records = [r for r in (assembler.add(b, now_s=885.0) for b in blocks[1:]) if r is not None]
    assert len(records) == 1 and records[0].complete
    # A clock that goes back (the bag played again) restarts the wait instead of closing at once.
    assembler.add(blocks_of(scenario, simulated(scenario, cut), cut, record_id='again')[0], now_s=900.0)
    assert assembler.close_stale(now_s=10.0, timeout_s=5.0) == []
    assert len(assembler.close_stale(now_s=15.1, timeout_s=5.0)) == 1


@pytest.mark.parametrize(('spoil', 'issue'), [
    ({'data': np.full(BLOCK, np.nan, np.float32)}, f'refused: {BLOCK} non-finite samples'),
    ({'sample_rate_hz': 0.0}, 'refused: sample rate 0.0 Hz'),
    ({'sample_rate_hz': math.inf}, 'refused: sample rate inf Hz'),
    ({'sample_rate_hz': 2 * RATES['ae_rms']}, "the channel's earlier blocks 10000 Hz"),
    ({'first_sample_index': 10**15}, 'beyond the longest record (120 s)'),
])
def test_a_spoilt_block_is_kept_out_and_named_and_the_record_not_valid(
        scenario: Scenario, spoil: dict[str, object], issue: str) -> None:
    cut = CellWorld(ProcessModel(scenario)).cut(3, 11, 2.0)
    blocks = blocks_of(scenario, simulated(scenario, cut), cut)
    where = next(i for i, b in enumerate(blocks) if b.channel == 'ae_rms' and b.first_sample_index > 0)
    blocks[where] = dataclasses.replace(blocks[where], **spoil)  # type: ignore[arg-type]
    record = assemble(blocks)
    assert record.complete and len(record.refused_blocks) == 1 and issue in record.refused_blocks[0]
    features = extract_features(record)
    assert not features.signal_valid and any(issue in i for i in features.quality_issues)
    assert np.all(np.isfinite(features.values))
