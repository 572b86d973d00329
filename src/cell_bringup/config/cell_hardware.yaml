# The cell's hardware side (README, "Two hosts"): the simulated robots, feed
# drive, DAQ and camera, the inspector and the feature extractor, the nodes
# that carry the heavy data (images, sample blocks) between them. The gpr
# service and the orchestrator run on the other host (cell_models.yaml).
# Run it: `cell run --config package://cell_bringup/config/cell_hardware.yaml`.
namespace: /cell
ready_timeout_s: 60
sigint_timeout_s: 5
sigterm_timeout_s: 5
parameters:
  - {use_sim_time: true}
  - package://cell_bringup/config/cell_params.yaml
nodes:
  - {package: cell_sim, executable: sim_clock, required: true,
     parameters: [{use_sim_time: false}]}
  - {package: cell_sim, executable: master_robot, required: true, respawn: true}
  - {package: cell_sim, executable: slave_robot, required: true, respawn: true}
  - {package: cell_sim, executable: spindle_drive, required: true, respawn: true}
  - {package: cell_sim, executable: daq, required: true, respawn: true}
  - {package: cell_sim, executable: camera, required: true, respawn: true}
  - {package: inspection, executable: inspector, required: true, respawn: true}
  - {package: orchestrator, executable: feature_extractor, required: true, respawn: true}
