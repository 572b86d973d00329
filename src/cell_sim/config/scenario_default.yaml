# The default scenario of the simulated cell: every constant of the process
# model, with its unit. A user scenario file names only what it changes; it
# is merged over this one (see cell_sim/scenario.py).
seed: 2022                         # seeds every random draw of the campaign

layout:                            # the CFRP panels and their pre-drilled holes (paper 4.2)
  panels: 7                        # panels in a campaign
  rows: 4                          # hole rows per panel (y)
  columns: 11                      # hole columns per panel (x)
  pitch_x_mm: 25.0                 # hole spacing along x, mm
  pitch_y_mm: 45.0                 # hole spacing along y, mm
  thickness_mm: 7.0                # panel thickness, mm
  fixture_x_mm: 1200.0             # position of hole 1 in the cell frame, mm
  fixture_y_mm: -300.0
  fixture_z_mm: 900.0

tool:                              # the two-flute countersink tool
  pilot_diameter_mm: 4.8           # diameter of the pre-drilled hole, mm
  included_angle_deg: 100.0        # cone angle, deg
  flutes: 2

process:                           # the machining parameters and the feed drive
  spindle_speed_rpm: 4978.0        # rev/min: 82.97 Hz spindle line, 165.9 Hz tooth passing
  feed_rate_mm_per_min: 298.0      # feed while cutting, mm/min (4.97 mm/s)
  clamp_force_newton: 500.0        # pressure-foot force, N
  home_position_mm: -5.0           # drive home: tool tip this far above the surface, mm
  approach_gap_mm: 0.5             # rapid approach stops this far above the surface, mm
  rapid_speed_mm_per_s: 25.0       # drive speed outside the cut, mm/s
  dwell_s: 0.05                    # dwell at full depth, s
  foot_travel_mm: 3.0              # encoder travel while the pressure foot seats, mm
  clamp_time_s: 0.4                # time for the foot to seat and reach the force, s
  thrust_n_per_mm2: 1.8            # thrust per mm^2 of removal area dV/dz, N/mm^2

