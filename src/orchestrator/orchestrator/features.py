"""The features of one cut, from the DAQ's sample blocks: assembly, segmentation, features, quality.

Pure numpy/scipy; no ROS. ``feature_extractor_node`` translates the messages.

**Assembly.** A record is the five channels of one cut (``CHANNELS``), each a
sequence of blocks with consecutive sample indices from 0 (the trigger).
:class:`RecordAssembler` keeps the blocks of the open records and hands back a
:class:`Record` when every channel has had its ``end_of_record`` block. A jump
in the indices is a lost block: the missing samples are filled by linear
interpolation (to keep the time base) and reported. A record whose blocks stop
coming is force-closed (:meth:`RecordAssembler.close_stale`) and flagged
incomplete; at most ``max_open_records`` are open, the oldest is closed first.

**Segmentation** (:func:`segment`), from the signals alone, with what a real
cell knows (:class:`FeatureConfig`: nominal feed, rapid speed, foot travel,
clamp time, spindle speed, flutes, the power transducer's lag):

    clamp step | rapid approach | feed: air, then cutting | dwell | retract

- the encoder's velocity (a Savitzky-Golay slope) gives the clamp step (the
  pressure foot's rise of ``foot_travel_mm``, ending at the velocity minimum
  before the rapid) and the feed phase (the longest run near the nominal feed
  rate); the feed's end is where the line fitted through the feed meets the
  dwell level, which is sub-millisecond exact;
- the cut begins where the smoothed AE RMS rises above its pre-feed baseline
  (median + ``onset_sigma`` robust standard deviations, held for
  ``onset_hold_s``) inside the feed phase; if the AE channel is unfit, the
  spindle power, its transducer lag undone (p + tau dp/dt), serves instead;
- the cut ends with the feed (the tip advances in material until the drive
  stops), so time in cut = (depth reached - depth before) / feed.

**Features** (:func:`extract_features`, names from :func:`feature_names`, fixed
order), over the cutting region of every channel:

- ``<channel>.td.<stat>``: the eight time-domain descriptors ``TD_STATS``
  (mean, RMS, variance, skewness, kurtosis (Pearson: 3 for a Gaussian), peak
  |x|, peak-to-peak, crest factor);
- ``<channel>.psd.<stat>`` and ``<channel>.psd.band_<band>.<stat>``: the same
  eight descriptors of the Welch PSD's values, plus its peak frequency and
  centroid (``SPECTRUM_STATS``), over the whole spectrum and over the
  channel's bands (``band_edges_hz``: accelerometers the structural mode,
  spindle and tooth-passing lines and harmonics, end effector; AE, power and
  encoder low/mid/high bands). The FFT length is fixed per sample rate
  (``psd_segment_s``) so a band has the same bins in every cut;
- ``<channel>.time_to_peak_s``; ``ae_rms.baseline`` and
  ``ae_rms.excess_integral_v_s``; ``spindle_power.baseline_w`` and
  ``spindle_power.cut_energy_j`` (the energy above idle, the lag's tail
  included); ``spindle_power.specific_energy_j_per_mm3``, the power above
  idle at the end of the feed (the transducer's lag undone) over the removal
  rate of the tool's cone at the stroke's depth: how hard the material is to
  cut, whatever the depth;
- per cut: ``time_in_cut_s``, ``cut_start_s``, ``feed_rate_mm_per_s``,
  ``clamp_time_s``, ``stroke_depth_mm``, ``cut_start_stroke_mm``,
  ``hole_number``, ``hole_row``, ``hole_column`` (1-based, row by row over
  ``columns``), ``cut_number``.

**Quality** (:func:`check_quality`): lost blocks, long runs of exact zeros
(dropout), samples at the range limits (saturation), a flat channel (a
disconnected sensor), no samples, an incomplete record, no clamp step, feed
phase or cutting region. Each issue names its channel; any issue makes the
record invalid. Every value is finite whatever the signals (an empty,
constant or short channel gives zeros).

One module on purpose (760 lines): assembly, segmentation, features and quality are the steps of
one pipeline over one :class:`Record`, and :func:`feature_names` fixes the order of the vector the
models are trained on; split, every step would import the others' private helpers.

>>> len(feature_names()) >= 200
True
>>> feature_names()[:3]
('accel_z.td.mean', 'accel_z.td.rms', 'accel_z.td.variance')
"""

from __future__ import annotations

import collections
import dataclasses
import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt
from scipy import signal as sps

