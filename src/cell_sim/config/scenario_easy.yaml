# The easy process: the magnitudes of the scenario before its error budget (see scenario_default.yaml), kept for
# anyone who wants a nearly deterministic cell. Merged over scenario_default.yaml
# (cell run --scenario src/cell_sim/config/scenario_easy.yaml).
#
# The drive's stroke at first contact tells the whole surface offset B_i + N_r (no edge
# condition), the random term is small, nothing springs back and the camera reads the cone's
# geometric rim. One difference from the earlier simulator: the contact no longer sees the load
# and random terms, which act only once the tool cuts (the earlier one let the onset see the whole
# offset, |r| 0.996 for cut_start_stroke_mm; here about 0.83).
errors:
  calibration_offset_mm: 0.16
  pose_deflection_mm: 0.05
  stiffness_std: 0.0
  springback_per_stiffness_mm: 0.0
  panel_offset_std_mm: 0.025
  random_std_mm: 0.015
  reclamp_std_mm: 0.006
  springback_mean_mm: 0.0
  springback_hole_std_mm: 0.0
  springback_std_mm: 0.0
  pilot_edge_std_mm: 0.0
  cone_contact_std_mm: 0.0
signals:
  energy_variation: 0.04
panel_conditions:
  - panel: 5
    energy_factor: 1.25
    ae_factor: 1.4
    depth_offset_mm: 0.03
camera:
  rim_definition_std_mm: 0.0
