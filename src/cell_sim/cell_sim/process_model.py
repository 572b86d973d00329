"""The process model: where each hole is, what error a cut makes, and the state of every hole.

Depth reached by cut n of hole i (paper eqs. 1, 4, 6):

    Y_n = T_n + B_i + L_n + Q_n (+ N_r for n > 1) - S_n

- B_i, systematic and the same for every cut of a hole: the tool calibration
  offset (first cuts mostly deeper than D1, paper Fig. 6), a smooth deflection
  that depends on the robots' pose at the hole, a per-panel offset, and the
  panel's condition;
- L_n, the small load-dependent part: the thrust at the target depth pushes
  the compliant robot back, so it differs between the cuts of a hole;
- Q_n, random (material), and N_r, the re-clamp error of later cuts;
- S_n, the spring-back: the CFRP recovers elastically once the tool leaves, so
  the cone left behind is shallower than the deepest point the tip reached.
  Part of it follows the local laminate's stiffness (the hole's, shared by its
  cuts; a stiffer batch on a drifted panel), the rest is resin and fibre angle.

What a sensor can see of these is the physics of ``signals.py``: the tool
first touches material (AE and power rise) when the tip reaches the surface
it meets (the pilot hole's edge on a first cut, the cone of the previous cut
after), so the drive's stroke at that moment reveals the surface-position
terms B_i + N_r, blurred by the edge's condition (chamfer, burr, resin:
``contact_stroke_mm``); L_n builds with the thrust and Q_n and S_n act at the bottom
of the cut, after contact: no signal sees Q_n, nor the part of S_n that is not the
laminate's stiffness. The stiffness itself is seen, not the spring-back: a stiffer
laminate takes more energy per mm^3 and gives more AE (``energy_factor`` and
``ae_factor`` carry it to the signals). The camera sees the
rim, whose definition in CFRP (rounding, resin, fraying) moves its edge from
the cone's geometric one (``rim_offset_mm``): the gauge's own error.

The robots' compliance at a hole also sets the frequency and damping of the
structural mode the accelerometers see, so the signals carry the information
behind B_i. Every draw is seeded by (scenario seed, panel, hole, cut): the
same hole gets the same errors whatever order the holes are cut in.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cell_sim.geometry import removal_area_mm2, top_diameter_mm
from cell_sim.scenario import Scenario

BAD_SIGNAL_KINDS = ('dropout', 'saturation', 'disconnected')
BAD_SIGNAL_CHANNELS = ('accel_z', 'accel_x', 'ae_rms', 'spindle_power')


@dataclasses.dataclass(frozen=True)
class HoleSite:
    """A pre-drilled hole: its number in the panel (1-based, row by row) and position."""

    panel: int
    hole: int
    row: int
    column: int
    # Position on the panel relative to hole 1, mm, and normalised to [-1, 1] over the panel.
    x_mm: float
    y_mm: float
    u: float
    v: float

    @property
    def hole_id(self) -> str:
        return f'p{self.panel:02d}_h{self.hole:02d}'


@dataclasses.dataclass(frozen=True)
class PoseEffects:
    """What the robots' configuration at a hole does to the cut."""

    compliance_ratio: float  # 1 = nominal
    deflection_mm: float
    mode_frequency_hz: float
    mode_damping_ratio: float


@dataclasses.dataclass(frozen=True)
class CutOutcome:
    """One cut, as the simulator knows it (the truth)."""

    site: HoleSite
    cut: int
    target_mm: float
    engage_depth_mm: float
    depth_mm: float
    systematic_mm: float
    load_mm: float
    random_mm: float
    reclamp_mm: float
    pose: PoseEffects
    energy_factor: float
    ae_factor: float
    bad_signal_kind: str
    bad_signal_channel: str
    signal_seed: int
    # Where the cutting edges first touch material, on the drive's stroke, mm, and how far the cone
    # springs back after the cut, mm.
    contact_stroke_mm: float
    springback_mm: float

    @property
    def offset_mm(self) -> float:
        """Depth reached minus target."""
        return self.depth_mm - self.target_mm

    @property
    def tip_offset_mm(self) -> float:
        """Deepest tip position minus target: where the tool tip really went relative to the drive's scale."""
        return self.depth_mm + self.springback_mm - self.target_mm

    @property
    def engaged_depth_mm(self) -> float:
        """The depth the signals see the tool cut to: its advance past the contact, from the engage depth."""
        return self.engage_depth_mm + self.target_mm - self.contact_stroke_mm


