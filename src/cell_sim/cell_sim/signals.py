"""The signals of one cut, from its physics.

A record starts when the pressure foot starts to seat (the encoder's clamp
step is the acquisition trigger) and ends shortly after the drive is home:

    clamp | rapid approach | feed (cutting once the tip engages) | dwell | retract | post

The encoder measures the drive's stroke against the end-effector, not the
tool tip against the panel. The tool engages the material at the cut's
contact stroke (the surface it meets, seen through the foot's reference, with
the edge's condition) and the tip goes on to the depth reached plus the
spring-back (which no signal sees). While it cuts:

- removal rate MRR = A(z) v_f (A = dV/dz of the cone, v_f the feed);
- thrust = k A(z); spindle power = idle + e MRR through a first-order lag;
- AE RMS = baseline + g MRR^p plus fibre-fracture bursts;
- accelerometers: spindle and tooth-passing lines with harmonics, scaled by
  thrust, plus the robot's structural mode (pose-dependent frequency and
  damping) and the end-effector resonance, excited by the thrust;
- the linear encoder shows the clamp step and the stroke.

A few cuts are given bad signals on purpose (dropout, saturation, a
disconnected channel), as the paper excluded holes for bad signal quality.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.typing as npt

from cell_sim.geometry import removal_area_mm2
from cell_sim.process_model import CutOutcome
from cell_sim.scenario import Scenario

Array = npt.NDArray[np.float64]
CHANNELS = ('accel_z', 'accel_x', 'ae_rms', 'spindle_power', 'encoder')
POST_RECORD_S = 0.1
# Input ranges of the channels but the accelerometers (whose range the scenario sets).
RANGES = {'ae_rms': (0.0, 10.0), 'spindle_power': (0.0, 5000.0), 'encoder': (-50.0, 50.0)}
UNITS = {'accel_z': 'm/s^2', 'accel_x': 'm/s^2', 'ae_rms': 'V', 'spindle_power': 'W', 'encoder': 'mm'}


@dataclasses.dataclass(frozen=True)
class Timeline:
    """The phases of a record, s from its start."""

    clamp_end_s: float
    feed_start_s: float
    feed_end_s: float
    dwell_end_s: float
    retract_end_s: float
    end_s: float


def timeline(scenario: Scenario, target_mm: float) -> Timeline:
    """When each phase of a cut to ``target_mm`` (drive scale) begins and ends."""
    process = scenario.process
    clamp_end = process.clamp_time_s
    feed_start = clamp_end + (-process.home_position_mm - process.approach_gap_mm) / process.rapid_speed_mm_per_s
    feed_end = feed_start + (target_mm + process.approach_gap_mm) / process.feed_mm_per_s
    dwell_end = feed_end + process.dwell_s
    retract_end = dwell_end + (target_mm - process.home_position_mm) / process.rapid_speed_mm_per_s
    return Timeline(clamp_end, feed_start, feed_end, dwell_end, retract_end, retract_end + POST_RECORD_S)


def stroke_mm(scenario: Scenario, target_mm: float, times_s: Array) -> Array:
    """The drive's position (tool tip on the drive's scale, mm below the surface) at ``times_s``."""
    process, phases = scenario.process, timeline(scenario, target_mm)
    home, gap = process.home_position_mm, -process.approach_gap_mm
    return np.interp(
        times_s,
        [0.0, phases.clamp_end_s, phases.feed_start_s, phases.feed_end_s, phases.dwell_end_s,
         phases.retract_end_s, phases.end_s],
        [home, home, gap, target_mm, target_mm, home, home])


def _times(rate_hz: float, duration_s: float) -> Array:
    return np.arange(math.ceil(duration_s * rate_hz)) / rate_hz


def cutting_state(scenario: Scenario, cut: CutOutcome, times_s: Array) -> tuple[Array, Array]:
    """(removal rate mm^3/s, thrust N) at ``times_s``: nonzero while the tool advances in material.

    From its contact on, the tool cuts as deep into the cone as the stroke has advanced past the
    contact stroke: what the signals know of the depth is where the material began.
    """
    tool, process = scenario.tool, scenario.process
    stroke = stroke_mm(scenario, cut.target_mm, times_s)
    phases = timeline(scenario, cut.target_mm)
    feeding = (times_s >= phases.feed_start_s) & (times_s < phases.feed_end_s)
    in_material = feeding & (stroke > cut.contact_stroke_mm)
    depth = cut.engage_depth_mm + np.maximum(stroke - cut.contact_stroke_mm, 0.0)
    area = np.where(in_material, removal_area_mm2(
        depth, pilot_diameter_mm=tool.pilot_diameter_mm, included_angle_deg=tool.included_angle_deg), 0.0)
    return area * process.feed_mm_per_s, area * process.thrust_n_per_mm2


def _lag(values: Array, rate_hz: float, tau_s: float) -> Array:
    if tau_s <= 0.0:
        return values
    # scipy.signal takes ~1.1 CPU s to import; the spindle drive uses this module for its timeline only.
    from scipy import signal as sps  # noqa: PLC0415

    alpha = 1.0 - math.exp(-1.0 / (tau_s * rate_hz))
    filtered, _ = sps.lfilter([alpha], [1.0, alpha - 1.0], values, zi=[values[0] * (1.0 - alpha)])
    return np.asarray(filtered)


def _resonance(excitation: Array, rate_hz: float, frequency_hz: float, damping: float) -> Array:
    """White-noise excitation through a resonance (a peaking filter of quality 1 / (2 damping))."""
    from scipy import signal as sps  # noqa: PLC0415 (as in _lag)

    frequency_hz = min(frequency_hz, 0.45 * rate_hz)
    b, a = sps.iirpeak(frequency_hz, 1.0 / (2.0 * damping), fs=rate_hz)
    return np.asarray(sps.lfilter(b, a, excitation))


def _accelerometer(scenario: Scenario, cut: CutOutcome, rate_hz: float, duration_s: float,
                   rng: np.random.Generator, *, line_weight: float, mode_weight: float) -> Array:
    signals, dynamics, process = scenario.signals, scenario.dynamics, scenario.process
    t = _times(rate_hz, duration_s)
    _, thrust = cutting_state(scenario, cut, t)
    thrust = _lag(thrust, rate_hz, 0.005)
    spindle_hz = process.spindle_speed_rpm / 60.0
    tooth_hz = spindle_hz * scenario.tool.flutes
    lines = np.zeros_like(t)
    for harmonic in range(1, signals.accel_harmonics + 1):
        spindle = (signals.accel_baseline_m_s2 + 0.3 * signals.accel_line_gain * thrust) / harmonic
        tooth = signals.accel_line_gain * thrust / harmonic
        lines += spindle * np.sin(2 * math.pi * spindle_hz * harmonic * t + rng.uniform(0, 2 * math.pi))
        lines += tooth * np.sin(2 * math.pi * tooth_hz * harmonic * t + rng.uniform(0, 2 * math.pi))
    excitation = rng.normal(0.0, 1.0, t.size) * (signals.accel_mode_gain * thrust + 0.05)
    structure = _resonance(excitation, rate_hz, cut.pose.mode_frequency_hz, cut.pose.mode_damping_ratio)
    effector = _resonance(excitation, rate_hz, dynamics.effector_mode_hz, dynamics.effector_damping_ratio)
    noise = rng.normal(0.0, signals.accel_noise_m_s2, t.size)
    return line_weight * lines + mode_weight * (structure + 0.5 * effector) + noise


def synthesize(scenario: Scenario, cut: CutOutcome, rates_hz: dict[str, float]) -> dict[str, Array]:
    """Every channel of one cut's record, sampled at ``rates_hz`` (channel -> Hz)."""
    signals, process = scenario.signals, scenario.process
    rng = np.random.default_rng(cut.signal_seed)
    duration = timeline(scenario, cut.target_mm).end_s
    out: dict[str, Array] = {}

    rate = rates_hz['accel_z']
    out['accel_z'] = _accelerometer(scenario, cut, rate, duration, rng, line_weight=1.0, mode_weight=1.0)
    rate = rates_hz['accel_x']
    out['accel_x'] = _accelerometer(scenario, cut, rate, duration, rng, line_weight=0.4, mode_weight=1.8)

    rate = rates_hz['ae_rms']
    t = _times(rate, duration)
    mrr, _ = cutting_state(scenario, cut, t)
    ae = signals.ae_baseline_v + cut.ae_factor * signals.ae_gain_v * mrr**signals.ae_exponent
    cutting_s = np.count_nonzero(mrr) / rate
    bursts = np.zeros_like(t)
    for _ in range(rng.poisson(signals.ae_burst_rate_per_s * cutting_s)):
        start = rng.choice(np.flatnonzero(mrr))
        span = np.arange(start, min(start + int(8 * signals.ae_burst_decay_s * rate), t.size))
        bursts[span] += rng.exponential(signals.ae_burst_amplitude_v) * np.exp(
            -(span - start) / (signals.ae_burst_decay_s * rate))
    out['ae_rms'] = np.maximum(ae + bursts + rng.normal(0.0, signals.ae_noise_v, t.size), 0.0)

    rate = rates_hz['spindle_power']
    t = _times(rate, duration)
    mrr, _ = cutting_state(scenario, cut, t)
    power = signals.idle_power_w + signals.specific_energy_j_per_mm3 * cut.energy_factor * mrr
    out['spindle_power'] = _lag(power, rate, signals.power_lag_s) + rng.normal(0.0, signals.power_noise_w, t.size)

    rate = rates_hz['encoder']
    t = _times(rate, duration)
    seat = process.foot_travel_mm * 0.5 * (1.0 + np.cos(math.pi * np.clip(t / process.clamp_time_s, 0.0, 1.0)))
    out['encoder'] = stroke_mm(scenario, cut.target_mm, t) - seat + rng.normal(0.0, signals.encoder_noise_mm, t.size)

    for channel, values in out.items():
        low, high = channel_range(scenario, channel)
        out[channel] = np.clip(values, low, high)
    if cut.bad_signal_kind:
        corrupt(scenario, out, cut.bad_signal_kind, cut.bad_signal_channel, rng)
    return out


def channel_range(scenario: Scenario, channel: str) -> tuple[float, float]:
    """The input range of a channel; values at either end are saturated."""
    if channel.startswith('accel'):
        limit = scenario.signals.accel_range_m_s2
        return -limit, limit
    return RANGES[channel]


def corrupt(scenario: Scenario, channels: dict[str, Array], kind: str, channel: str,
            rng: np.random.Generator) -> None:
    """Give one channel a bad signal: a dropout to zero, saturation, or a disconnected (flat) line."""
    values = channels[channel]
    if kind == 'dropout':
        start = int(rng.uniform(0.3, 0.5) * values.size)
        values[start:start + int(rng.uniform(0.2, 0.4) * values.size)] = 0.0
    elif kind == 'saturation':
        low, high = channel_range(scenario, channel)
        gain = 2.0 * max(high, -low) / max(float(np.max(np.abs(values))), 1e-9)
        channels[channel] = np.clip(values * gain, low, high)
    elif kind == 'disconnected':
        channels[channel] = np.full_like(values, float(values[0]))
    else:
        raise ValueError(f'unknown bad-signal kind {kind!r}')
