"""An in-process ROS 2 observer (and rogue publisher) for the fault-injection tests.

It joins one domain with a context of its own, records every ``plant_state``,
``torque_command`` and ``/diagnostics`` message with its wall-clock receipt time, and can
publish ``torque_command`` messages itself (the rogue node). A background thread spins it.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from pdsr_common.qos import STREAM_QOS
from rclpy.executors import SingleThreadedExecutor

from pdsr_msgs.msg import PlantState, TorqueCommand


@dataclass(frozen=True)
class Diagnostic:
    wall: float
    name: str
    level: int
    message: str
    values: dict[str, str]


class Observer:
    """Records the loop's traffic in domain ``domain_id``; use as a context manager."""

    def __init__(self, domain_id: int, name: str = "fault_observer", states: bool = True,
                 commands: bool = True) -> None:
        # The same host-local discovery as the processes under test.
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node(name, context=self.context)
        self.states: list[tuple[float, int, float]] = []  # (wall, seq, applied_torque)
        self.commands: list[tuple[float, int, float]] = []  # (wall, state_seq, torque)
        self.diagnostics: list[Diagnostic] = []
        node = self.node
        # Each 1 kHz subscription costs this process about half a core (2-core machines):
        # subscribe only to what a test needs.
        if states:
            node.create_subscription(PlantState, "plant_state", self._on_state, STREAM_QOS)
        if commands:
            node.create_subscription(TorqueCommand, "torque_command", self._on_command,
                                     STREAM_QOS)
        node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)
        self.rogue = node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self._executor.spin_once(timeout_sec=0.01)

    def _on_state(self, msg: PlantState) -> None:
        self.states.append((time.monotonic(), msg.seq, msg.applied_torque))

    def _on_command(self, msg: TorqueCommand) -> None:
        self.commands.append((time.monotonic(), msg.state_seq, msg.torque))

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        for status in msg.status:
            self.diagnostics.append(Diagnostic(
                now, status.name, int.from_bytes(status.level, "little")
                if isinstance(status.level, bytes) else int(status.level),
                status.message, {kv.key: kv.value for kv in status.values}))

    def diagnostics_of(self, name_part: str, since: float = 0.0) -> list[Diagnostic]:
        return [d for d in list(self.diagnostics) if name_part in d.name and d.wall >= since]

    def publish_command(self, torque: float, state_seq: int = 0) -> None:
        msg = TorqueCommand()
        msg.state_seq = state_seq
        msg.torque = torque
        msg.torque_unsaturated = torque
        self.rogue.publish(msg)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self._executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> Observer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