# The error budget: the depth a cut reaches, Y = T + B_i + L_n + Q_n (+ N_r after a re-clamp) - S_n.
# Each term, its cause, its size here, and what can see it (the system under test has the DAQ's
# signals and the camera, never the truth):
#
# | term                          | physical cause                                  | size (mm)          | observability |
# |-------------------------------|-------------------------------------------------|--------------------|---------------|
# | B: calibration offset         | tool length / cone apex against the foot's zero | +0.21              | constant; the contact stroke (AE and power rise) shows it, blurred by the edge |
# | B: pose deflection            | robot stiffness over the panel under the clamp  | 0.08 x shape(u, v) | hole position features; the structural mode's frequency (accelerometers); the contact stroke |
# | B: panel offset               | fixture, laminate thickness, anvil support      | 0.010 std / panel  | only the contact stroke, blurred by the edge (0.025) |
# | L: thrust push-back           | compliance x thrust at the target (differs by cut) | -0.015 .. -0.03 | thrust through the accelerometer lines and the power; the encoder cannot (it measures the drive against the end-effector) |
# | Q: random material            | local fibre/resin content, compaction            | 0.025 std         | none |
# | S: spring-back, stiffness part | elastic recovery of the cone: a stiffer, fibre-rich laminate recovers more | 0.7 x stiffness (stiffness 0.06 std by hole: 0.042 std) | the cut's specific energy (power over removal rate: the stiffer laminate takes more energy per mm^3) and the AE level; the same for the hole's cuts |
# | S: spring-back, the rest      | resin, fibre angle, and from cut to cut          | mean 0.08; 0.025 std by hole, 0.008 by cut | none (the signals see where the tip went, not where the cone settles) |
# | batch (panel_conditions)      | a stiffer material batch (panel 5)              | stiffness +0.10: spring-back +0.07 | energy x1.1 x1.1, AE x1.3 x1.1: the specific energy and the AE level show it |
# | batch of every panel (off)    | cure, fibre volume fraction of each panel's laminate | stiffness 0 std / panel (0.05: spring-back 0.035) | as the laminate's stiffness: specific energy and AE |
# | Q's spread with the laminate (off) | an off-nominal laminate (resin-starved or rich) cuts less predictably | Q std x (1 + 0 x abs(stiffness)) | its size none; the stiffness it grows with, as above |
# | Q: local defect (off)         | porosity, a resin pocket, an inner delamination at a fraction of the holes: unsupported plies give under the cone | 0 std x severity (0..1), at 0 of the holes | its size none; that it is there: less energy per mm^3, louder AE (x (1 - 0 s), x (1 + 0 s)) |
# | N_r: re-clamp                 | the foot re-seats between cuts                  | 0.010 std          | the contact stroke of the later cut |
# | contact jitter (not a depth)  | the pilot hole's edge: chamfer, burr, resin     | 0.025 std (cut 1), 0.01 (later) | blurs the contact stroke: where cutting starts is not where the surface is |
# | camera gauge (a reading)      | rim rounding, resin, fraying of the CFRP rim    | 0.024 std radial = 0.020 depth | none (the paper's +-0.05 mm); repeated images of one cut share it |
# | tool wear (off)               | flank wear shortens the tool                    | 0 per cut          | the power per volume rises with wear |
#
# B and the hole's spring-back are the same for both cuts of a hole, so the two-step correction
# cancels them; what the models must learn is most of B (pose, panel) and the stiffness part of S,
# and what no signal sees (Q, the rest of S: 0.035 mm per cut) they cannot.
#
# At these values (cell_campaign.process_study; bench/process_bench.py prints them for seeds 0-4,
# test_process_calibration.py checks seed 0): 64-68 % of first cuts deeper than D1, E2 std
# 0.042-0.045 mm and every final depth within +-0.2 mm (largest 0.12-0.14), camera error 0.014-0.020
# mm rms (20 images), 0.053-0.063 mm (cut 1) and 0.051-0.063 mm (cut 2) of the depth error that a
# ridge fit of all the features cannot explain (panel 1 -> panels 2-4), no feature with |r| above
# 0.82 against Y - T, the drifted batch's AE level 3.1-3.8 std above panels 2-4. A GP fitted on
# panel 1 (ARD working kernel) predicts the first cuts of panels 2-4 to 0.059 mm rms, the second
# to 0.055, against 0.070 and 0.071 for panel 1's mean (seeds 0-4).
# scenario_previous.yaml keeps the magnitudes before the laminate's stiffness was seen (the GPs
# learn almost nothing there); scenario_easy.yaml the earlier, nearly deterministic ones.
errors:                            # depth reached Y = T + B_i + L_n + Q_n (+ N_r on re-clamp) - S_n, mm
  calibration_offset_mm: 0.21      # tool length / cone apex calibration: first cuts deeper than D1
  pose_deflection_mm: 0.08         # amplitude of the smooth pose-dependent deflection over the panel
  compliance_variation: 0.35       # relative change of robot compliance over the panel (0 = uniform)
  panel_offset_std_mm: 0.010       # per-panel offset (fixture, thickness), standard deviation
  load_compliance_mm_per_n: 0.00015  # tool pushed back by the thrust: differs between the two cuts
  random_std_mm: 0.025             # Q: random error of a cut (material), standard deviation
  reclamp_std_mm: 0.010            # N_r: re-clamp error of cuts after the first, standard deviation
  tool_wear_mm_per_cut: 0.0        # depth lost per cut by tool wear (0: the paper's negligible wear)
  springback_mean_mm: 0.08         # S: elastic recovery of the cone after the tool leaves, mean,
  springback_hole_std_mm: 0.025    #    its std from hole to hole (the local laminate: the same for every cut),
  springback_std_mm: 0.008         #    and from cut to cut (never below 0 in all)
  pilot_edge_std_mm: 0.025         # where a first cut touches the pilot hole's edge (chamfer, burr, resin), std
  cone_contact_std_mm: 0.01        # where a later cut touches the cone of the previous one, std
  stiffness_std: 0.06              # the local laminate's stiffness relative to nominal, std by hole
  springback_per_stiffness_mm: 0.7 # spring-back per unit relative stiffness, mm
  panel_stiffness_std: 0.0         # the panel's material batch: a stiffness offset per panel, std
  random_spread_per_stiffness: 0.0 # Q's std x (1 + this x |stiffness|): off-nominal laminate cuts less predictably
  defect_fraction: 0.0             # holes with a local defect (porosity, resin pocket, inner delamination)
  defect_depth_std_mm: 0.0         # its depth scatter per cut at full severity (severity uniform 0..1), mm
  defect_energy: 0.0               # its energy per mm^3 x (1 - this x severity): voids take less to cut
  defect_ae: 0.0                   # its AE x (1 + this x severity): unsupported fibres break louder

