"""tsmc_node stops on SIGINT (and SIGTERM) in every phase of a run: while starting, waiting for
its first state, in the middle of a lockstep run, right after the plant finished.

Each case asserts that the process exited, with exit code 0 (SIGINT while Python is still
importing, before rclpy's handler exists, is Python's own KeyboardInterrupt: the process dies of
SIGINT or exits 1) and without a traceback. ``LIVENESS_S`` is a generous bound that a stuck
process would exceed, not a timing measurement. Starts ROS processes: run under the ROS lock.
Background: docs/reliability.md, "Stopping a node"."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest
from pdsr_common.testing import node_command
from pdsr_sim.config_files import base_config_files
from repo_paths import CONFIG_DIR

pytestmark = pytest.mark.ros
LIVENESS_S = 20.0
"""How long a signalled node gets to exit before the test calls it stuck [s]."""
START_TIMEOUT_S = 60.0


def ros_args(*overrides: str) -> list[str]:
    args: list[str] = []
    for path in base_config_files(CONFIG_DIR):
        args += ["--params-file", str(path)]
    for override in overrides:
        args += ["-p", override]
    return args


def stopped(process, sig: int = signal.SIGINT) -> int:
    """Send ``sig`` to the node and return its exit code; fail if it does not exit."""
    process.send(sig)
    try:
        return process.wait(timeout=LIVENESS_S)
    except subprocess.TimeoutExpired:
        pytest.fail(f"still running {LIVENESS_S:g} s after {signal.Signals(sig).name}:\n"
                    f"{process.output()[-3000:]}")


def controller(ros_processes, *overrides: str):
    return ros_processes("tsmc_node", node_command("pdsr_control", "tsmc_node",
                                                   *ros_args(*overrides)))


def test_sigint_while_starting(ros_processes):
    node = controller(ros_processes)
    time.sleep(0.3)  # Python is still importing (rclpy alone takes longer)
    code = stopped(node)
    assert code in (0, 1, -signal.SIGINT), node.output()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stop_before_the_first_state(ros_processes, sig):
    node = controller(ros_processes)
    assert node.wait_for_output("controller at", START_TIMEOUT_S), node.output()
    assert stopped(node, sig) == 0, node.output()
    assert "Traceback" not in node.output()


def lockstep_graph(ros_processes, horizon: float):
    node = controller(ros_processes)
    slope = ros_processes("slope", node_command("pdsr_sim", "slope_scheduler_node",
                                                *ros_args()))
    plant = ros_processes("plant", node_command("pdsr_sim", "plant_node",
                                                *ros_args(f"horizon:={horizon}",
                                                          "min_subscribers:=1")))
    return node, slope, plant


def test_sigint_in_the_middle_of_a_lockstep_run(ros_processes):
    node, _slope, plant = lockstep_graph(ros_processes, horizon=30.0)
    # Progress lines every 3 s of simulated time: at "t = 3 s" the controller has answered
    # 3000 states and 27 s of the run are still to come.
    assert plant.wait_for_output("t = 3 s of 30 s", START_TIMEOUT_S + 60), plant.output()
    assert plant.process.poll() is None
    assert stopped(node) == 0, node.output()
    assert "Traceback" not in node.output()


def test_sigint_right_after_the_plant_finished(ros_processes):
    node, _slope, plant = lockstep_graph(ros_processes, horizon=0.5)
    assert plant.wait(timeout=START_TIMEOUT_S + 60) == 0, plant.output()
    assert stopped(node) == 0, node.output()
    assert "Traceback" not in node.output()
