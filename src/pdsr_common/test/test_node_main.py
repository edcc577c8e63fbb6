"""run_node: the exit-code policy and the clean-up order, with a stand-in node (no DDS)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("rclpy")

from pdsr_common.node_main import (
    EXIT_BAD_PARAMETER,
    EXIT_FAILURE,
    EXIT_OK,
    run_node,
)
from pdsr_common.ros_parameters import ParameterError

from pdsr_common import node_main


class StandInNode:
    """Records what run_node does to it (a real Node would start DDS discovery)."""
    def __init__(self) -> None:
        self.calls: list[str] = []

    def destroy_node(self) -> None:
        self.calls.append("destroy")


class RunFailedError(Exception):
    pass


def refuse() -> StandInNode:
    raise ParameterError("parameter 'x' = -1 is outside the allowed range [0, 1]")


def test_a_refused_parameter_is_one_fatal_line_and_exit_code_2(capfd):
    assert run_node(refuse, "some_node", []) == EXIT_BAD_PARAMETER == 2
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert "FATAL" in lines[0] and "some_node" in lines[0]
    assert "refusing to start: parameter 'x'" in lines[0]


def test_the_spin_result_is_the_exit_code_and_cleanup_runs_before_destroy():
    node = StandInNode()

    def spin(n: StandInNode) -> int:
        n.calls.append("spin")
        return EXIT_FAILURE

    code = run_node(lambda: node, "some_node", [], spin=spin,
                    cleanup=lambda n: n.calls.append("cleanup"))
    assert code == 1
    assert node.calls == ["spin", "cleanup", "destroy"]


def test_ctrl_c_while_spinning_is_exit_0_with_cleanup():
    node = StandInNode()

    def spin(n: StandInNode) -> None:
        raise KeyboardInterrupt

    code = run_node(lambda: node, "some_node", [], spin=spin,
                    cleanup=lambda n: n.calls.append("cleanup"))
    assert code == EXIT_OK == 0
    assert node.calls == ["cleanup", "destroy"]


def test_a_listed_failure_is_exit_code_1_and_others_propagate(capfd):
    node = StandInNode()

    def spin(n: StandInNode) -> None:
        raise RunFailedError("disk full")

    assert run_node(lambda: node, "some_node", [], spin=spin, failures=(RunFailedError,)) == 1
    assert "error: disk full" in capfd.readouterr().err
    assert node.calls == ["destroy"]

    other = StandInNode()
    with pytest.raises(RunFailedError):
        run_node(lambda: other, "some_node", [], spin=spin)
    assert other.calls == ["destroy"]  # destroyed, and rclpy shut down, even then


def test_rclpy_is_shut_down_after_every_run():
    import rclpy

    run_node(refuse, "some_node", [])
    assert not rclpy.ok()


def test_missing_params_files_are_named(tmp_path):
    from pdsr_common.node_main import missing_params_files

    (tmp_path / "config").mkdir()
    (tmp_path / "config" / "a.yaml").write_text("{}")
    argv = ["node", "--ros-args", "--params-file", "config/a.yaml",
            "--params-file", "config/b.yaml", "--params-file", str(tmp_path / "config/a.yaml")]
    # a.yaml exists relative to tmp_path and absolutely; b.yaml does not.
    assert missing_params_files(argv, cwd=tmp_path) == ["config/b.yaml"]
    # From another folder the relative one is missing too.
    assert missing_params_files(argv, cwd=tmp_path / "config") == ["config/a.yaml",
                                                                  "config/b.yaml"]
    # Outside --ros-args the words are the program's own arguments.
    assert missing_params_files(["node", "--params-file", "nothing.yaml"], cwd=tmp_path) == []


@pytest.mark.parametrize("text, expected", [
    ('/**:\n  ros__parameters:\n    horizon: "two seconds"\n',
     "bad.yaml: parameter 'horizon' must be a number, got 'two seconds'"),
    ("/**:\n  ros__parameters:\n    horizon: [2\n", "bad.yaml:4: not valid YAML: "),
])
def test_a_refused_params_file_stops_before_rclpy_init_with_one_fatal_line(
        tmp_path, capfd, text, expected):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    built = []
    argv = ["node", "--ros-args", "--params-file", str(bad)]
    assert run_node(lambda: built.append(1), "some_node", argv) == EXIT_BAD_PARAMETER
    assert built == []  # nothing was constructed
    lines = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "FATAL" in lines[0] and "some_node" in lines[0], lines
    assert f"refusing to start: {tmp_path}/{expected}" in lines[0]


def test_an_empty_params_file_is_one_warning(tmp_path, capfd):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    node = StandInNode()
    argv = ["node", "--ros-args", "--params-file", str(empty)]
    assert run_node(lambda: node, "some_node", argv, spin=lambda n: EXIT_OK) == EXIT_OK
    lines = [line for line in capfd.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and "WARN" in lines[0], lines
    assert f"{empty}: empty parameter file" in lines[0]


def test_relative_params_file_from_another_folder_is_one_line(tmp_path):
    from ament_index_python.packages import get_package_prefix

    exe = f"{get_package_prefix('pdsr_control')}/lib/pdsr_control/tsmc_node"
    result = subprocess.run([exe, "--ros-args", "--params-file", "config/tsmc.yaml"],
                            cwd=tmp_path, capture_output=True, text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert lines[0] == (f"tsmc_node: --params-file config/tsmc.yaml: no such file (a relative "
                        f"path is taken from the current folder, {tmp_path})")


def test_teardown_runs_with_default_signal_actions_and_restores_the_handlers():
    """During destroy_node, SIGINT and SIGTERM terminate (rclpy's handlers are uninstalled: its
    SIGTERM handler only shuts the context down); afterwards the Python handlers of before."""
    seen = {}

    class Recording(StandInNode):
        def destroy_node(self) -> None:
            seen["int"] = signal.getsignal(signal.SIGINT)
            seen["term"] = signal.getsignal(signal.SIGTERM)
            super().destroy_node()

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert run_node(Recording, "some_node", [], spin=lambda n: None) == EXIT_OK
    assert seen == {"int": signal.SIG_DFL, "term": signal.SIG_DFL}
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


CHILD = """
import re, sys, time
from pdsr_common import node_main

