"""One ``/diagnostics`` status per report (diagnostic_msgs/DiagnosticArray).

The nodes decide the level, message and values; this module only builds and publishes the
message, so every node reports in the same shape: one status named ``"<node>: <component>"``
with its values as strings.
"""

from __future__ import annotations

from collections.abc import Iterable

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

DIAGNOSTICS_TOPIC = "/diagnostics"
DIAGNOSTICS_DEPTH = 10
"""History depth of the publisher (reports are once a second; a late reader needs few)."""

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def diagnostic_array(stamp: Time, name: str, hardware_id: str, level: bytes, message: str,
                     values: Iterable[tuple[str, object]]) -> DiagnosticArray:
    """A DiagnosticArray holding one status; each value is written with ``str()``."""
    status = DiagnosticStatus()
    status.name = name
    status.hardware_id = hardware_id
    status.level = level
    status.message = message
    status.values = [KeyValue(key=key, value=str(value)) for key, value in values]
    report = DiagnosticArray()
    report.header.stamp = stamp
    report.status = [status]
    return report


class DiagnosticsReporter:
    """Publishes the status of one component of ``node`` on ``/diagnostics``.

    The status name is ``"<fully qualified node name>: <component>"``; the stamp is the node's
    clock (simulation time with ``use_sim_time``).
    """

    def __init__(self, node: Node, component: str, hardware_id: str) -> None:
        self._node = node
        self._component = component
        self._hardware_id = hardware_id
        self._publisher = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                DIAGNOSTICS_DEPTH)

    def publish(self, level: bytes, message: str,
                values: Iterable[tuple[str, object]]) -> DiagnosticArray:
        """Build and publish one report; returns the message sent."""
        node = self._node
        report = diagnostic_array(node.get_clock().now().to_msg(),
                                  f"{node.get_fully_qualified_name()}: {self._component}",
                                  self._hardware_id, level, message, values)
        self._publisher.publish(report)
        return report
