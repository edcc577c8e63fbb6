"""Small nodes for the container tests (imported by the container as ``module:Class``)."""

from __future__ import annotations

from rclpy.node import Node

ENDING_CODE = 3
"""Exit code the ending node sets (distinct from the container's own codes 0, 1 and 2)."""


class EndsAfterTicks(Node):
    """Sets ``exit_code`` to ENDING_CODE on its third timer tick (a run-ending node)."""

    def __init__(self) -> None:
        super().__init__("ends_after_ticks")
        self.exit_code: int | None = None
        self._ticks = 0
        self.create_timer(0.05, self._tick)

    def _tick(self) -> None:
        self._ticks += 1
        if self._ticks == 3:
            self.get_logger().info("ending the run")
            self.exit_code = ENDING_CODE


class FailsToStart(Node):
    """Raises in its constructor, like a node with a broken configuration."""

    def __init__(self) -> None:
        super().__init__("fails_to_start")
        raise RuntimeError("broken on purpose\nsecond line that must not be printed")
