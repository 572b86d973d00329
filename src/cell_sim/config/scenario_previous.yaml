# The default scenario before the laminate's stiffness was seen by the signals, kept for
# comparison: merged over scenario_default.yaml
# (cell run --scenario src/cell_sim/config/scenario_previous.yaml).
#
# Its depth errors are as large, but almost none of them can be learnt from the features: a GP
# trained on panel 1 predicts panels 2-7 no better than panel 1's mean error (about 0.05 mm rms
# either way), so its predicted std measures how unusual a cut's signals are, not how wrong
# the prediction is.
errors:
  calibration_offset_mm: 0.16
  pose_deflection_mm: 0.05
  springback_mean_mm: 0.03
  springback_hole_std_mm: 0.04
  pilot_edge_std_mm: 0.04
  stiffness_std: 0.0
  springback_per_stiffness_mm: 0.0
signals:
  energy_variation: 0.04
panel_conditions:
  - panel: 5
    energy_factor: 1.25
    ae_factor: 1.4
    depth_offset_mm: 0.03
