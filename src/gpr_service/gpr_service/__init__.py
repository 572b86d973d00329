"""gpr_service: the paper's two process models behind ROS services.

- a pure model library on GPyTorch (no rclpy): standardisation,
  ARD-SE fit, feature selection, predictive mean and standard deviations,
  warm starts, persistence;
- ``gpr_node``: hosts any number of named models (default ``model1``,
  ``model2``) behind Predict / Train / Info / Reset services.
"""

import os

# torch's BLAS here is MKL, which picks its kernels by CPU and, on some CPUs, by how the arrays
# happen to be aligned in memory: on an AMD EPYC a model reloaded from its files predicted one
# std 1 ulp off the same model before the restart. MKL's conditional numerical reproducibility
# makes a result depend on the inputs and the number of threads only (set before torch loads
# MKL; a value in the environment wins).
os.environ.setdefault('MKL_CBWR', 'AUTO')
