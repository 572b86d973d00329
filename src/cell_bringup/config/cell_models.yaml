# The cell's model side (README, "Two hosts"): the gpr service and the
# orchestrator, on another host than cell_hardware.yaml, on the same
# ROS_DOMAIN_ID. Their parameters come from cell_params.yaml and the run's own
# parameter file (journal_path, data_dir, the campaign's thresholds).
# Run it: `cell launch package://cell_bringup/config/cell_models.yaml`.
namespace: /cell
ready_timeout_s: 60
sigint_timeout_s: 5
sigterm_timeout_s: 5
parameters:
  - {use_sim_time: true}
  - package://cell_bringup/config/cell_params.yaml
nodes:
  - {package: gpr_service, executable: gpr, required: true, respawn: true}
  - {package: orchestrator, executable: orchestrator, required: true, respawn: true}
