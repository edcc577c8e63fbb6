"""Each executable resolves through the ament index, starts, creates its topics, stops on SIGINT."""

from __future__ import annotations

import time

import pytest
import rclpy
from pdsr_common.testing import RosProcess, executable_path, node_command
from rclpy.context import Context
from rclpy.node import Node

DISCOVERY_TIMEOUT_S = 20.0

# executable -> (package, {topic: type} it must publish or subscribe)
EXECUTABLES = {
    "plant_node": (
        "pdsr_sim",
        {
            "/plant_state": "pdsr_msgs/msg/PlantState",
            "/pose": "geometry_msgs/msg/PoseStamped",
            "/clock": "rosgraph_msgs/msg/Clock",
            "/torque_command": "pdsr_msgs/msg/TorqueCommand",
            "/slope_state": "pdsr_msgs/msg/SlopeState",
        },
    ),
    "slope_scheduler_node": (
        "pdsr_sim",
        {"/slope_state": "pdsr_msgs/msg/SlopeState", "/clock": "rosgraph_msgs/msg/Clock"},
    ),
    "tsmc_node": (
        "pdsr_control",
        {
            "/plant_state": "pdsr_msgs/msg/PlantState",
            "/torque_command": "pdsr_msgs/msg/TorqueCommand",
            "/controller_state": "pdsr_msgs/msg/ControllerState",
        },
    ),
}


@pytest.mark.parametrize("executable", sorted(EXECUTABLES))
def test_ament_index_resolves_executable(executable: str) -> None:
    package, _ = EXECUTABLES[executable]
    path = executable_path(package, executable)
    assert path.is_file(), f"{path} missing: is the workspace built (scripts/setup.sh)?"
    assert path.stat().st_mode & 0o111, f"{path} is not executable"
    assert path.parent.name == package and path.parent.parent.name == "lib"


@pytest.mark.parametrize("executable", sorted(EXECUTABLES))
def test_executable_starts_creates_topics_and_stops_on_sigint(
    executable: str, tmp_path, ros_domain: int
) -> None:
    package, expected_topics = EXECUTABLES[executable]
    domain_id = ros_domain
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    observer = Node("topic_observer", context=context)
    try:
        with RosProcess(
            node_command(package, executable), domain_id, tmp_path / f"{executable}.log"
        ) as child:
            deadline = time.monotonic() + DISCOVERY_TIMEOUT_S
            seen: dict[str, list[str]] = {}
            while time.monotonic() < deadline:
                seen = dict(observer.get_topic_names_and_types())
                if all(topic in seen for topic in expected_topics):
                    break
                assert child.process.poll() is None, (
                    f"{executable} exited early:\n{child.output()}"
                )
                time.sleep(0.1)
            for topic, type_name in expected_topics.items():
                assert topic in seen, f"{executable} did not create {topic}; saw {sorted(seen)}"
                assert type_name in seen[topic], f"{topic} has types {seen[topic]}"
            assert child.interrupt() == 0, f"{executable} did not exit 0:\n{child.output()}"
    finally:
        observer.destroy_node()
        rclpy.shutdown(context=context)
