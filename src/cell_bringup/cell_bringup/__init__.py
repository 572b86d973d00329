"""cell_bringup: how the cell is brought up, run, studied and tested.

Bring-up:

- ``config``: graph configs (YAML) -> validated node specs;
- ``ament``: executables and package files through the ament index, as ``ros2 run`` finds them;
- ``process``: one node process: clean environment, prefixed output, bounded stop;
- ``launcher``: a whole graph: start, readiness from the ROS graph, respawn,
  required nodes, shutdown in reverse order;
- ``graph``: an rclpy probe of the graph (nodes, topics, services, actions) with bounded waits;
- ``testing``: the graph test harness (isolated domains, helpers, teardown by pid);
- ``cli``: the ``cell`` command, thin over the above (its ``bag`` verbs are cell_bag's).

The campaign and its studies (an application of the domain packages, to be a package of its own):

- ``campaign``: ``cell run``: the graph, the recorder, the procedure, the run folder;
- ``run_records``: a run's hole records and truths as its bag holds them;
- ``report``: holes.csv, summary.json, the figures and report.html;
- ``redecide``: the procedure offline on a recorded campaign, and its sweep;
- ``process_study``: the simulated process in one process, for the calibration test and bench.
"""