class ProcessModel:
    """The simulated cell's physics of depth, seeded by the scenario."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        rng = np.random.default_rng([scenario.seed, 1])
        self._panel_offsets_mm = rng.normal(0.0, scenario.errors.panel_offset_std_mm,
                                            size=scenario.layout.panels + 1)
        # A stream of its own, so the panel offsets above stay those of a scenario without batches.
        batches = np.random.default_rng([scenario.seed, 8])
        self._panel_stiffness = batches.normal(0.0, scenario.errors.panel_stiffness_std,
                                               size=scenario.layout.panels + 1)

    def site(self, panel: int, hole: int) -> HoleSite:
        """The hole ``hole`` (1-based, row by row) of ``panel`` (1-based)."""
        layout = self.scenario.layout
        if not 1 <= panel <= layout.panels:
            raise ValueError(f'panel {panel} is outside 1..{layout.panels}')
        if not 1 <= hole <= layout.holes_per_panel:
            raise ValueError(f'hole {hole} is outside 1..{layout.holes_per_panel}')
        row, column = divmod(hole - 1, layout.columns)
        u = 2.0 * column / max(layout.columns - 1, 1) - 1.0
        v = 2.0 * row / max(layout.rows - 1, 1) - 1.0
        return HoleSite(panel, hole, row, column, column * layout.pitch_x_mm, row * layout.pitch_y_mm, u, v)

    def pose_effects(self, site: HoleSite) -> PoseEffects:
        """Compliance, deflection and structural mode of the robots at a hole.

        The shape over the panel is smooth: the arm reaches further at larger
        x, and the wrist configuration changes across the rows.
        """
        shape = float(np.clip(0.6 * site.u + 0.3 * (2.0 * site.v**2 - 1.0) + 0.2 * site.u * site.v, -1.0, 1.0))
        errors, dynamics = self.scenario.errors, self.scenario.dynamics
        ratio = 1.0 + errors.compliance_variation * shape
        return PoseEffects(
            compliance_ratio=ratio,
            deflection_mm=errors.pose_deflection_mm * shape,
            mode_frequency_hz=dynamics.mode_frequency_hz / math.sqrt(ratio),
            mode_damping_ratio=dynamics.mode_damping_ratio * math.sqrt(ratio),
        )

    def systematic_mm(self, site: HoleSite) -> float:
        """B_i: calibration + pose deflection + panel offset + panel condition, mm."""
        condition = self.scenario.condition(site.panel)
        return (self.scenario.errors.calibration_offset_mm + self.pose_effects(site).deflection_mm
                + float(self._panel_offsets_mm[site.panel]) + condition.depth_offset_mm)

    def thrust_newton(self, depth_mm: float) -> float:
        """Thrust of the cone at full engagement to ``depth_mm``, N."""
        tool = self.scenario.tool
        return self.scenario.process.thrust_n_per_mm2 * float(removal_area_mm2(
            depth_mm, pilot_diameter_mm=tool.pilot_diameter_mm, included_angle_deg=tool.included_angle_deg))

    def cut(self, site: HoleSite, cut: int, target_mm: float, *, engage_depth_mm: float,
            tool_cuts_before: int = 0) -> CutOutcome:
        """The outcome of cut number ``cut`` of a hole whose cone is ``engage_depth_mm`` deep."""
        errors, signals = self.scenario.errors, self.scenario.signals
        condition = self.scenario.condition(site.panel)
        rng = np.random.default_rng([self.scenario.seed, site.panel, site.hole, cut, 2])
        pose = self.pose_effects(site)
        random_mm = float(rng.normal(0.0, errors.random_std_mm))
        reclamp_mm = float(rng.normal(0.0, errors.reclamp_std_mm)) if cut > 1 else 0.0
        load_mm = -errors.load_compliance_mm_per_n * pose.compliance_ratio * self.thrust_newton(target_mm)
        wear_rate = (condition.tool_wear_mm_per_cut if condition.tool_wear_mm_per_cut is not None
                     else errors.tool_wear_mm_per_cut)
        systematic_mm = self.systematic_mm(site) - wear_rate * tool_cuts_before
        kind, channel = '', ''
        if rng.random() < signals.bad_signal_fraction:
            kind = str(rng.choice(BAD_SIGNAL_KINDS))
            channel = str(rng.choice(BAD_SIGNAL_CHANNELS))
        variation = float(np.clip(1.0 + rng.normal(0.0, signals.energy_variation), 0.5, 1.5))
        signal_seed = int(rng.integers(0, 2**31 - 1))
        # The terms no signal sees in full, from a stream of their own (the draws above stay
        # those of a scenario without them).
        hidden = np.random.default_rng([self.scenario.seed, site.panel, site.hole, cut, 5])
        # The local laminate is the hole's, shared by its cuts. Its stiffness is seen by the cut's
        # energy and AE (a stiffer, fibre-rich laminate takes more to cut) and sets part of the
        # spring-back; the rest of the spring-back (resin, fibre angle) no signal sees.
        local = np.random.default_rng([self.scenario.seed, site.panel, site.hole, 7])
        springback_hole = float(local.normal(0.0, errors.springback_hole_std_mm))
        stiffness = float(np.clip(local.normal(0.0, errors.stiffness_std) + condition.stiffness_offset
                                  + self._panel_stiffness[site.panel], -0.5, 0.5))
        # The draw above is scaled, not redrawn: without a spread every draw stays the same.
        random_mm *= 1.0 + errors.random_spread_per_stiffness * abs(stiffness)
        # A local defect's scatter is a random material effect of its own (its own stream again).
        severity = self.defect_severity(site)
        if severity > 0.0:
            defect = np.random.default_rng([self.scenario.seed, site.panel, site.hole, cut, 10])
            random_mm += float(defect.normal(0.0, errors.defect_depth_std_mm * severity))
        springback_mm = max(0.0, float(errors.springback_mean_mm + springback_hole
                                       + errors.springback_per_stiffness_mm * stiffness
                                       + hidden.normal(0.0, errors.springback_std_mm)))
        energy_factor = (condition.energy_factor * variation * (1.0 + stiffness)
                         * (1.0 - errors.defect_energy * severity))
        ae_factor = condition.ae_factor * (1.0 + stiffness) * (1.0 + errors.defect_ae * severity)
        contact_std = errors.pilot_edge_std_mm if engage_depth_mm <= 0.0 else errors.cone_contact_std_mm
        contact_mm = float(hidden.normal(0.0, contact_std))
        tip_depth = target_mm + systematic_mm + load_mm + random_mm + reclamp_mm
        # A cut never makes a cone shallower: a target above it cuts air.
        depth = max(tip_depth - springback_mm, engage_depth_mm)
        return CutOutcome(
            site=site, cut=cut, target_mm=target_mm, engage_depth_mm=engage_depth_mm, depth_mm=depth,
            systematic_mm=systematic_mm, load_mm=load_mm, random_mm=random_mm, reclamp_mm=reclamp_mm,
            pose=pose, energy_factor=energy_factor, ae_factor=ae_factor,
            bad_signal_kind=kind, bad_signal_channel=channel, signal_seed=signal_seed,
            # The surface the tool meets is where the foot's reference puts it (B_i + N_r); the
            # load and the material terms act only once it cuts.
            contact_stroke_mm=engage_depth_mm + contact_mm - systematic_mm - reclamp_mm,
            springback_mm=max(0.0, min(springback_mm, tip_depth - engage_depth_mm)))

    def defect_severity(self, site: HoleSite) -> float:
        """How bad the hole's local defect is, 0 (none) to 1: the same for all its cuts."""
        errors = self.scenario.errors
        if errors.defect_fraction <= 0.0:
            return 0.0
        rng = np.random.default_rng([self.scenario.seed, site.panel, site.hole, 9])
        return float(rng.uniform(0.0, 1.0)) if rng.random() < errors.defect_fraction else 0.0

    def rim_offset_mm(self, site: HoleSite, cut: int) -> float:
        """How far outside the cone's geometric edge the rim a camera sees lies after ``cut``, mm.

        The rim of a countersink in CFRP is not a sharp edge: rounding, resin and frayed fibre ends
        move the visible boundary by tens of micrometres, differently at every hole and cut but the
        same for every image of one cut. It is the gauge's own error (depth = 0.42 x diameter).
        """
        rng = np.random.default_rng([self.scenario.seed, site.panel, site.hole, cut, 6])
        return float(rng.normal(0.0, self.scenario.camera.rim_definition_std_mm))

    def top_diameter_mm(self, depth_mm: float) -> float:
        tool = self.scenario.tool
        return top_diameter_mm(depth_mm, pilot_diameter_mm=tool.pilot_diameter_mm,
                               included_angle_deg=tool.included_angle_deg)


@dataclasses.dataclass
class HoleState:
    depth_mm: float = 0.0
    cuts: int = 0


class CellWorld:
    """The state of every hole of the campaign: what has been cut so far."""

    def __init__(self, model: ProcessModel) -> None:
        self.model = model
        self.holes: dict[tuple[int, int], HoleState] = {}
        self.tool_cuts = 0

    def state(self, panel: int, hole: int) -> HoleState:
        return self.holes.setdefault((panel, hole), HoleState())

    def cut(self, panel: int, hole: int, target_mm: float) -> CutOutcome:
        """Cut a hole to ``target_mm`` (the drive's target) and remember the new depth."""
        state = self.state(panel, hole)
        outcome = self.model.cut(self.model.site(panel, hole), state.cuts + 1, target_mm,
                                 engage_depth_mm=state.depth_mm, tool_cuts_before=self.tool_cuts)
        state.depth_mm = outcome.depth_mm
        state.cuts += 1
        self.tool_cuts += 1
        return outcome