dynamics:                          # robot structure as the accelerometers see it
  mode_frequency_hz: 28.0          # first structural mode at nominal compliance, Hz
  mode_damping_ratio: 0.04         # its damping at nominal compliance
  effector_mode_hz: 2400.0         # end-effector resonance, Hz
  effector_damping_ratio: 0.03

signals:                           # what the sensors make of the cut
  idle_power_w: 320.0              # spindle power while running without cutting, W
  specific_energy_j_per_mm3: 1.1   # cutting energy of the CFRP per mm^3 removed, J/mm^3
  power_lag_s: 0.04                # time constant of the power transducer, s
  power_noise_w: 3.0               # power transducer noise, W rms
  energy_variation: 0.015          # cut-to-cut variation of the specific energy beside the laminate's (fraction, std)
  ae_baseline_v: 0.05              # AE RMS without cutting, V
  ae_gain_v: 0.012                 # AE RMS per (mm^3/s)^ae_exponent, V
  ae_exponent: 0.75
  ae_burst_rate_per_s: 30.0        # fibre-fracture bursts per second of cutting
  ae_burst_amplitude_v: 0.6        # mean burst height, V
  ae_burst_decay_s: 0.003          # burst decay time, s
  ae_noise_v: 0.01                 # AE RMS noise, V rms
  accel_line_gain: 0.04            # acceleration of the spindle and tooth lines per N of thrust, m/s^2/N
  accel_baseline_m_s2: 0.8         # spindle imbalance line without load, m/s^2
  accel_harmonics: 3               # harmonics of each line
  accel_mode_gain: 0.02            # structural mode excitation per N of thrust, m/s^2/N
  accel_noise_m_s2: 0.3            # accelerometer noise, m/s^2 rms
  accel_range_m_s2: 500.0          # accelerometer input range +-, m/s^2
  encoder_noise_mm: 0.001          # linear encoder noise, mm rms
  bad_signal_fraction: 0.01        # fraction of cuts with bad signals (dropout, saturation, disconnect)

panel_conditions:                  # panels that differ from the rest (the paper's panel 5)
  - panel: 5
    energy_factor: 1.1             # a different material batch: more energy per mm^3
    ae_factor: 1.3                 # and more acoustic emission
    depth_offset_mm: 0.0           # a depth offset of its own (none: the batch acts through its stiffness)
    stiffness_offset: 0.1          # and a stiffer laminate: x1.1 energy and AE again, more spring-back

camera:                            # the telecentric camera and its images
  width_px: 1600
  height_px: 1600
  mm_per_pixel: 0.010              # object-side scale, mm/px (16 x 16 mm field)
  centring_std_mm: 0.15            # hole centre off the optical axis, standard deviation, mm
  blur_sigma_px: 1.2               # lens blur at focus (the top rim), px
  bore_blur_sigma_px: 2.5          # the bore edge lies 2-3 mm below focus, px
  noise_std: 3.0                   # sensor noise, grey levels rms
  light_level: 1.0                 # exposure (1 = nominal)
  light_gradient: 0.15             # uneven light across the field (fraction)
  breakout_severity: 0.5           # fibre breakout and chipping on the rim (0 = none, 1 = heavy)
  rim_definition_std_mm: 0.024     # visible rim off the cone's edge (rounding, resin), radial std, mm
