"""diagnostic_array: one status with the given fields, every value as a string."""

import pytest

pytest.importorskip("diagnostic_msgs.msg")

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus

from pdsr_common import diagnostics


def test_one_status_with_string_values_and_the_stamp():
    report = diagnostics.diagnostic_array(
        Time(sec=3, nanosec=5), "/plant_node: plant", "pdsr_sim", diagnostics.WARN, "late",
        (("seq", 12), ("active", False), ("t", "0.012000")))
    assert (report.header.stamp.sec, report.header.stamp.nanosec) == (3, 5)
    assert len(report.status) == 1
    status = report.status[0]
    assert status.name == "/plant_node: plant" and status.hardware_id == "pdsr_sim"
    assert status.level == DiagnosticStatus.WARN and status.message == "late"
    assert [(v.key, v.value) for v in status.values] == [
        ("seq", "12"), ("active", "False"), ("t", "0.012000")]

