"""tsmc_node as a process: answers every state, refuses bad gains, resets after a gap.

Needs the built workspace (scripts/setup.sh, then source scripts/env.sh); skipped otherwise.
The node runs in a ROS domain of its own, host-local, and is stopped by its PID.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")
pdsr_msgs_msg = pytest.importorskip("pdsr_msgs.msg")
from pdsr_common.qos import STREAM_QOS  # noqa: E402
from pdsr_common.testing import (  # noqa: E402
    RosProcess,
    claim_domain,
    node_command,
    ros_environment,
)
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import GetParameters, SetParameters  # noqa: E402

REPO_ROOT = Path(__file__).resolve().parents[3]
CONFIG_FILE = REPO_ROOT / "config" / "tsmc.yaml"
TIMEOUT_S = 30.0
"""Generous bound for an awaited answer (a loaded machine; no timing asserted)."""
CALL_ATTEMPTS = 3
PROBE_PERIOD_S = 0.5
PROBE_SEQ = 900_000

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def module_domain():
    """One claimed DDS domain for the node and the tester of this module."""
    with claim_domain() as domain:
        yield domain


@pytest.fixture(scope="module")
def node_process(tmp_path_factory, module_domain):
    log_path = tmp_path_factory.mktemp("tsmc_node") / "tsmc_node.log"
    command = node_command("pdsr_control", "tsmc_node", "--params-file", str(CONFIG_FILE),
                           "-p", "gap_threshold:=5")
    with RosProcess(command, module_domain, log_path) as process:
        yield process.process, log_path


class NodeHarness:
    """Test-process side: publishes PlantState, collects the node's answers."""

    def __init__(self, domain_id: int) -> None:
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("tsmc_node_tester", context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.publisher = self.node.create_publisher(
            pdsr_msgs_msg.PlantState, "plant_state", STREAM_QOS
        )
        self.commands: list = []
        self.states: list = []
        self.node.create_subscription(
            pdsr_msgs_msg.TorqueCommand, "torque_command", self.commands.append, STREAM_QOS
        )
        self.node.create_subscription(
            pdsr_msgs_msg.ControllerState, "controller_state", self.states.append, STREAM_QOS
        )

    def spin_until(self, predicate, timeout: float = TIMEOUT_S) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate():
                return True
            self.executor.spin_once(timeout_sec=0.02)
        return predicate()

    def publish(self, seq: int, t: float, theta: float = 0.1, theta_dot: float = 0.0) -> None:
        state = pdsr_msgs_msg.PlantState()
        state.header.stamp.sec = int(t)
        state.header.stamp.nanosec = round((t - int(t)) * 1e9)
        state.seq = seq
        state.theta = theta
        state.theta_dot = theta_dot
        state.alpha = 0.3927
        self.publisher.publish(state)

    def call(self, service_type, name: str, request):
        """The response to ``request``, sent again if none came: ``wait_for_service`` can
        return before the server has matched this client's response reader, and a response
        sent then is lost (every request here is idempotent: a get, a set, a refused set)."""
        client = self.node.create_client(service_type, name)
        try:
            assert client.wait_for_service(timeout_sec=TIMEOUT_S), f"{name} not available"
            for _ in range(CALL_ATTEMPTS):
                future = client.call_async(request)
                if self.spin_until(future.done, TIMEOUT_S / CALL_ATTEMPTS):
                    return future.result()
            raise AssertionError(f"{name} did not answer in {CALL_ATTEMPTS} tries")
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def tester(node_process, module_domain):
    process, log_path = node_process
    tester = NodeHarness(module_domain)
    try:
        connected = tester.spin_until(
            lambda: (
                tester.publisher.get_subscription_count() > 0
                and tester.node.count_publishers("torque_command") > 0
                and tester.node.count_publishers("controller_state") > 0
            )
        )
        assert connected, f"tsmc_node not discovered; log:\n{log_path.read_text()}"
        # The graph knowing the node's writers is not their knowing this tester's readers: an
        # answer published before is lost (volatile). Probe with states of their own (seq
        # PROBE_SEQ on, consecutive; the first test's seq 0 then starts a new stream, a gap)
        # until one is answered on both topics.
        probes = itertools.count(PROBE_SEQ)

        def probe() -> bool:
            seq = next(probes)
            tester.publish(seq, seq * 1e-3)
            return tester.spin_until(lambda: answered(tester, seq), PROBE_PERIOD_S)

        assert tester.spin_until(probe), f"no answer from tsmc_node; log:\n{log_path.read_text()}"
        assert process.poll() is None
        yield tester
    finally:
        tester.close()


def answered(tester: NodeHarness, seq: int) -> bool:
    return any(c.state_seq == seq for c in tester.commands) and any(
        s.state_seq == seq for s in tester.states
    )


def state_for(tester: NodeHarness, seq: int):
    return [s for s in tester.states if s.state_seq == seq][-1]


def test_its_writers_log_their_match_with_the_tester(tester, node_process):
    # run_scenario.sh starts the plant on these lines (pdsr_common.publisher_matches). The
    # probes were answered, so both writers have matched the tester, the one subscriber here.
    _process, log_path = node_process
    for topic in ("/torque_command", "/controller_state"):
        line = f"publisher {topic} matched 1 subscriber (1 now)"
        assert tester.spin_until(lambda line=line: line in log_path.read_text()), \
            log_path.read_text()


def test_every_state_gets_a_command_with_its_seq_and_stamp(tester):
    for seq in range(5):
        tester.publish(seq, seq * 1e-3)
    assert tester.spin_until(lambda: all(answered(tester, seq) for seq in range(5)))
    command = [c for c in tester.commands if c.state_seq == 3][-1]
    assert (command.header.stamp.sec, command.header.stamp.nanosec) == (0, 3_000_000)
    assert -1.0 <= command.torque <= 1.5
    assert state_for(tester, 0).observer_reset is True
    assert state_for(tester, 4).observer_reset is False
    assert state_for(tester, 4).controller == "tsmc"


def test_a_gap_resets_the_observer(tester):
    tester.publish(5, 5e-3, theta_dot=0.0)
    assert tester.spin_until(lambda: answered(tester, 5))
    assert state_for(tester, 5).observer_reset is False
    # 44 samples missing > gap_threshold = 5: observer restarts at z = theta_dot = 0.7
    tester.publish(50, 50e-3, theta_dot=0.7)
    assert tester.spin_until(lambda: answered(tester, 50))
    after_gap = state_for(tester, 50)
    assert after_gap.observer_reset is True
    assert after_gap.observer_z == pytest.approx(0.7)
    assert after_gap.observer_s == 0.0
    # continuous again: no reset
    tester.publish(51, 51e-3, theta_dot=0.7)
    assert tester.spin_until(lambda: answered(tester, 51))
    assert state_for(tester, 51).observer_reset is False
    # a restarted plant (seq and stamp back to 0) is a gap too
    count = len([s for s in tester.states if s.state_seq == 0])
    tester.publish(0, 0.0)
    assert tester.spin_until(lambda: len([s for s in tester.states if s.state_seq == 0]) > count)
    assert state_for(tester, 0).observer_reset is True


def test_stamps_at_another_period_than_the_rate_are_a_warning_naming_both(tester):
    # tsmc.yaml runs at 1 kHz; a driver stamping 4 ms steps (250 Hz) with consecutive seq.
    from diagnostic_msgs.msg import DiagnosticArray

    statuses = []
    subscription = tester.node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda array: statuses.extend(s for s in array.status if "controller" in s.name), 10)
    expected = "stamp period 4.000 ms (250 Hz) disagrees with control_rate_hz 1000 Hz (1.000 ms)"
    seq = 1000
    try:
        def warned() -> bool:
            return any(expected in status.message for status in statuses)

        deadline = time.monotonic() + 3 * TIMEOUT_S
        while not warned() and time.monotonic() < deadline:  # states until a report covers them
            seq += 1
            tester.publish(seq, seq * 4e-3)
            tester.spin_until(lambda n=seq: answered(tester, n), timeout=1.0)
        warning = next(status for status in statuses if expected in status.message)
        assert warning.level == b"\x01"  # WARN
        values = {item.key: item.value for item in warning.values}
        assert float(values["stamp_period_last_period_ms"]) == pytest.approx(4.0)
        assert float(values["answer_time_max_ms"]) > 0.0
    finally:
        tester.node.destroy_subscription(subscription)


