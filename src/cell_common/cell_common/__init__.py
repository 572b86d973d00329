"""The cell's runtime: what every node package needs, and nothing of any one domain.

- :mod:`cell_common.node_main`: a node's main (spin until a signal, always clean up) and a
  MultiThreadedExecutor without its busy loop;
- :mod:`cell_common.calls`: blocking service, action and future calls from threads beside an executor;
- :mod:`cell_common.qos`: the QoS profiles the cell's topics share;
- :mod:`cell_common.parameters`: parameter descriptors with ranges;
- :mod:`cell_common.errors`: the root of the errors the cell's tools report without a traceback.

Dependencies point one way: cell_msgs <- cell_common <- the domain packages (cell_sim, inspection,
gpr_service, orchestrator) <- the bag tooling and the campaign <- cell_bringup.
"""
