"""cell_bag: rosbag2 bags with MCAP storage, written and read as rosbag2 Jazzy does, without rosbag2.

A bag is a directory: ``metadata.yaml`` (version 9, root ``rosbag2_bagfile_information``) and
``<bag>_0.mcap``, ``<bag>_1.mcap``, ... after splits. Inside each MCAP file (through the ``mcap``
package, never hand-written records): profile ``ros2``; one ``ros2msg`` schema per type, its
``.msg`` text followed by every type it references (depth first, siblings sorted, each once, as
rosbag2's LocalMessageDefinitionSource) after a newline, a line of 80 ``=`` and ``MSG: pkg/Type``;
one channel per topic with ``message_encoding: cdr`` and metadata ``offered_qos_profiles`` (YAML)
and ``topic_type_hash`` (RIHS01); messages with ``log_time`` = the receive time and
``publish_time`` = the source time; a metadata record ``rosbag2`` holding the bag's metadata as
YAML, written at open, at every split and at close. Chunked (768 KiB, as rosbag2), uncompressed by
default, zstd as an option. The ``.msg`` texts and type hashes come from the files installed with
every interface package (``share/<pkg>/msg/<Type>.msg`` and ``.json``), found through the ament
index.

The library, first (no rclpy; shaped like the ``rosbags`` package):

- :mod:`cell_bag.errors`: BagError, UnknownTypeError;
- :mod:`cell_bag.layout`: the layout's constants, TopicInfo and BagMessage;
- :mod:`cell_bag.typesys`: message definitions, RIHS01 hashes and message classes from the ament index;
- :mod:`cell_bag.qos`: QoS to and from rosbag2's ``offered_qos_profiles``;
- :mod:`cell_bag.writer`, :mod:`cell_bag.reader` (and decoding, and filter), :mod:`cell_bag.recover`,
  :mod:`cell_bag.info`.

Then the graph: :mod:`cell_bag.recorder` and :mod:`cell_bag.player` on an rclpy node, and
:mod:`cell_bag.cli`, the ``cell bag`` verbs (which only parse and call) and the ``bag_record`` and
``bag_play`` executables.
"""
