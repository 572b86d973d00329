# Parameters of the cell's nodes (ROS 2 parameter file). Every value here is
# the node's own default, written out so that a user sees where to change it
# (tests/test_executables.py holds each to its node's declaration). The
# simulated cell's physics (spindle speed, feed, clamp force, ...) is in the
# scenario (cell_sim/config/scenario_default.yaml), not here.
/cell/sim_clock:
  ros__parameters:
    real_time_factor: 1.0
    publish_rate_hz: 100.0
/cell/spindle_drive:
  ros__parameters:
    min_target_depth_mm: 0.5
    max_target_depth_mm: 4.0
/cell/daq:
  ros__parameters:
    accel_rate_hz: 25600.0
    ae_rate_hz: 10000.0
    power_rate_hz: 1000.0
    encoder_rate_hz: 1000.0
    block_size: 1024
/cell/inspector:
  ros__parameters:
    tool_angle_deg: 100.0
/cell/gpr:
  ros__parameters:
    model_names: [model1, model2]
    min_feature_subset: 20
/cell/orchestrator:
  ros__parameters:
    d1_mm: 2.0
    d2_mm: 2.74
    sigma_p_mm: 0.25
    theta1_mm: 0.06
    theta2_mm: 0.06
    delta_mm: 0.2
    initial_dataset_size: 43
    seed: 0
    protocol: paper
