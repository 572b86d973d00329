"""orchestrator: the two-step active-learning procedure, hole after hole.

- a pure feature library and ``feature_extractor_node`` (sensor blocks in,
  CutFeatures out);
- a pure state machine (paper table 2) and ``orchestrator_node``, which
  drives the robots, the feed drive, the inspector and the GPR models through
  their interfaces only. It never reads the simulator's truth.
"""
