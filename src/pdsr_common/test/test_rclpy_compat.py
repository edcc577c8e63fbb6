"""The version gate of pdsr_common.rclpy_compat (pure: the decision from given versions)."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")
from pdsr_common.rclpy_compat import (
    TESTED_FASTDDS,
    TESTED_RCLPY,
    TESTED_RMW,
    UntestedRclpyError,
    VersionGate,
    gate_problem,
    require_private,
)

RCLPY = TESTED_RCLPY[1]
FASTDDS = TESTED_FASTDDS[1] + ".5"


def test_the_tested_versions_open_the_gate() -> None:
    assert gate_problem(RCLPY, TESTED_RMW, FASTDDS) is None
    assert gate_problem(RCLPY, TESTED_RMW, TESTED_FASTDDS[1]) is None
    assert VersionGate(RCLPY, TESTED_RMW, FASTDDS).private_ok


@pytest.mark.parametrize("rclpy, rmw, fastdds, named", [
    ("7.1.5", TESTED_RMW, FASTDDS, "ros-rclpy 7.1.5"),
    (None, TESTED_RMW, FASTDDS, "not installed"),
    (RCLPY, "rmw_cyclonedds_cpp", None, "RMW rmw_cyclonedds_cpp"),
    (RCLPY, TESTED_RMW, "2.6.9", "ros-fastrtps 2.6.9"),
    (RCLPY, TESTED_RMW, "2.140.0", "ros-fastrtps 2.140.0"),  # a prefix, not a release
])
def test_another_version_closes_the_gate_naming_it(rclpy, rmw, fastdds, named) -> None:
    problem = gate_problem(rclpy, rmw, fastdds)
    assert problem is not None and named in problem and "\n" not in problem
    assert not VersionGate(rclpy, rmw, fastdds).private_ok


def test_the_environment_forces_the_public_paths() -> None:
    assert "PDSR_RCLPY_PUBLIC=1" in gate_problem(RCLPY, TESTED_RMW, FASTDDS, forced_public=True)


def test_require_private_is_one_line_naming_what_needs_it(monkeypatch) -> None:
    from pdsr_common import rclpy_compat

    monkeypatch.setattr(rclpy_compat, "GATE", VersionGate("7.2.0", TESTED_RMW, FASTDDS))
    with pytest.raises(UntestedRclpyError, match=r"^the wait-set loop needs .*7\.2\.0"):
        require_private("the wait-set loop")
