"""Node tests: plant_node and slope_scheduler_node as processes, a test-side controller here.

Need the built workspace (``source scripts/env.sh``); skipped otherwise.
"""

from __future__ import annotations

import math
import re
import time

import pytest
from pdsr_driver.config import CommandRules
from pdsr_sim.disturbances import DisturbanceConfig
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile

START_TIMEOUT_S = 20.0
STEP_TIMEOUT_S = 30.0
"""Generous bound for an awaited state (a starved plant or test process; no timing asserted)."""
EXIT_TIMEOUT_S = 20.0
LOCKSTEP_STEPS = 150
HOLD_AT_SEQ = 40
HOLD_S = 0.4
NAN_AT_SEQ = 60
STALE_AT_SEQ = 70
COMMAND = 0.4
SAFE_TORQUE = -0.2
RATE_HZ = 1000.0


class FakeController:
    """A minimal controller: records plant_state and publishes torque_command on request."""

    def __init__(self, context) -> None:
        from pdsr_common.qos import STREAM_QOS
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from pdsr_msgs.msg import PlantState, TorqueCommand

        self._command_type = TorqueCommand
        self.node = Node("test_controller", context=context)
        self.states: list[tuple[float, object]] = []
        self.node.create_subscription(PlantState, "plant_state",
                                      lambda m: self.states.append((time.monotonic(), m)),
                                      STREAM_QOS)
        self.publisher = self.node.create_publisher(TorqueCommand, "torque_command", STREAM_QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def wait_matched(self, timeout: float) -> bool:
        """Until the plant's torque_command reader is matched: an answer published before is
        lost (volatile), and a lockstep plant would wait for it forever."""
        end = time.monotonic() + timeout
        while self.publisher.get_subscription_count() == 0 and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
        return self.publisher.get_subscription_count() > 0

    def wait_states(self, count: int, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while len(self.states) < count and time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
        return len(self.states) >= count

    def answer(self, state, torque: float) -> None:
        msg = self._command_type()
        msg.header.stamp = state.header.stamp
        msg.state_seq = state.seq
        msg.torque = torque
        msg.torque_unsaturated = torque
        self.publisher.publish(msg)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def _lockstep_torque(seq: int) -> float:
    return math.nan if seq == NAN_AT_SEQ else COMMAND


def test_lockstep_one_step_per_answer_nan_never_applied(ros_context, domain_id, start_node):
    horizon = LOCKSTEP_STEPS / RATE_HZ
    common = {"horizon": horizon, "control_rate_hz": RATE_HZ}
    plant = start_node("plant_node", {**common, "plant.safe_torque": SAFE_TORQUE,
                                      "disturbance.type": "none"}, domain_id)
    start_node("slope_scheduler_node", common, domain_id)
    controller = FakeController(ros_context)
    try:
        assert controller.wait_states(1, START_TIMEOUT_S), plant.output()
        assert controller.wait_matched(START_TIMEOUT_S), plant.output()
        answered = 0
        while answered < LOCKSTEP_STEPS:
            assert controller.wait_states(answered + 1, STEP_TIMEOUT_S), plant.output()
            # Exactly one new state per answered state, and it is the next seq.
            assert len(controller.states) == answered + 1
            _, state = controller.states[answered]
            assert state.seq == answered
            if state.seq == HOLD_AT_SEQ:
                controller.spin_for(HOLD_S)  # no answer -> no progress
                assert len(controller.states) == answered + 1
            if state.seq == STALE_AT_SEQ:
                controller.answer(controller.states[answered - 1][1], 1.0)  # stale: ignored
                controller.spin_for(0.05)
                assert len(controller.states) == answered + 1
            controller.answer(state, _lockstep_torque(state.seq))
            answered += 1
        assert plant.wait(EXIT_TIMEOUT_S) == 0, plant.output()
        controller.spin_for(0.1)
        # The state at the horizon is published (unanswered), then the plant stops.
        assert len(controller.states) == LOCKSTEP_STEPS + 1
        assert controller.states[-1][1].seq == LOCKSTEP_STEPS
    finally:
        controller.close()
    assert "horizon" in plant.output()

    # The same run offline: identical numbers (one source of truth for the physics).
    sim = PlantSimulator(PlantConfig(commands=CommandRules(safe_torque=SAFE_TORQUE),
                                     horizon=horizon, disturbance=DisturbanceConfig(type="none")))
    profile = make_slope_profile(SlopeProfileConfig())
    for _, state in controller.states:
        slope = profile(sim.t)
        expected = sim.sample(slope)
        assert state.header.stamp.sec * 1_000_000_000 + state.header.stamp.nanosec == round(
            expected.t * 1e9)
        for name in ("theta", "theta_dot", "phi", "phi_dot", "x", "alpha", "alpha_dot",
                     "alpha_ddot", "applied_torque", "applied_state_seq"):
            assert getattr(state, name) == getattr(expected, name), (state.seq, name)
        sim.step(_lockstep_torque(state.seq), slope)
    applied = {state.seq: state.applied_torque for _, state in controller.states}
    assert applied[NAN_AT_SEQ + 1] == SAFE_TORQUE  # the NaN was replaced by the safe torque
    assert applied[NAN_AT_SEQ] == applied[NAN_AT_SEQ + 2] == COMMAND
    assert all(math.isfinite(v) for v in applied.values())
    # Which command acted: the answer to the previous state, none for the NaN and at start.
    applied_seq = {state.seq: state.applied_state_seq for _, state in controller.states}
    assert applied_seq == {seq: -1 if seq in (0, NAN_AT_SEQ + 1) else seq - 1
                           for seq in applied_seq}


@pytest.mark.realtime
def test_realtime_watchdog_applies_safe_torque_and_recovers(ros_context, domain_id, start_node):
    rate = 200.0
    timeout = 0.15
    common = {"mode": "realtime", "control_rate_hz": rate, "horizon": 30.0}
    start_node("plant_node", {**common, "plant.command_timeout": timeout,
                              "plant.safe_torque": SAFE_TORQUE}, domain_id)
    start_node("slope_scheduler_node", common, domain_id)
    controller = FakeController(ros_context)
    try:
        assert controller.wait_states(1, START_TIMEOUT_S)
        assert controller.wait_matched(START_TIMEOUT_S)

        def run(seconds: float, torque: float | None, until=None) -> float:
            """Answer every new state with ``torque`` (None: stay silent) for ``seconds``, and
            then on until ``until(newest state)`` holds (at most STEP_TIMEOUT_S more: a starved
            plant can trip its watchdog for a while, a starved test reads states late);
            return the wall time of the last answer."""
            last = time.monotonic()
            seen = len(controller.states)
            end = time.monotonic() + seconds
            give_up = end + STEP_TIMEOUT_S
            while True:
                now = time.monotonic()
                if now >= end and (until is None or now >= give_up or (
                        controller.states and until(controller.states[-1][1]))):
                    break
                controller.executor.spin_once(timeout_sec=0.002)
                while torque is not None and seen < len(controller.states):
                    controller.answer(controller.states[seen][1], torque)
                    last = time.monotonic()
                    seen += 1
            return last

        def applied(torque: float):
            return lambda state: state.applied_torque == torque

        run(0.5, COMMAND, until=applied(COMMAND))
        assert controller.states[-1][1].applied_torque == COMMAND
        stopped = run(0.0, COMMAND)
        silent_from = len(controller.states)
        stopped = max(stopped, time.monotonic())
        run(timeout + 0.4, None, until=applied(SAFE_TORQUE))
        silent = controller.states[silent_from:]
        first_safe = next(t for t, s in silent if s.applied_torque == SAFE_TORQUE)
        # Never before the timeout (a little slack: the test's clock is not the plant's). How
        # soon after depends on the machine's load, so it is not asserted here: the deadline
        # logic is unit-tested with a fake clock, the figures are in benchmarks/.
        assert first_safe - stopped >= timeout - 0.05, first_safe - stopped
        assert silent[-1][1].applied_torque == SAFE_TORQUE
        # Fresh but non-finite commands are rejected: still the safe torque.
        run(0.3, math.nan)
        assert all(s.applied_torque == SAFE_TORQUE for _, s in controller.states[-20:])
        # Recovery.
        run(0.3, COMMAND, until=applied(COMMAND))
        assert controller.states[-1][1].applied_torque == COMMAND
        assert all(math.isfinite(s.applied_torque) for _, s in controller.states)
    finally:
        controller.close()


@pytest.mark.realtime
def test_realtime_link_delays_each_command_in_the_plant(ros_context, domain_id, start_node):
    rate, delay, horizon = 200.0, 0.03, 1.5
    common = {"mode": "realtime", "control_rate_hz": rate, "horizon": horizon}
    plant = start_node("plant_node", {**common, "link.command_delay": delay,
                                      "plant.safe_torque": SAFE_TORQUE}, domain_id)
    start_node("slope_scheduler_node", common, domain_id)
    controller = FakeController(ros_context)
    try:
        assert controller.wait_states(1, START_TIMEOUT_S), plant.output()
        seen = 0
        end = time.monotonic() + horizon + EXIT_TIMEOUT_S
        while plant.process.poll() is None and time.monotonic() < end:
            controller.executor.spin_once(timeout_sec=0.002)
            while seen < len(controller.states):
                controller.answer(controller.states[seen][1], COMMAND)
                seen += 1
        assert plant.wait(EXIT_TIMEOUT_S) == 0, plant.output()
    finally:
        controller.close()
    # Every command is handed on no earlier than its receipt + the delay, so every round trip
    # (publish of state n -> the plant takes its command) is at least the delay, however the
    # machine schedules the processes.
    match = re.search(r"command round trip p50/p99/max: ([\d.]+)/[\d.]+/[\d.]+ ms "
                      r"\((\d+) answered\)", plant.output())
    assert match, plant.output()
    assert float(match.group(1)) >= 1e3 * delay and int(match.group(2)) > 0
    states = [state for _, state in controller.states]
    assert any(s.applied_state_seq >= 0 for s in states)
    assert states[0].seq == 0 and states[0].applied_state_seq == -1  # nothing applied yet
    for s in states[1:]:
        assert s.applied_state_seq < s.seq
        assert s.applied_torque == (COMMAND if s.applied_state_seq >= 0 else SAFE_TORQUE)


@pytest.mark.parametrize("node,params,expected", [
    ("plant_node", {"link.loss": 1.0}, "link.loss"),
    ("plant_node", {"link.command_delay": -0.004}, "link.command_delay"),
    ("plant_node", {"robot.shell_mass": -1.0}, "robot.shell_mass"),
    ("plant_node", {"robot.pendulum_length": 0.2}, "robot.pendulum_length"),
    ("plant_node", {"mode": "fast"}, "mode"),
    ("plant_node", {"actuator.torque_min": 2.0}, "actuator.torque_min"),
    ("slope_scheduler_node", {"profile.amplitude": 1.0}, "climb limit"),
    ("slope_scheduler_node", {"profile.type": "zigzag"}, "profile.type"),
    ("slope_scheduler_node", {"profile.type": "piecewise", "profile.file": "/nonexistent.csv"},
     "profile.file"),
])
def test_bad_parameters_exit_2_naming_the_parameter(domain_id, start_node, node, params,
                                                    expected):
    process = start_node(node, params, domain_id)
    code = process.wait(EXIT_TIMEOUT_S)
    assert code == 2  # the exit code of a refused parameter (pdsr_common.node_main)
    assert expected in process.output(), process.output()
