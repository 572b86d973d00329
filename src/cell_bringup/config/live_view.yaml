# The live view of a running cell (cell_view's live_view node: Foxglove WebSocket on
# ws://127.0.0.1:8765), to start beside a cell that runs without one, on this host or another
# of the same ROS domain: `cell launch package://cell_bringup/config/live_view.yaml`.
# `cell run --live [HOST:PORT]` starts the same node inside the campaign's graph.
namespace: /cell
ready_timeout_s: 30
# Its log times are wall-clock (a live timeline): it does not follow /clock.
nodes:
  - {package: cell_view, executable: live_view, respawn: true,
     parameters: [{host: 127.0.0.1, port: 8765}]}