Array = npt.NDArray[np.float64]
CHANNELS = ('accel_z', 'accel_x', 'ae_rms', 'spindle_power', 'encoder')
TD_STATS = ('mean', 'rms', 'variance', 'skewness', 'kurtosis', 'peak', 'peak_to_peak', 'crest_factor')
SPECTRUM_STATS = (*TD_STATS, 'peak_frequency_hz', 'centroid_hz')
ACCEL_BANDS = ('mode', 'spindle', 'tooth', 'spindle_h3', 'tooth_h2', 'tooth_h3', 'effector', 'high')
AE_BANDS = ('low', 'mid', 'high', 'top')
SLOW_BANDS = ('low', 'mid', 'high')
CHANNEL_BANDS = {'accel_z': ACCEL_BANDS, 'accel_x': ACCEL_BANDS, 'ae_rms': AE_BANDS,
                 'spindle_power': SLOW_BANDS, 'encoder': SLOW_BANDS}
CHANNEL_EXTRAS = {'ae_rms': ('baseline', 'excess_integral_v_s'),
                  'spindle_power': ('baseline_w', 'cut_energy_j', 'specific_energy_j_per_mm3')}
CUT_FEATURES = ('time_in_cut_s', 'cut_start_s', 'feed_rate_mm_per_s', 'clamp_time_s', 'stroke_depth_mm',
                'cut_start_stroke_mm', 'hole_number', 'hole_row', 'hole_column', 'cut_number')


@dataclasses.dataclass(frozen=True)
class FeatureConfig:
    """What a real cell knows about its process, and the extractor's tuning.

    The defaults are the cell's nominal values (the scenario's, for the simulated cell).
    """

    feed_mm_per_s: float = 298.0 / 60.0
    rapid_speed_mm_per_s: float = 25.0
    foot_travel_mm: float = 3.0
    clamp_time_s: float = 0.4
    spindle_speed_rpm: float = 4978.0
    flutes: int = 2
    columns: int = 11
    power_lag_s: float = 0.04
    pilot_diameter_mm: float = 4.8
    included_angle_deg: float = 100.0
    # Segmentation.
    velocity_window_s: float = 0.021
    feed_tolerance: float = 0.25          # relative deviation from the nominal feed still counted as feed
    min_feed_s: float = 0.03
    baseline_s: float = 0.2               # pre-feed window giving the AE and power baselines
    smoothing_s: float = 0.002            # moving average before the onset threshold
    onset_sigma: float = 6.0
    onset_hold_s: float = 0.003
    min_cut_s: float = 0.005
    specific_energy_window_s: float = 0.03  # end of the feed over which the specific energy is taken
    # Spectra.
    psd_segment_s: float = 0.16           # Welch segment (and FFT length, a power of 2 at least this long)
    line_half_width_hz: float = 10.0
    # Quality.
    saturation_fraction: float = 0.001
    zero_run_s: float = 0.01
    min_zero_run_samples: int = 32
    flat_relative_std: float = 1e-5       # of the channel's input range

    @property
    def spindle_hz(self) -> float:
        return self.spindle_speed_rpm / 60.0

    @property
    def tooth_hz(self) -> float:
        return self.spindle_hz * self.flutes


DEFAULT_CONFIG = FeatureConfig()


# -- assembly


@dataclasses.dataclass(frozen=True)
class Block:
    """One DAQ block (cell_msgs/SensorBlock without the header but its stamp)."""

    channel: str
    sample_rate_hz: float
    first_sample_index: int
    record_id: str
    panel: int
    hole: int
    cut: int
    end_of_record: bool
    range_min: float
    range_max: float
    data: npt.NDArray[np.float32]
    stamp_ns: int = 0  # time of data[0]


@dataclasses.dataclass
class ChannelData:
    """One channel of a record: samples from the trigger on, gaps filled by interpolation."""

    samples: Array
    sample_rate_hz: float
    range_min: float
    range_max: float
    missing_samples: int = 0
    lost_blocks: int = 0
    ended: bool = True  # its end_of_record block came

    @property
    def duration_s(self) -> float:
        return self.samples.size / self.sample_rate_hz if self.sample_rate_hz > 0 else 0.0


@dataclasses.dataclass
class Record:
    """One acquisition record (a cut), assembled."""

    record_id: str
    panel: int
    hole: int
    cut: int
    start_stamp_ns: int
    channels: dict[str, ChannelData]
    complete: bool = True
    incomplete_reason: str = ''
    refused_blocks: tuple[str, ...] = ()  # blocks not assembled, and why (the record is not valid)


@dataclasses.dataclass
class _OpenRecord:
    first: Block
    last_activity_s: float | None  # None: received before the clock ran
    blocks: dict[str, dict[int, Block]] = dataclasses.field(
        default_factory=lambda: {channel: {} for channel in CHANNELS})
    ended: set[str] = dataclasses.field(default_factory=set)
    refused: list[str] = dataclasses.field(default_factory=list)


