# The whole countersinking cell (DESIGN.md): every node its own process in
# the /cell namespace, all on the simulated clock of sim_clock.
# Run it: `cell launch package://cell_bringup/config/cell.yaml`.
# Every node but the clock is restarted when it dies (back-off from 1 s; after
# 5 restarts within a minute the launch gives up and names it). The clock is
# not restarted here: without a time_file a new clock would send simulated time
# back to 0 under every node (`cell run` gives it one and restarts it too).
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
  - {package: gpr_service, executable: gpr, required: true, respawn: true}
  - {package: orchestrator, executable: feature_extractor, required: true, respawn: true}
  - {package: orchestrator, executable: orchestrator, required: true, respawn: true}
