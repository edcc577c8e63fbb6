"""The version gate of pdsr_common.rclpy_compat (pure: the decision from given versions)."""

from __future__ import annotations

import pytest

pytest.importorskip("rclpy")
from pdsr_common.rclpy_compat import (
    TESTED_FASTDDS,
    TESTED_RCLPY,
    TESTED_RMW,
    VersionGate,
    gate_problem,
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


def test_the_loop_choice_and_its_fallback(monkeypatch, capsys) -> None:
    from pdsr_common import spinning

    monkeypatch.setattr(spinning, "GATE", VersionGate(RCLPY, TESTED_RMW, FASTDDS))
    assert spinning.chosen_loop({}) == "waitset"
    assert spinning.chosen_loop({"PDSR_SPIN": "events"}) == "events"
    assert spinning.chosen_loop({"PDSR_SPIN": "wait"}) == "waitset"
    assert capsys.readouterr().err == ("[pdsr_common.spinning] PDSR_SPIN=wait is none of "
                                       "waitset, executor, events: using waitset\n")
    monkeypatch.setattr(spinning, "GATE", VersionGate("7.2.0", TESTED_RMW, FASTDDS))
    assert spinning.chosen_loop({}) == "executor"  # the public path
    assert spinning.chosen_loop({"PDSR_SPIN": "waitset"}) == "executor"


def test_the_events_stand_in_gives_a_receive_time_and_no_gid() -> None:
    import time

    from pdsr_common.spinning import _takes_info, events_stand_in

    calls = []

    def with_info(message, info):
        calls.append((message, info))

    assert _takes_info(with_info) and not _takes_info(lambda message: None)
    before = time.time_ns()
    stand_in = events_stand_in(with_info)
    assert not _takes_info(stand_in)
    stand_in(b"frame")
    (message, info), = calls
    assert message == b"frame" and "publisher_gid" not in info
    assert before <= info["received_timestamp"] <= time.time_ns()