class Stuck:
    def destroy_node(self):
        print("tearing down", flush=True)
        {hang}

node_main.TEARDOWN_DEADLINE_S = {deadline}
node_main.TEARDOWN_HARD_DEADLINE_S = {hard_deadline}
sys.exit(node_main.run_node(Stuck, "stuck_node", [], spin=lambda node: None))
"""
LIVENESS_S = 20.0
"""How long a child that must end gets (a liveness bound, not a timing measurement) [s]."""


def _child(hang: str, deadline: float, hard_deadline: float):
    return subprocess.Popen([sys.executable, "-c", CHILD.format(hang=hang, deadline=deadline,
                                                          hard_deadline=hard_deadline)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))


def _ended(child) -> tuple[str, str]:
    """The output of a child whose hung teardown must end by itself; fails past LIVENESS_S."""
    try:
        return child.communicate(timeout=LIVENESS_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        pytest.fail(f"the hung teardown was not ended within {LIVENESS_S:g} s")


def test_a_teardown_hung_in_a_call_that_holds_the_gil_still_ends_the_process():
    """A C call that never returns and holds the GIL (exponential regex backtracking, as rcl's
    DDS teardown holds it): a Python timer thread could not run; faulthandler's watchdog ends
    the process after the deadline with exit code 1 and the stack of where it hung."""
    child = _child("re.match(r'(a+)+$', 'a' * 48 + 'b')", deadline=0.5, hard_deadline=1.0)
    out, err = _ended(child)
    assert "tearing down" in out
    assert child.returncode == 1, err
    assert "Timeout" in err and "destroy_node" in err  # faulthandler names the stuck frame


def test_sigterm_ends_a_stuck_teardown_at_once():
    """With rclpy's handler installed SIGTERM only shut the context down and the process slept
    on; now it is the default action: the process dies of SIGTERM."""
    child = _child("time.sleep(120)", deadline=300.0, hard_deadline=300.0)
    try:
        assert child.stdout.readline().strip() == "tearing down"
        child.send_signal(signal.SIGTERM)
        child.wait(timeout=LIVENESS_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"SIGTERM did not end the stuck teardown within {LIVENESS_S:g} s")
    finally:
        if child.poll() is None:
            child.kill()
        child.communicate()
    assert child.returncode == -signal.SIGTERM


def test_a_teardown_hung_where_the_gil_is_free_exits_with_the_run_code():
    """A hang that releases the GIL (a sleep, a wait in C that drops it): the timer thread ends
    the process first, with the run's own exit code (0: the run was fine), before the
    faulthandler backstop (exit 1)."""
    child = _child("time.sleep(120)", deadline=0.5, hard_deadline=60.0)
    _out, err = _ended(child)
    assert child.returncode == 0, err
    assert "middleware teardown did not finish within 0.5 s" in err


def swallowed_sigint() -> None:
    """Send this process SIGINT and lose its KeyboardInterrupt, as library code that catches
    everything would."""
    try:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.2)  # the Python handler runs here, in the main thread
    except KeyboardInterrupt:
        pass


def spin_waiting_for_done(rounds: int = 2000):
    """A stand-in for the default spin: returns once ``done()`` holds, fails after ``rounds``."""

    def spin(node, done):
        for _ in range(rounds):
            if done():
                return
            time.sleep(0.001)
        raise AssertionError("the spin was never told to stop")

    return spin


def test_a_ctrl_c_lost_during_start_up_still_stops_the_node(monkeypatch):
    monkeypatch.setattr(node_main, "spin_until_shutdown", spin_waiting_for_done())

    def make_node() -> StandInNode:
        swallowed_sigint()
        return StandInNode()

    assert run_node(make_node, "some_node", []) == EXIT_OK


def test_a_ctrl_c_lost_while_spinning_still_stops_the_default_spin(monkeypatch):
    wait = spin_waiting_for_done()

    def spin(node, done):
        swallowed_sigint()
        wait(node, done)

    monkeypatch.setattr(node_main, "spin_until_shutdown", spin)
    assert run_node(StandInNode, "some_node", []) == EXIT_OK


def test_sigint_stops_a_node_started_with_sigint_ignored(monkeypatch):
    """A shell without job control starts background commands (run_scenario.sh's nodes) with
    SIGINT ignored; from run_node on, SIGINT stops the node all the same."""
    wait = spin_waiting_for_done()

    def spin(node, done):
        swallowed_sigint()
        wait(node, done)

    monkeypatch.setattr(node_main, "spin_until_shutdown", spin)
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        assert run_node(StandInNode, "some_node", []) == EXIT_OK
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # put back as found
    finally:
        signal.signal(signal.SIGINT, previous)


class ParameterNode(StandInNode):
    """A stand-in with declared parameters (``has_parameter``/``get_parameter`` as rclpy's)."""

    def __init__(self, **values: object) -> None:
        super().__init__()
        self.values = {name.replace("__", "."): value for name, value in values.items()}

    def has_parameter(self, name: str) -> bool:
        return name in self.values

    def get_parameter(self, name: str):
        return type("Parameter", (), {"value": self.values[name]})()


def test_the_priority_asked_for_is_realtime_priority_in_realtime_mode_only():
    assert node_main.requested_priority(ParameterNode(mode="realtime", realtime__priority=50)) == 50
    assert node_main.requested_priority(ParameterNode(mode="lockstep", realtime__priority=50)) == 0
    assert node_main.requested_priority(ParameterNode(mode="realtime")) == 0  # not declared
    assert node_main.requested_priority(StandInNode()) == 0
    recorder = ParameterNode(mode="realtime", realtime__priority=50)
    recorder.realtime_priority = 40  # the node's own choice wins
    assert node_main.requested_priority(recorder) == 40


def test_the_cpu_latency_asked_for_is_realtime_cpu_latency_us_in_realtime_mode_only():
    assert node_main.requested_cpu_latency(
        ParameterNode(mode="realtime", realtime__cpu_latency_us=0)) == 0
    assert node_main.requested_cpu_latency(
        ParameterNode(mode="lockstep", realtime__cpu_latency_us=0)) == -1
    assert node_main.requested_cpu_latency(ParameterNode(mode="realtime")) == -1  # undeclared
    assert node_main.requested_cpu_latency(StandInNode()) == -1


class Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def info(self, text: str) -> None:
        self.lines.append(("info", text))

    def warn(self, text: str) -> None:
        self.lines.append(("warn", text))


def fake_calls(refuse: bool) -> node_main.SystemCalls:
    def set_fifo(_tid: int, _priority: int) -> None:
        if refuse:
            raise PermissionError(1, "Operation not permitted")

    return node_main.SystemCalls(set_fifo=set_fifo, thread_ids=lambda: [1],
                                 lock_memory=lambda _flags: None, may_lock_all=lambda: True)


def test_cpu_latency_one_info_line_when_held_one_warning_when_refused_none_for_minus_one():
    logger = Logger()
    node_main.apply_cpu_latency(0, logger, lambda _us: 3)
    assert logger.lines == [("info", "CPU wake-up latency held at <= 0 us (/dev/cpu_dma_latency)")]

    def refuse(_us: int) -> int:
        raise PermissionError(13, "Permission denied")

    logger = Logger()
    node_main.apply_cpu_latency(0, logger, refuse)
    assert len(logger.lines) == 1 and logger.lines[0][0] == "warn"
    assert "idle CPUs may wake late" in logger.lines[0][1]
    logger = Logger()
    node_main.apply_cpu_latency(-1, logger, refuse)
    assert logger.lines == []


def test_one_info_line_when_granted_one_warning_when_refused_none_for_zero():
    logger = Logger()
    node_main.apply_realtime_priority(50, logger, fake_calls(refuse=False))
    assert logger.lines == [("info", "SCHED_FIFO 50, memory locked")]
    logger = Logger()
    node_main.apply_realtime_priority(50, logger, fake_calls(refuse=True))
    assert len(logger.lines) == 1 and logger.lines[0][0] == "warn"
    assert "running at normal priority: latency not protected" in logger.lines[0][1]
    logger = Logger()
    node_main.apply_realtime_priority(0, logger, fake_calls(refuse=False))
    assert logger.lines == []


class FakePublisher:
    """A publisher whose subscribers acknowledge after ``unacked_waits`` waits (never: -1)."""

    def __init__(self, topic: str, reliability, unacked_waits: int) -> None:
        from types import SimpleNamespace

        self.topic_name = topic
        self.qos_profile = SimpleNamespace(reliability=reliability)
        self.unacked_waits = unacked_waits
        self.waits: list[float] = []

    def wait_for_all_acked(self, timeout) -> bool:
        self.waits.append(timeout.nanoseconds / 1e9)
        if self.unacked_waits < 0:
            time.sleep(timeout.nanoseconds / 1e9)
            return False
        if len(self.waits) > self.unacked_waits:
            return True
        return False


def test_flush_waits_for_reliable_publishers_only_and_names_the_unacknowledged():
    from rclpy.qos import ReliabilityPolicy

    late = FakePublisher("/torque_command", ReliabilityPolicy.RELIABLE, unacked_waits=3)
    never = FakePublisher("/controller_state", ReliabilityPolicy.RELIABLE, unacked_waits=-1)
    lossy = FakePublisher("/pose", ReliabilityPolicy.BEST_EFFORT, unacked_waits=-1)
    node = StandInNode()
    node.publishers = [late, lossy, never]
    assert node_main.flush_publishers(node, timeout_s=0.5) == ["/controller_state"]
    assert len(late.waits) == 4  # three unacknowledged slices, then acknowledged
    assert lossy.waits == []  # best effort: nothing to wait for
    # every wait is one slice at most, and the whole flush keeps to its budget
    assert max(late.waits + never.waits) <= node_main.FLUSH_SLICE_S
    assert sum(never.waits) <= 0.5 + 1e-9


class ContextStandIn:
    def __init__(self, ok: bool) -> None:
        self._ok = ok

    def ok(self) -> bool:
        return self._ok


def test_a_stopped_node_is_flushed_before_cleanup_while_its_context_is_valid(monkeypatch):
    """SIGTERM (as SIGINT) ends the spin as a clean stop with rclpy's context still valid:
    the node's reliable publishers are flushed, then cleanup, then destroy."""
    node = StandInNode()
    node.context = ContextStandIn(ok=True)
    monkeypatch.setattr(node_main, "flush_publishers",
                        lambda n, timeout_s: n.calls.append(f"flush {timeout_s:g}") or [])

    def spin(n: StandInNode) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises KeyboardInterrupt here
        n.calls.append("spin went on")

    code = run_node(lambda: node, "some_node", [], spin=spin,
                    cleanup=lambda n: n.calls.append("cleanup"))
    assert code == EXIT_OK
    assert node.calls == [f"flush {node_main.FLUSH_TIMEOUT_S:g}", "cleanup", "destroy"]


def test_rclpy_installs_no_signal_handler_of_its_own_in_a_node_process():
    """rclpy's handler would shut the context down at SIGINT, before the flush."""
    from rclpy.signals import SignalHandlerOptions, get_current_signal_handlers_options

    seen = []

    def spin(_node: StandInNode) -> None:
        seen.append(get_current_signal_handlers_options())

    assert run_node(StandInNode, "some_node", [], spin=spin) == EXIT_OK
    assert seen == [SignalHandlerOptions.NO]
