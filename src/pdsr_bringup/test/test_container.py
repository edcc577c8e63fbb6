"""pdsr_bringup container: command line, construction failures, exit codes, signals, names.

The process tests start the container in ROS domains 220-229 (this module's), host-local, and
stop it by its PID. They need the built workspace (scripts/setup.sh, source scripts/env.sh).
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
from ament_index_python.packages import (  # noqa: E402
    PackageNotFoundError,
    get_package_prefix,
)
from container_test_nodes import ENDING_CODE  # noqa: E402
from pdsr_bringup.container import global_node_renames, parse_command_line  # noqa: E402
from pdsr_bringup.registry import NODES, resolve  # noqa: E402
from ruamel.yaml import YAML  # noqa: E402

TEST_DIR = Path(__file__).resolve().parent
REPO_ROOT = TEST_DIR.parents[2]
CONFIG = REPO_ROOT / "config"
TIMEOUT_S = 30.0


# -- command line (no processes) -------------------------------------------------------------
def test_known_nodes_resolve_to_their_classes() -> None:
    assert set(NODES) == {"plant_node", "slope_scheduler_node", "tsmc_node", "bag_recorder"}
    assert NODES["tsmc_node"].load().__name__ == "TsmcNode"
    assert resolve("pdsr_sim.plant_node:PlantNode").load() is NODES["plant_node"].load()


@pytest.mark.parametrize("spec", ["plant", "pdsr_sim.plant_node", ":PlantNode", "a b:C",
                                  "pdsr_sim.plant_node:not a name"])
def test_unknown_node_specs_are_refused_naming_the_known_ones(spec) -> None:
    with pytest.raises(ValueError, match=r"unknown node .*plant_node, slope_scheduler_node"):
        resolve(spec)


def test_command_line_names_nodes_before_ros_args() -> None:
    entries = parse_command_line(["tsmc_node", "plant_node", "--ros-args", "-p", "horizon:=1.0",
                                  "-r", "plant_node:__node:=plant"])
    assert [e.name for e in entries] == ["tsmc_node", "plant_node"]


@pytest.mark.parametrize("args, match", [
    ([], "no node named"),
    (["--ros-args", "-p", "horizon:=1.0"], "no node named"),
    (["tsmc_node", "tsmc_node"], "named twice"),
    (["tsmc_node", "plant_node", "--ros-args", "-r", "__node:=x"], "every node that name"),
    (["tsmc_node", "plant_node", "--ros-args", "--remap", "__name:=x"], "every node that name"),
])
def test_bad_command_lines_are_refused(args, match) -> None:
    with pytest.raises(ValueError, match=match):
        parse_command_line(args)


def test_a_global_rename_of_a_single_node_is_allowed() -> None:
    assert [e.name for e in parse_command_line(["tsmc_node", "--ros-args", "-r",
                                                "__node:=ctl"])] == ["tsmc_node"]
    assert global_node_renames(["--ros-args", "-r", "tsmc_node:__node:=ctl", "-r", "a:=b"]) == []


# -- processes ---------------------------------------------------------------------------------
def container_path() -> Path:
    try:
        prefix = get_package_prefix("pdsr_bringup")
    except PackageNotFoundError:
        pytest.skip("pdsr_bringup is not built (run scripts/setup.sh, source scripts/env.sh)")
    return Path(prefix) / "lib" / "pdsr_bringup" / "container"


def environment(domain: int) -> dict[str, str]:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=str(domain),
               PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = os.pathsep.join([str(TEST_DIR), env.get("PYTHONPATH", "")])
    return env


class Container:
    """The container as a child process (output in a file); stopped by PID on exit."""

    def __init__(self, args: list[str], domain: int, log: Path) -> None:
        self.log = log
        self._handle = open(log, "w")
        self.process = subprocess.Popen([str(container_path()), *args], env=environment(domain),
                                        stdout=self._handle, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL)

    def output(self) -> str:
        self._handle.flush()
        return self.log.read_text(errors="replace")

    def wait_for(self, text: str, timeout: float = TIMEOUT_S) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.process.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def __enter__(self) -> Container:
        return self

    def __exit__(self, *exc_info: object) -> None:
        try:
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
                if self.process.poll() is not None:
                    break
                self.process.send_signal(sig)
                try:
                    self.process.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    continue
        finally:
            self._handle.close()


def error_lines(output: str) -> list[str]:
    return [line for line in output.splitlines()
            if "[ERROR]" in line or "[FATAL]" in line or "Traceback" in line]


def test_a_node_that_fails_to_construct_stops_the_container_with_one_line(
        tmp_path, ros_domain) -> None:
    # control_rate_hz below zero: every graph node refuses it; the first one constructed names
    # itself and nothing else starts.
    with Container(["tsmc_node", "plant_node", "--ros-args", "--params-file",
                    str(CONFIG / "tsmc.yaml"), "-p", "control_rate_hz:=-5.0"], ros_domain,
                   tmp_path / "bad_parameter.log") as container:
        assert container.process.wait(timeout=TIMEOUT_S) == 2, container.output()
        lines = error_lines(container.output())
        assert len(lines) == 1, container.output()
        assert "node 'tsmc_node' failed to start" in lines[0] and "control_rate_hz" in lines[0]
        assert "plant_node" not in container.output()
    with Container(["tsmc_node", "container_test_nodes:FailsToStart"], ros_domain,
                   tmp_path / "raises.log") as container:
        assert container.process.wait(timeout=TIMEOUT_S) == 1, container.output()
        lines = error_lines(container.output())
        assert len(lines) == 1, container.output()
        assert "node 'container_test_nodes:FailsToStart' failed to start" in lines[0]
        assert "RuntimeError: broken on purpose" in lines[0]
        assert "second line" not in container.output()


def test_unknown_node_exits_2_with_usage(tmp_path, ros_domain) -> None:
    with Container(["tsmc_node", "no_such_node"], ros_domain,
                   tmp_path / "unknown.log") as container:
        assert container.process.wait(timeout=TIMEOUT_S) == 2
        assert "unknown node 'no_such_node'" in container.output()
        assert "usage: container NODE" in container.output()


def test_the_container_exits_with_the_code_of_the_node_that_ends_the_run(
        tmp_path, ros_domain) -> None:
    with Container(["tsmc_node", "container_test_nodes:EndsAfterTicks", "--ros-args",
                    "--params-file", str(CONFIG / "tsmc.yaml")], ros_domain,
                   tmp_path / "ender.log") as container:
        assert container.process.wait(timeout=TIMEOUT_S) == ENDING_CODE, container.output()
        assert "ending the run" in container.output()
        assert error_lines(container.output()) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_every_node_and_closes_the_bag(tmp_path, sig, ros_domain) -> None:
    bag = tmp_path / "bag"
    with Container(["tsmc_node", "slope_scheduler_node", "bag_recorder", "--ros-args",
                    "--params-file", str(CONFIG / "tsmc.yaml"), "--params-file",
                    str(CONFIG / "slope.yaml"), "-p", f"bag.path:={bag}"], ros_domain,
                   tmp_path / "signal.log") as container:
        assert container.wait_for("until SIGINT/SIGTERM"), container.output()
        assert container.wait_for("recording /slope_state"), container.output()
        container.process.send_signal(sig)
        assert container.process.wait(timeout=TIMEOUT_S) == 0, container.output()
        assert error_lines(container.output()) == [], container.output()
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"]["pdsr_bag.complete"] == "true"
    assert meta["custom_data"]["pdsr_bag.lost_messages"] == "0"


def test_namespace_node_remaps_and_node_parameters_apply_as_alone(
        tmp_path, monkeypatch, ros_domain) -> None:
    """-r __ns moves every node; NODE:__node and NODE:topic remaps and /NODE: parameter keys
    apply to one node; the names are checked from outside, in the ROS graph."""
    node_params = tmp_path / "node_params.yaml"
    node_params.write_text("/robot1/ctl:\n  ros__parameters:\n    controller: smc\n")
    with Container(["tsmc_node", "slope_scheduler_node", "--ros-args", "--params-file",
                    str(CONFIG / "tsmc.yaml"), "--params-file", str(CONFIG / "slope.yaml"),
                    "--params-file", str(node_params), "-r", "__ns:=/robot1",
                    "-r", "tsmc_node:__node:=ctl", "-r", "ctl:torque_command:=command"],
                   ros_domain, tmp_path / "names.log") as container:
        assert container.wait_for("until SIGINT/SIGTERM"), container.output()
        assert "[robot1.ctl]: smc controller" in container.output()
        monkeypatch.setenv("ROS_DOMAIN_ID", str(ros_domain))
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        context = rclpy.context.Context()
        rclpy.init(context=context)
        try:
            probe = rclpy.create_node("probe", context=context)
            expected_nodes = {("ctl", "/robot1"), ("slope_scheduler_node", "/robot1")}
            expected_topics = {"/robot1/command", "/robot1/controller_state",
                               "/robot1/plant_state", "/robot1/slope_state"}
            deadline = time.monotonic() + TIMEOUT_S
            while time.monotonic() < deadline:
                nodes = set(probe.get_node_names_and_namespaces())
                topics = {name for name, _types in probe.get_topic_names_and_types()}
                if expected_nodes <= nodes and expected_topics <= topics:
                    break
                time.sleep(0.1)
            assert expected_nodes <= nodes
            assert expected_topics <= topics
            assert "/robot1/torque_command" not in topics
            probe.destroy_node()
        finally:
            rclpy.shutdown(context=context)
