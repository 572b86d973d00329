"""run_node: a signal at any moment of a node's life ends it cleanly; real errors still raise."""

from __future__ import annotations

import pytest
import rclpy
from rclpy.node import Node

from cell_bringup.node_main import run_node


def test_an_interrupt_during_construction_ends_cleanly() -> None:
    built: list[Node] = []

    def make() -> Node:
        built.append(Node('half_built'))
        raise KeyboardInterrupt  # SIGINT while the constructor still declares its interfaces

    run_node(make, [])
    assert built and not rclpy.ok()


def test_an_interrupt_while_spinning_ends_cleanly() -> None:
    class Interrupted(Node):
        def __init__(self) -> None:
            super().__init__('interrupted')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            raise KeyboardInterrupt

    run_node(Interrupted, [])
    assert not rclpy.ok()


def test_a_runtime_error_of_a_live_node_is_raised() -> None:
    class Broken(Node):
        def __init__(self) -> None:
            super().__init__('broken')
            self.create_timer(0.01, self._tick)

        def _tick(self) -> None:
            raise RuntimeError('a real bug')

    with pytest.raises(RuntimeError, match='a real bug'):
        run_node(Broken, [])
    assert not rclpy.ok()
