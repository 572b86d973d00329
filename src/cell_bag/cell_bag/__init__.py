"""rosbag2 bags with MCAP storage, without rosbag2.

- :mod:`cell_bag.bag`: the library (no rclpy): the type system (message definitions and RIHS01
  hashes from the ament index), QoS to and from rosbag2's YAML, writer, reader and decoding,
  recover, info, filter;
- :mod:`cell_bag.recorder` and :mod:`cell_bag.player`: the recorder and player on an rclpy node;
- :mod:`cell_bag.cli`: the ``cell bag`` verbs, which only parse and call, and the ``bag_record`` and
  ``bag_play`` executables.
"""