def _set_double(tester: NodeHarness, name: str, value: float):
    request = SetParameters.Request()
    request.parameters = [
        Parameter(
            name=name,
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
        )
    ]
    return tester.call(SetParameters, "/tsmc_node/set_parameters", request).results[0]


def _get_double(tester: NodeHarness, name: str) -> float:
    request = GetParameters.Request(names=[name])
    return tester.call(GetParameters, "/tsmc_node/get_parameters", request).values[0].double_value


def test_negative_gain_at_run_time_is_refused_and_valid_one_applied(tester):
    result = _set_double(tester, "tsmc.k", -5.0)
    assert result.successful is False
    assert "tsmc.k" in result.reason
    assert _get_double(tester, "tsmc.k") == 1000.0
    result = _set_double(tester, "tsmc.k", 800.0)
    assert result.successful is True
    assert _get_double(tester, "tsmc.k") == 800.0
    # the node still answers with the new gain
    tester.publish(1, 1e-3)
    assert tester.spin_until(lambda: answered(tester, 1))


def test_bad_parameter_at_start_exits_2_naming_it(ros_domain):
    result = subprocess.run(
        node_command("pdsr_control", "tsmc_node", "-p", "smc.lambda:=-10.0"),
        env=ros_environment(ros_domain),
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
    )
    assert result.returncode == 2  # the exit code of a refused parameter (pdsr_common.node_main)
    assert "smc.lambda" in result.stdout + result.stderr
