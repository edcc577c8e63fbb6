"""The ``ros2`` verbs against a running graph: tsmc_node (started with ``ros2 run``) answering a
test publisher's plant_state. Starts DDS processes: run under the ROS lock
(``flock /tmp/pdsr-ros-tests.lock``). No timing is asserted."""

from __future__ import annotations

import signal

import pytest
import yaml
from cli_testing import CONFIG_DIR, python_script, ros2, ros2_executable, ros2_param, ros2_until
from pdsr_common.testing import RosProcess, claim_domain
from state_publisher import THETA_STEP

_DOMAIN_LEASE = claim_domain()  # held (flock) for the life of the test process
DOMAIN_ID = _DOMAIN_LEASE.domain_id

pytestmark = pytest.mark.ros  # starts nodes and ros2 commands
STARTUP_TIMEOUT_S = 60.0
FIND = ("--spin-time", str(STARTUP_TIMEOUT_S))
"""For a command that looks up a named node or topic: it answers as soon as discovery has
found it; the default 3 s was too short for a fresh process on a loaded machine (a CI run:
"Node not found" for the running tsmc_node)."""


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    logs = tmp_path_factory.mktemp("graph")
    controller = RosProcess([ros2_executable(), "run", "pdsr_control", "tsmc_node", "--ros-args",
                       "--params-file", CONFIG_DIR / "robot.yaml",
                       "--params-file", CONFIG_DIR / "tsmc.yaml"],
                      DOMAIN_ID, logs / "tsmc_node.log")
    publisher = RosProcess(python_script("state_publisher.py"), DOMAIN_ID, logs / "publisher.log")
    try:
        assert publisher.wait_for_output("publishing", STARTUP_TIMEOUT_S), publisher.output()
        # Wait until the controller answers (ros2 topic echo --once on its output).
        result = ros2(DOMAIN_ID, "topic", "echo", "/torque_command", "--once", "--timeout",
                      str(STARTUP_TIMEOUT_S), "--spin-time", str(STARTUP_TIMEOUT_S))
        assert "state_seq:" in result.stdout
        yield controller, publisher
    finally:
        publisher.stop()
        controller.stop()


def test_node_list_names_the_running_nodes(graph):
    # Discovery is gradual: wait until both nodes are known, then check the output's shape.
    both = {"/tsmc_node", "/state_publisher"}
    names = ros2_until(DOMAIN_ID, lambda out: both <= set(out.split()), "node", "list").split()
    assert "/tsmc_node" in names and "/state_publisher" in names
    assert not [n for n in names if "/_" in n]  # the CLI's own hidden node is not listed


def test_topic_list_with_types(graph):
    lines = ros2_until(DOMAIN_ID, lambda out: "/torque_command " in out,
                       "topic", "list", "-t").splitlines()
    assert "/plant_state [pdsr_msgs/msg/PlantState]" in lines
    assert "/torque_command [pdsr_msgs/msg/TorqueCommand]" in lines
    # A fresh call discovers anew: wait for both topics again.
    plain = ros2_until(DOMAIN_ID, lambda out: {"/plant_state", "/torque_command"}
                       <= set(out.splitlines()), "topic", "list").splitlines()
    assert "/plant_state" in plain and plain == sorted(plain)


def test_echo_once_prints_one_yaml_message(graph):
    out = ros2(DOMAIN_ID, "topic", "echo", "/plant_state", "--once", *FIND).stdout
    body, separator, rest = out.partition("---\n")
    assert separator and rest == ""
    message = yaml.safe_load(body)
    # The publisher sends theta = THETA_STEP * seq.
    assert message["theta"] == pytest.approx(THETA_STEP * message["seq"])
    assert message["header"]["frame_id"] == "plane"


def test_echo_field(graph):
    out = ros2(DOMAIN_ID, "topic", "echo", "/plant_state", "--once", "--field", "seq",
               *FIND).stdout
    value, separator, _ = out.partition("\n---\n")
    assert separator and int(value) >= 0
    bad = ros2(DOMAIN_ID, "topic", "echo", "/plant_state", "--field", "nope", *FIND,
               check=False)
    assert bad.returncode == 1 and "no field 'nope'" in bad.stderr
    assert "Traceback" not in bad.stderr