def _assemble_channel(blocks: dict[int, Block], ended: bool) -> ChannelData:
    ordered = [blocks[index] for index in sorted(blocks)]
    if not ordered:
        return ChannelData(np.zeros(0), 0.0, 0.0, 0.0, ended=False)
    block_size = max(b.data.size for b in ordered)
    total = max(b.first_sample_index + b.data.size for b in ordered)
    samples = np.empty(total)
    have = np.zeros(total, dtype=bool)
    lost_blocks = 0
    covered = 0
    for block in ordered:
        start, stop = block.first_sample_index, block.first_sample_index + block.data.size
        if start > covered:
            lost_blocks += math.ceil((start - covered) / max(block_size, 1))
        samples[start:stop] = block.data
        have[start:stop] = True
        covered = max(covered, stop)
    missing = int(total - np.count_nonzero(have))
    if missing and missing < total:
        where = np.flatnonzero(have)
        holes = np.flatnonzero(~have)
        samples[holes] = np.interp(holes, where, samples[where])
    first = ordered[0]
    return ChannelData(samples, float(first.sample_rate_hz), float(first.range_min), float(first.range_max),
                       missing_samples=missing, lost_blocks=lost_blocks, ended=ended)


class RecordAssembler:
    """Collects blocks into records; bounded memory.

    Args:
        max_open_records: records assembled at once; a new one beyond closes the oldest as incomplete
            (see :meth:`take_evicted`).
        remembered_records: ids of closed records kept, so that their late blocks are dropped
            instead of opening a record that would never complete.

    >>> assembler = RecordAssembler()
    >>> blocks = [Block(c, 1000.0, 0, 'r1', 1, 5, 1, True, -1.0, 1.0, np.zeros(8, np.float32))
    ...           for c in CHANNELS]
    >>> [assembler.add(b) is None for b in blocks]
    [True, True, True, True, False]
    """

    def __init__(self, *, max_open_records: int = 4, remembered_records: int = 256,
                 max_record_s: float = 120.0) -> None:
        if max_open_records < 1:
            raise ValueError('max_open_records must be at least 1')
        self.max_open_records = max_open_records
        self.max_record_s = max_record_s
        self._open: collections.OrderedDict[str, _OpenRecord] = collections.OrderedDict()
        self._closed: collections.deque[str] = collections.deque(maxlen=remembered_records)
        self._evicted: list[Record] = []

    @property
    def open_records(self) -> tuple[str, ...]:
        return tuple(self._open)

    def add(self, block: Block, *, now_s: float | None = 0.0) -> Record | None:
        """Take one block (received at ``now_s``); the record once every channel has ended, else None.

        ``now_s`` None means the clock has not started (a ``use_sim_time`` node before its first /clock):
        the record's wait is then counted from the first :meth:`close_stale` that knows the time. Blocks
        without a record id (free-running) and late blocks of closed records are ignored.
        """
        if not block.record_id or block.record_id in self._closed or block.channel not in CHANNELS:
            return None
        record = self._open.get(block.record_id)
        if record is None:
            while len(self._open) >= self.max_open_records:
                oldest = next(iter(self._open))
                self._evicted.append(self._close(
                    oldest, f'closed when more than {self.max_open_records} records were open'))
            record = self._open[block.record_id] = _OpenRecord(block, now_s)
        record.last_activity_s = now_s
        problem = self._block_problem(block, record.blocks[block.channel])
        if problem:
            # Kept out of the samples (a NaN or a wild index would poison them) but named: the
            # record's signals cannot be trusted, so its features are published as not valid.
            record.refused.append(f'{block.channel}: block at sample {block.first_sample_index} refused: {problem}')
        else:
            record.blocks[block.channel].setdefault(block.first_sample_index, block)
        if block.end_of_record:
            record.ended.add(block.channel)
        if len(record.ended) == len(CHANNELS):
            return self._close(block.record_id, '')
        return None

    def _block_problem(self, block: Block, earlier: dict[int, Block]) -> str:
        """Why a block cannot be assembled ('' if it can)."""
        rate = block.sample_rate_hz
        if not (math.isfinite(rate) and 0.0 < rate <= 1e7):
            return f'sample rate {rate!r} Hz'
        if earlier and (other := next(iter(earlier.values())).sample_rate_hz) != rate:
            return f'sample rate {rate:g} Hz, the channel\'s earlier blocks {other:g} Hz'
        if block.first_sample_index + block.data.size > self.max_record_s * rate:
            return (f'{block.first_sample_index + block.data.size} samples reach beyond the longest record '
                    f'({self.max_record_s:g} s)')
        if not np.all(np.isfinite(block.data)):
            return f'{int(np.count_nonzero(~np.isfinite(block.data)))} non-finite samples'
        return ''

    def close(self, record_id: str, reason: str = 'closed before its end') -> Record | None:
        """Force-close an open record as incomplete (None if it is not open)."""
        return self._close(record_id, reason) if record_id in self._open else None

    def close_stale(self, now_s: float, timeout_s: float) -> list[Record]:
        """Close, as incomplete, every record without a block for more than ``timeout_s`` before ``now_s``."""
        stale = []
        for record_id, record in self._open.items():
            # Not yet timed, or timed before the clock went back (a bag played again): timed from now.
            if record.last_activity_s is None or record.last_activity_s > now_s:
                record.last_activity_s = now_s
            elif now_s - record.last_activity_s > timeout_s:
                stale.append(record_id)
        return [self._close(rid, f'no block for {timeout_s:g} s') for rid in stale]

    def take_evicted(self) -> list[Record]:
        """The records closed to keep memory bounded since the last call."""
        evicted, self._evicted = self._evicted, []
        return evicted

    def _close(self, record_id: str, reason: str) -> Record:
        record = self._open.pop(record_id)
        self._closed.append(record_id)
        channels = {c: _assemble_channel(record.blocks[c], c in record.ended) for c in CHANNELS}
        starts = [min(bs.values(), key=lambda b: b.first_sample_index) for bs in record.blocks.values() if bs]
        start_ns = min((b.stamp_ns - round(b.first_sample_index * 1e9 / b.sample_rate_hz) for b in starts),
                       default=record.first.stamp_ns)
        complete = len(record.ended) == len(CHANNELS)
        if not complete:
            unended = ', '.join(c for c in CHANNELS if c not in record.ended)
            reason = f'{reason}; no end of record on {unended}'
        first = record.first
        return Record(record_id, first.panel, first.hole, first.cut, start_ns, channels,
                      complete=complete, incomplete_reason='' if complete else reason,
                      refused_blocks=tuple(record.refused))


