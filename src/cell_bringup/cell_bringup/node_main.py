"""The main of every node of the cell: spin until SIGINT/SIGTERM or shutdown, then end cleanly.

A signal may land at any moment, and each of these ends with exit code 0:

- while the node is still being constructed (it is already visible in the graph then, so a
  launcher or a test may well stop it there): construction is abandoned;
- while spinning: the usual KeyboardInterrupt or ExternalShutdownException;
- while the executor takes a message: rclpy then raises RuntimeError from the take
  (ros/joint_state_publisher#117); once the context is shut down it is the shutdown, not an
  error, and any other RuntimeError is raised;
- while cleaning up: rclpy's SIGINT handler shuts the context down at once (the spin ends with
  ExternalShutdownException) and then hands the signal on to Python, whose KeyboardInterrupt can
  arrive a moment later, inside the cleanup. A stray one killed the gpr node with exit -2 in CI.
  So SIGINT is ignored once cleanup begins, and an interrupted cleanup step is finished.
"""

from __future__ import annotations

import signal
from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node


def run_node(make_node: Callable[[], Node], args: list[str] | None = None,
             make_executor: Callable[[], Executor] = SingleThreadedExecutor) -> None:
    """``rclpy.init``, build the node, spin it with a new executor, and always clean up."""
    rclpy.init(args=args)
    node: Node | None = None
    executor: Executor | None = None
    try:
        node = make_node()
        executor = make_executor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok():
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # also drops a KeyboardInterrupt still pending
        _clean_up(executor, node)


def _clean_up(executor: Executor | None, node: Node | None) -> None:
    """Shut down executor, node and context; each step is idempotent, so an interrupted one is redone."""
    for step in (executor.shutdown if executor is not None else None,
                 node.destroy_node if node is not None else None,
                 rclpy.try_shutdown):
        while step is not None:
            try:
                step()
                break
            except KeyboardInterrupt:
                continue