def test_topic_info_counts_endpoints(graph):
    # state_publisher publishes; tsmc_node subscribes (the CLI's own node is not counted).
    expected = ["Type: pdsr_msgs/msg/PlantState", "Publisher count: 1", "Subscription count: 1"]
    out = ros2_until(DOMAIN_ID, lambda out: out.splitlines() == expected,
                     "topic", "info", "/plant_state")
    assert out.splitlines() == expected
    verbose = ros2_until(DOMAIN_ID, lambda out: "Node name: tsmc_node" in out,
                         "topic", "info", "/torque_command", "-v")
    assert "Node name: tsmc_node" in verbose and "Endpoint type: PUBLISHER" in verbose
    assert "Reliability: RELIABLE" in verbose
    missing = ros2(DOMAIN_ID, "topic", "info", "/nothing_here", "--spin-time", "1", check=False)
    assert missing.returncode == 1 and "Unknown topic '/nothing_here'" in missing.stderr


def test_topic_hz_prints_rate_until_interrupted(graph, tmp_path):
    # FIND: hz first looks the topic's type up (the default 3 s of discovery can be too short).
    hz = RosProcess([ros2_executable(), "topic", "hz", "/plant_state", *FIND], DOMAIN_ID,
                    tmp_path / "hz.log")
    try:
        assert hz.wait_for_output("window:", STARTUP_TIMEOUT_S), hz.output()
        hz.send(signal.SIGINT)
        assert hz.process.wait(timeout=30) == 0
    finally:
        hz.stop()
    first = hz.output().split("average rate: ", 1)[1].splitlines()
    assert float(first[0]) > 0
    assert first[1].startswith("\tmin: ") and " std dev: " in first[1]


def test_param_get_set_list_dump(graph):
    def param(*args: str, check: bool = True):
        # Called again while the parameter services are not reachable yet (all idempotent).
        return ros2_param(DOMAIN_ID, *args, *FIND, check=check)

    assert param("get", "/tsmc_node", "controller").stdout == "String value is: tsmc\n"
    listed = param("list", "/tsmc_node").stdout.splitlines()
    assert "  tsmc.k" in listed and "  controller" in listed
    typed = param("list", "tsmc_node", "--param-type").stdout
    assert "  tsmc.k (type: double)" in typed

    ok = param("set", "/tsmc_node", "tsmc.k", "900.0")
    assert ok.stdout.startswith("Set parameter successful")
    assert param("get", "/tsmc_node", "tsmc.k").stdout == "Double value is: 900.0\n"
    refused = param("set", "/tsmc_node", "controller", "smc", check=False)
    assert refused.returncode == 1 and refused.stderr.startswith("Setting parameter failed")
    assert param("get", "/tsmc_node", "controller", "--hide-type").stdout == "tsmc\n"

    dumped = yaml.safe_load(param("dump", "/tsmc_node").stdout)
    parameters = dumped["/tsmc_node"]["ros__parameters"]
    assert parameters["tsmc"]["k"] == 900.0 and parameters["controller"] == "tsmc"

    gone = ros2(DOMAIN_ID, "param", "get", "/no_such_node", "x", "--spin-time", "1",
                check=False)
    assert gone.returncode == 1 and gone.stderr.strip() == "Node not found"


def test_help_and_unknown_verbs():
    for command in (["topic", "echo"], ["param", "set"], ["bag", "reindex"], ["node", "list"]):
        result = ros2(DOMAIN_ID, *command, "--help")
        assert result.stdout.startswith(f"usage: ros2 {' '.join(command)}")
    unknown = ros2(DOMAIN_ID, "topic", "bw", check=False)  # ros2cli has it, pdsr's ros2 not
    assert unknown.returncode == 2
    assert "invalid choice: 'bw'" in unknown.stderr and "'echo'" in unknown.stderr
    command = ros2(DOMAIN_ID, "launch", check=False)
    assert command.returncode == 2 and "'topic'" in command.stderr
    missing = ros2(DOMAIN_ID, "run", "pdsr_control", "no_such_exe", check=False)
    assert missing.returncode == 1 and "tsmc_node" in missing.stderr