# -- descriptors


def describe_time_domain(values: Array) -> Array:
    """The eight ``TD_STATS`` of ``values``; zeros where undefined (empty or constant input).

    >>> t = np.arange(10000) / 10000.0
    >>> (np.round(describe_time_domain(2.0 * np.sin(2 * np.pi * 50 * t)), 3) + 0.0).tolist()  # + 0.0: no -0.0
    [0.0, 1.414, 2.0, 0.0, 1.5, 2.0, 4.0, 1.414]
    """
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return np.zeros(len(TD_STATS))
    with np.errstate(all='ignore'):  # overflow and nan come out as 0 (_finite)
        return _time_domain(x)


def _time_domain(x: Array) -> Array:
    mean = float(np.mean(x))
    deviation = x - mean
    m2 = float(np.mean(deviation * deviation))
    rms = math.sqrt(float(np.mean(x * x)))
    peak = float(np.max(np.abs(x)))
    spread = float(np.max(x) - np.min(x))
    # A constant signal (to rounding) has no shape: skewness and kurtosis are 0, not noise/noise.
    if math.sqrt(m2) > 1e-12 * max(abs(mean), peak) and spread > 0.0:
        d2 = deviation * deviation
        skewness = float(np.mean(d2 * deviation)) / m2**1.5
        kurtosis = float(np.mean(d2 * d2)) / m2**2
    else:
        m2, skewness, kurtosis = 0.0, 0.0, 0.0
    crest = peak / rms if rms > 0.0 else 0.0
    return _finite(np.array([mean, rms, m2, skewness, kurtosis, peak, spread, crest]))


def describe_spectrum(frequencies_hz: Array, psd: Array) -> Array:
    """The ``SPECTRUM_STATS`` of a PSD (or a band of it): the eight of its values, peak frequency, centroid."""
    if psd.size == 0:
        return np.zeros(len(SPECTRUM_STATS))
    total = float(np.sum(psd))
    peak_hz = float(frequencies_hz[int(np.argmax(psd))])
    centroid = float(np.sum(frequencies_hz * psd)) / total if total > 0.0 else 0.0
    return _finite(np.concatenate([describe_time_domain(psd), [peak_hz, centroid]]))


def psd_length(sample_rate_hz: float, config: FeatureConfig = DEFAULT_CONFIG) -> int:
    """The FFT length at a sample rate: the power of 2 at or above ``psd_segment_s`` of samples.

    >>> psd_length(25600.0), psd_length(10000.0), psd_length(1000.0)
    (4096, 2048, 256)
    """
    return 2 ** max(3, math.ceil(math.log2(max(sample_rate_hz * config.psd_segment_s, 1.0)) - 1e-9))


