"""gpr_service: the paper's two process models behind ROS services.

- a pure model library on GPyTorch (no rclpy): standardisation,
  ARD-SE fit, feature selection, predictive mean and standard deviations,
  warm starts, persistence;
- ``gpr_node``: hosts any number of named models (default ``model1``,
  ``model2``) behind Predict / Train / Info / Reset services.
"""
