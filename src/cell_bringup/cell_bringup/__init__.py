"""cell_bringup: how the cell is brought up and tested as a graph.

- ``config``: graph configs (YAML) -> validated node specs; ``CELL_GRAPH``, the cell's own;
- ``ament``: executables and package files through the ament index, as ``ros2 run`` finds them;
- ``process``: one node process: clean environment, prefixed output, bounded stop;
- ``launcher``: a whole graph: start, readiness from the ROS graph, respawn,
  required nodes, shutdown in reverse order;
- ``graph``: an rclpy probe of the graph (nodes, topics, services, actions) with bounded waits;
- ``testing``: the graph test harness (isolated domains, helpers, teardown by pid);
- ``cli``: the ``node`` and ``launch`` verbs of the ``cell`` command (assembled by cell_campaign).

The campaign, its report and studies run on top of this, in cell_campaign.
"""