def welch_psd(values: Array, sample_rate_hz: float, config: FeatureConfig = DEFAULT_CONFIG) -> tuple[Array, Array]:
    """(frequencies Hz, PSD) on the rate's fixed frequency grid; segments shorter than it are zero-padded."""
    nfft = psd_length(sample_rate_hz, config)
    frequencies = np.arange(nfft // 2 + 1) * sample_rate_hz / nfft
    if values.size < 8:
        return frequencies, np.zeros(frequencies.size)
    nperseg = min(values.size, nfft)
    with np.errstate(all='ignore'):
        _, psd = sps.welch(values, fs=sample_rate_hz, nperseg=nperseg, noverlap=nperseg // 2, nfft=nfft)
    return frequencies, _finite(np.asarray(psd, dtype=np.float64))


def band_edges_hz(channel: str, sample_rate_hz: float,
                  config: FeatureConfig = DEFAULT_CONFIG) -> dict[str, tuple[float, float]]:
    """The PSD bands of a channel, name -> [low, high) Hz (the last band includes Nyquist).

    >>> band_edges_hz('accel_z', 25600.0)['tooth']
    (155.93333333333334, 175.93333333333334)
    """
    nyquist = sample_rate_hz / 2.0
    if channel.startswith('accel'):
        width, spindle, tooth = config.line_half_width_hz, config.spindle_hz, config.tooth_hz
        return {'mode': (5.0, 60.0),
                'spindle': (spindle - width, spindle + width),
                'tooth': (tooth - width, tooth + width),
                'spindle_h3': (3 * spindle - width, 3 * spindle + width),
                'tooth_h2': (2 * tooth - width, 2 * tooth + width),
                'tooth_h3': (3 * tooth - width, 3 * tooth + width),
                'effector': (1000.0, 5000.0),
                'high': (5000.0, nyquist)}
    if channel == 'ae_rms':
        return {'low': (0.0, 20.0), 'mid': (20.0, 200.0), 'high': (200.0, 1000.0), 'top': (1000.0, nyquist)}
    return {'low': (0.0, 10.0), 'mid': (10.0, 100.0), 'high': (100.0, nyquist)}


def hole_position(hole: int, columns: int) -> tuple[int, int]:
    """(row, column), both 1-based, of a hole numbered row by row from 1 (0, 0 for hole 0).

    >>> hole_position(1, 11), hole_position(11, 11), hole_position(13, 11)
    ((1, 1), (1, 11), (2, 2))
    """
    if hole < 1 or columns < 1:
        return 0, 0
    row, column = divmod(hole - 1, columns)
    return row + 1, column + 1


def feature_names() -> tuple[str, ...]:
    """Every feature's name, in the order of :attr:`RecordFeatures.values` (the same on every call)."""
    names: list[str] = []
    for channel in CHANNELS:
        names += [f'{channel}.td.{stat}' for stat in TD_STATS]
        names += [f'{channel}.psd.{stat}' for stat in SPECTRUM_STATS]
        for band in CHANNEL_BANDS[channel]:
            names += [f'{channel}.psd.band_{band}.{stat}' for stat in SPECTRUM_STATS]
        names.append(f'{channel}.time_to_peak_s')
        names += [f'{channel}.{extra}' for extra in CHANNEL_EXTRAS.get(channel, ())]
    names += CUT_FEATURES
    return tuple(names)


def _finite(values: Array) -> Array:
    return np.nan_to_num(values, nan=0.0, posinf=0.0, neginf=0.0)


# -- segmentation


@dataclasses.dataclass(frozen=True)
class Segmentation:
    """Where the phases of a record are, s from its start (nan where not found)."""

    clamp_end_s: float = math.nan
    feed_start_s: float = math.nan
    feed_end_s: float = math.nan
    cut_start_s: float = math.nan
    cut_end_s: float = math.nan
    feed_rate_mm_per_s: float = math.nan
    stroke_depth_mm: float = math.nan
    cut_start_stroke_mm: float = math.nan
    onset_channel: str = ''
    issues: tuple[str, ...] = ()

    @property
    def found(self) -> bool:
        return math.isfinite(self.cut_start_s) and math.isfinite(self.cut_end_s)

    @property
    def time_in_cut_s(self) -> float:
        return self.cut_end_s - self.cut_start_s if self.found else 0.0


def _odd(samples: float, at_least: int = 3) -> int:
    n = max(round(samples), at_least)
    return n if n % 2 else n + 1


def _runs(mask: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """[start, stop) of every run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def _moving_average(values: Array, window: int) -> Array:
    if window <= 1 or values.size < window:
        return values
    padded = np.pad(values, (window // 2, window - 1 - window // 2), mode='edge')
    sums = np.cumsum(np.concatenate([[0.0], padded]))
    return (sums[window:] - sums[:-window]) / window


def _first_held(above: npt.NDArray[np.bool_], hold: int) -> int:
    """The first index from which ``above`` holds for ``hold`` samples, or -1."""
    if above.size < hold:
        return -1
    counts = np.cumsum(np.concatenate([[0], above.astype(np.int64)]))
    held = np.flatnonzero(counts[hold:] - counts[:-hold] == hold)
    return int(held[0]) if held.size else -1


def _encoder_phases(encoder: ChannelData, config: FeatureConfig) -> tuple[dict[str, float], list[str]]:
    rate, position = encoder.sample_rate_hz, encoder.samples
    if position.size < 4 * _odd(config.velocity_window_s * rate if rate > 0 else 0):
        return {}, ['encoder: too few samples to segment the cut']
    window = _odd(config.velocity_window_s * rate)
    velocity = sps.savgol_filter(position, window, 1, deriv=1, delta=1.0 / rate)
    t = np.arange(position.size) / rate
    issues: list[str] = []
    phases: dict[str, float] = {}

    # The clamp step: the foot's seating raises the reading by foot_travel_mm at the start.
    rise = position - np.median(position[: max(window // 2, 1)])
    early = t <= 2.5 * config.clamp_time_s
    half = np.flatnonzero(early & (rise > 0.5 * config.foot_travel_mm))
    search_from = 0
    if half.size:
        fast = np.flatnonzero((t > t[half[0]]) & (velocity > 0.5 * config.rapid_speed_mm_per_s))
        stop = int(fast[0]) if fast.size else int(np.flatnonzero(early)[-1]) + 1
        end = half[0] + int(np.argmin(velocity[half[0]:stop])) if stop > half[0] else int(half[0])
        # The slope's window reaches the rapid half a window after the seating ends.
        end = min(end + window // 2, position.size - 1)
        phases['clamp_end_s'] = float(t[end])
        search_from = end
    else:
        issues.append('encoder: no clamp step found')

    # The feed: the longest run at the nominal feed rate after the clamp.
    feed = config.feed_mm_per_s
    at_feed = np.abs(velocity - feed) < config.feed_tolerance * feed
    at_feed[:search_from] = False
    runs = [r for r in _runs(at_feed) if (r[1] - r[0]) / rate >= config.min_feed_s]
    if not runs:
        issues.append('encoder: no feed phase found (no run at the nominal feed rate)')
        return phases, issues
    start, stop = max(runs, key=lambda r: r[1] - r[0])
    core = slice(start + window // 2, stop - window // 2) if stop - start > 2 * window else slice(start, stop)
    slope, intercept = np.polyfit(t[core], position[core], 1)
    phases['feed_rate_mm_per_s'] = float(slope)
    phases['feed_start_s'] = float(t[start])
    feed_end = float(t[stop - 1])
    # The dwell after the feed: the reading stands still at the stroke's depth.
    after = np.arange(stop, min(stop + int(0.3 * rate), position.size))
    still = after[np.abs(velocity[after]) < 0.2 * feed]
    if still.size and slope > 0:
        level = float(np.median(position[still[: max(window, 3)]]))
        feed_end = float(np.clip((level - intercept) / slope, t[start], t[min(stop + window, t.size - 1)]))
        phases['stroke_depth_mm'] = level
    else:
        phases['stroke_depth_mm'] = float(position[stop - 1])
    phases['feed_end_s'] = feed_end
    phases['line_slope'], phases['line_intercept'] = float(slope), float(intercept)
    return phases, issues


def _onset(channel: ChannelData, feed_start_s: float, feed_end_s: float, config: FeatureConfig,
           *, lag_s: float = 0.0) -> float:
    """When ``channel`` first rises above its pre-feed baseline inside the feed, s (nan if never)."""
    rate, values = channel.sample_rate_hz, channel.samples
    if rate <= 0 or values.size == 0:
        return math.nan
    smoothed = _moving_average(values, max(round(config.smoothing_s * rate), 1))
    if lag_s > 0.0:
        window = _odd(0.02 * rate, at_least=5)
        if values.size > window:
            smoothed = (sps.savgol_filter(values, window, 2)
                        + lag_s * sps.savgol_filter(values, window, 2, deriv=1, delta=1.0 / rate))
    first_feed = max(math.ceil(feed_start_s * rate), 0)
    last_feed = min(int(feed_end_s * rate) + 1, values.size)
    base_from = max(first_feed - int(config.baseline_s * rate), 0)
    baseline = smoothed[base_from:first_feed]
    if baseline.size < 5 or last_feed <= first_feed:
        return math.nan
    level = float(np.median(baseline))
    sigma = 1.4826 * float(np.median(np.abs(baseline - level)))
    span = max(channel.range_max - channel.range_min, 1e-12)
    threshold = level + max(config.onset_sigma * sigma, 1e-4 * span)
    hold = max(round(config.onset_hold_s * rate), 1)
    index = _first_held(smoothed[first_feed:last_feed] > threshold, hold)
    return (first_feed + index) / rate if index >= 0 else math.nan


def segment(record: Record, config: FeatureConfig = DEFAULT_CONFIG,
            unfit_channels: Iterable[str] = ()) -> Segmentation:
    """The phases and the cutting region of a record, from its encoder, AE RMS and spindle power.

    Args:
        record: the assembled record.
        config: the cell's nominal values and the tuning.
        unfit_channels: channels with quality issues; the onset comes from AE RMS unless it is unfit,
            then from the spindle power.
    """
    phases, issues = _encoder_phases(record.channels['encoder'], config)
    if 'feed_end_s' not in phases:
        return Segmentation(clamp_end_s=phases.get('clamp_end_s', math.nan), issues=tuple(issues))
    unfit = set(unfit_channels)
    order = ['ae_rms', 'spindle_power']
    order.sort(key=lambda c: c in unfit)  # fit channels first, AE before power
    feed_start, feed_end = phases['feed_start_s'], phases['feed_end_s']
    cut_start, onset_channel = math.nan, ''
    for name in order:
        lag = config.power_lag_s if name == 'spindle_power' else 0.0
        cut_start = _onset(record.channels[name], feed_start, feed_end, config, lag_s=lag)
        if math.isfinite(cut_start):
            onset_channel = name
            break
    cut_end = feed_end
    if not math.isfinite(cut_start) or cut_end - cut_start < config.min_cut_s:
        issues.append('no cutting region found (AE RMS and spindle power stay at their pre-cut baseline '
                      'during the feed)')
        cut_start, cut_end = math.nan, math.nan
    start_stroke = (phases['line_intercept'] + phases['line_slope'] * cut_start
                    if math.isfinite(cut_start) else math.nan)
    return Segmentation(
        clamp_end_s=phases.get('clamp_end_s', math.nan), feed_start_s=feed_start, feed_end_s=feed_end,
        cut_start_s=cut_start, cut_end_s=cut_end, feed_rate_mm_per_s=phases['feed_rate_mm_per_s'],
        stroke_depth_mm=phases['stroke_depth_mm'], cut_start_stroke_mm=start_stroke,
        onset_channel=onset_channel, issues=tuple(issues))


# -- quality


def _longest_zero_run(values: Array) -> int:
    runs = _runs(values == 0.0)
    return max((stop - start for start, stop in runs), default=0)


def channel_issues(name: str, channel: ChannelData, config: FeatureConfig = DEFAULT_CONFIG) -> list[str]:
    """What is wrong with one channel's signal (empty if nothing)."""
    values = channel.samples
    if values.size == 0 or channel.sample_rate_hz <= 0:
        return [f'{name}: no samples']
    issues = []
    if channel.missing_samples:
        issues.append(f'{name}: dropout ({channel.lost_blocks} lost blocks, {channel.missing_samples} samples '
                      'missing)')
    span = max(channel.range_max - channel.range_min, 0.0)
    std = float(np.std(values))
    flat = std <= config.flat_relative_std * span or std == 0.0
    zeros = np.zeros(values.shape, dtype=bool)
    if flat:
        issues.append(f'{name}: flat (standard deviation {std:.3g} over the record: a disconnected sensor?)')
    elif np.any(values == 0.0):
        longest = _longest_zero_run(values)
        if longest >= max(config.min_zero_run_samples, config.zero_run_s * channel.sample_rate_hz):
            issues.append(f'{name}: dropout (a run of {longest / channel.sample_rate_hz:.3g} s of exact zeros)')
            zeros = values == 0.0  # a dropout's zeros are not saturation, though 0 may be a range limit
    if span > 0.0:
        tolerance = 1e-6 * span
        limits = (values <= channel.range_min + tolerance) | (values >= channel.range_max - tolerance)
        fraction = float(np.count_nonzero(limits & ~zeros)) / values.size
        if fraction > config.saturation_fraction:
            issues.append(f'{name}: saturated ({100.0 * fraction:.1f} % of samples at the range limits)')
    return issues


def check_quality(record: Record, config: FeatureConfig = DEFAULT_CONFIG) -> dict[str, list[str]]:
    """Issues per channel of a record, plus ``''`` for the record's own (incomplete)."""
    issues = {name: channel_issues(name, record.channels[name], config) for name in CHANNELS}
    issues[''] = ([] if record.complete else [f'record incomplete ({record.incomplete_reason})']) + list(
        record.refused_blocks)
    return issues


# -- features


@dataclasses.dataclass(frozen=True)
class RecordFeatures:
    """The features of one record and its signal-quality verdict."""

    record_id: str
    panel: int
    hole: int
    cut: int
    start_stamp_ns: int
    names: tuple[str, ...]
    values: Array
    signal_valid: bool
    quality_issues: tuple[str, ...]
    time_in_cut_s: float
    segmentation: Segmentation


def _channel_features(name: str, channel: ChannelData, segmentation: Segmentation, cut: int,
                      config: FeatureConfig) -> list[float]:
    bands = CHANNEL_BANDS[name]
    size = len(TD_STATS) + (1 + len(bands)) * len(SPECTRUM_STATS) + 1 + len(CHANNEL_EXTRAS.get(name, ()))
    rate = channel.sample_rate_hz
    if not segmentation.found or rate <= 0 or channel.samples.size == 0:
        return [0.0] * size
    first = min(max(math.ceil(segmentation.cut_start_s * rate), 0), channel.samples.size)
    last = min(int(segmentation.cut_end_s * rate) + 1, channel.samples.size)
    region = channel.samples[first:last]
    values = list(describe_time_domain(region))
    frequencies, psd = welch_psd(region, rate, config)
    values += list(describe_spectrum(frequencies, psd))
    edges = band_edges_hz(name, rate, config)
    for band in bands:
        low, high = edges[band]
        inside = (frequencies >= low) & ((frequencies < high) | ((high >= rate / 2.0) & (frequencies <= high)))
        values += list(describe_spectrum(frequencies[inside], psd[inside]))
    values.append(float(np.argmax(np.abs(region))) / rate if region.size else 0.0)
    if name in CHANNEL_EXTRAS:
        feed_start = int(segmentation.feed_start_s * rate)
        before = channel.samples[max(feed_start - int(config.baseline_s * rate), 0):max(feed_start, 0)]
        baseline = float(np.median(before)) if before.size else 0.0
        if name == 'spindle_power':
            # The transducer's lag carries the cut's energy past its end: integrate 5 time constants more.
            tail = min(last + int(5 * config.power_lag_s * rate), channel.samples.size)
            excess = float(np.sum(channel.samples[first:tail] - baseline)) / rate
            values += [baseline, excess, _specific_energy(channel, segmentation, baseline, cut, config)]
        else:
            values += [baseline, float(np.sum(region - baseline)) / rate]
    return values


def _specific_energy(channel: ChannelData, segmentation: Segmentation, baseline_w: float, cut: int,
                     config: FeatureConfig) -> float:
    """Power above idle at the feed's end over the cone's removal rate there, J/mm^3 (0: unknown).

    The transducer is a first-order lag: the true power is the reading plus tau times its slope.
    """
    rate = channel.sample_rate_hz
    stop = min(int(segmentation.feed_end_s * rate), channel.samples.size)
    start = max(stop - max(int(config.specific_energy_window_s * rate), 3), int(segmentation.cut_start_s * rate))
    # A first cut meets the pilot hole's edge at the surface, so its cone is as deep as the advance
    # past contact; a later cut meets the previous cone, whose depth the signals do not know.
    depth = segmentation.stroke_depth_mm - (segmentation.cut_start_stroke_mm if cut == 1 else 0.0)
    if stop - start < 3 or not math.isfinite(depth) or depth <= 0.0:
        return 0.0
    window = channel.samples[start:stop]
    slope, level = np.polyfit((np.arange(window.size) - (window.size - 1) / 2.0) / rate, window, 1)
    depth -= config.feed_mm_per_s * window.size / 2.0 / rate  # the stroke at the window's middle
    r, t = config.pilot_diameter_mm / 2.0, math.tan(math.radians(config.included_angle_deg) / 2.0)
    area = math.pi * (2.0 * r * t * depth + t**2 * depth**2)  # dV/dz of the cone there
    return float((level + config.power_lag_s * slope - baseline_w) / (area * config.feed_mm_per_s))


def extract_features(record: Record, config: FeatureConfig = DEFAULT_CONFIG) -> RecordFeatures:
    """Segment a record, compute its features and judge its signals.

    Every value is finite. An invalid record still gets every feature that could be computed
    (zeros for those that could not, e.g. all the signal features when no cutting region is found).
    """
    per_channel = check_quality(record, config)
    unfit = [name for name in CHANNELS if per_channel[name]]
    segmentation = segment(record, config, unfit)
    values: list[float] = []
    for name in CHANNELS:
        values += _channel_features(name, record.channels[name], segmentation, record.cut, config)
    row, column = hole_position(record.hole, config.columns)
    found = segmentation.found

    def known(value: float) -> float:
        return value if math.isfinite(value) else 0.0

    clamp_time = known(segmentation.clamp_end_s)
    values += [segmentation.time_in_cut_s, known(segmentation.cut_start_s) if found else 0.0,
               known(segmentation.feed_rate_mm_per_s), clamp_time, known(segmentation.stroke_depth_mm),
               known(segmentation.cut_start_stroke_mm), float(record.hole), float(row), float(column),
               float(record.cut)]
    issues = per_channel[''] + [issue for name in CHANNELS for issue in per_channel[name]]
    issues += list(segmentation.issues)
    array = _finite(np.asarray(values, dtype=np.float64))
    return RecordFeatures(
        record_id=record.record_id, panel=record.panel, hole=record.hole, cut=record.cut,
        start_stamp_ns=record.start_stamp_ns, names=feature_names(), values=array,
        signal_valid=not issues, quality_issues=tuple(issues), time_in_cut_s=segmentation.time_in_cut_s,
        segmentation=segmentation)
