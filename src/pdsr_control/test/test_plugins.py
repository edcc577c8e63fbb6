"""Controllers as plug-ins (pdsr_control.plugins, docs/controllers.md): the registry, the
refusals, the scalar-per-run batch form, and on a running tsmc_node a plug-in's declared
parameters and the two parameter papercuts of issue 21 (``ros2 param set`` of the other law's
gain, of an undeclared name)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from pdsr_common.parameter_registry import known_parameters
from pdsr_common.testing import node_command, ros_environment
from pdsr_control.controller_base import Measurement
from pdsr_control.controllers import make_controller, update_parameters
from pdsr_control.parameters import PARAMETER_SPECS, ControllerConfig
from pdsr_control.smc import SmcController
from pdsr_control.tsmc import TsmcController

from pdsr_control import plugins

START_TIMEOUT_S = 60.0
"""Generous bound for a node to start / a CLI call to find it (not a timing figure)."""


def test_built_in_laws_are_registered_through_the_entry_points():
    names = plugins.controller_names()
    assert names[:2] == ("tsmc", "smc")
    assert plugins.load_plugin("tsmc") is plugins.TSMC and plugins.load_plugin("smc") is plugins.SMC
    assert type(make_controller(ControllerConfig())) is TsmcController
    smc = ControllerConfig.from_parameters({"controller": "smc"})
    assert type(make_controller(smc)) is SmcController
    # the schema's choices are the registry's
    spec = next(s for s in PARAMETER_SPECS if s.name == "controller")
    assert spec.choices == names


def test_unknown_controller_is_refused_naming_the_registered_ones():
    with pytest.raises(ValueError) as error:
        ControllerConfig.from_parameters({"controller": "pid"})
    assert "'pid'" in str(error.value) and "\n" not in str(error.value)
    assert all(f"'{name}'" in str(error.value) for name in plugins.controller_names())
    with pytest.raises(ValueError, match=r"registered: tsmc, smc"):
        plugins.load_plugin("pid")


def test_the_other_laws_gains_are_refused_at_run_time():
    config = ControllerConfig.from_parameters({"controller": "smc"})
    controller = make_controller(config)
    with pytest.raises(ValueError, match=r"'tsmc\.k' is not read by the running 'smc'"):
        update_parameters(controller, config, {"tsmc.k": 900.0})
    assert controller.gains == config.smc  # untouched
    assert update_parameters(controller, config, {"smc.switching_gain": 12.0}).smc \
        .switching_gain == 12.0
    tsmc = ControllerConfig()
    with pytest.raises(ValueError, match=r"'smc\.lambda' is not read by the running 'tsmc'"):
        update_parameters(make_controller(tsmc), tsmc, {"smc.lambda": 3.0})


def test_scalar_per_run_is_the_scalar_controller_on_each_run():
    config = ControllerConfig.from_parameters({"controller": "smc", "control_rate_hz": 100.0})
    vector = plugins.ScalarPerRun(lambda: make_controller(config), 3)
    scalars = [make_controller(config) for _ in range(3)]
    thetas = np.array([0.1, -0.05, 0.0])
    for n in range(5):
        theta_dot = np.array([0.2, 0.0, -0.3]) * n
        out = vector.update(Measurement(n / 100.0, thetas, theta_dot, 0.05))
        for i, scalar in enumerate(scalars):
            expected = scalar.update(Measurement(n / 100.0, float(thetas[i]),
                                                 float(theta_dot[i]), 0.05))
            assert out.torque[i] == expected.torque and out.error[i] == expected.error


SERVICE_DISCOVERY_FAILURES = ("Wait for service timed out", "no answer from")
"""How ``ros2 param`` fails while the node's parameter services are not matched yet (a fresh CLI
process on a loaded machine; the CLI waits 5 s, as ros2cli)."""
PARAM_ATTEMPTS = 5


def _ros2(domain: int, *args: str) -> subprocess.CompletedProcess:
    """``ros2 ARGS``, called again while it fails for want of the parameter services (every call
    here is idempotent)."""
    from ament_index_python.packages import get_package_prefix

    ros2 = Path(get_package_prefix("pdsr_cli")) / "lib" / "pdsr_cli" / "ros2"
    for _ in range(PARAM_ATTEMPTS):
        result = subprocess.run([str(ros2), *args, "--spin-time", str(START_TIMEOUT_S)],
                                env=ros_environment(domain), capture_output=True, text=True,
                                timeout=2 * START_TIMEOUT_S, stdin=subprocess.DEVNULL)
        if not any(failure in result.stderr for failure in SERVICE_DISCOVERY_FAILURES):
            break
    return result


def test_param_set_names_what_it_refuses(ros_processes, ros_domain):
    node = ros_processes("tsmc_node", node_command("pdsr_control", "tsmc_node", "-p",
                                                   "controller:=smc"))
    assert node.wait_for_output("smc controller", START_TIMEOUT_S), node.output()
    other = _ros2(ros_domain, "param", "set", "/tsmc_node", "tsmc.k", "900.0")
    assert other.returncode == 1, other.stdout + other.stderr
    assert "'tsmc.k' is not read by the running 'smc' controller" in other.stderr
    assert _ros2(ros_domain, "param", "get", "/tsmc_node", "tsmc.k").stdout == \
        "Double value is: 1000.0\n"
    undeclared = _ros2(ros_domain, "param", "set", "/tsmc_node", "smc.lamda", "3.0")
    assert undeclared.returncode == 1
    assert undeclared.stderr.strip() == ("Setting parameter failed: parameter 'smc.lamda' is not "
                                         "declared by /tsmc_node (closest declared: "
                                         "'smc.lambda')"), undeclared.stderr


def test_tsmc_node_declares_a_plug_ins_parameters(ros_processes, ros_domain):
    if "pd_example" not in plugins.controller_names():
        pytest.skip("examples/pdsr_pd_controller is not built (scripts/setup.sh)")
    node = ros_processes("tsmc_node", node_command(
        "pdsr_control", "tsmc_node", "-p", "controller:=pd_example", "-p",
        "pd_example.kp:=42.0"))
    assert node.wait_for_output("pd_example controller", START_TIMEOUT_S), node.output()
    assert _ros2(ros_domain, "param", "get", "/tsmc_node", "pd_example.kp").stdout == \
        "Double value is: 42.0\n"
    changed = _ros2(ros_domain, "param", "set", "/tsmc_node", "pd_example.kd", "7.5")
    assert changed.returncode == 0, changed.stderr
    assert "pd_example.kd=7.5" in node.output() or node.wait_for_output("pd_example.kd=7.5",
                                                                       START_TIMEOUT_S)
    # a key no component declares is still refused at start, naming the closest known one
    assert "pd_example.kp" in known_parameters()
    typo = subprocess.run(node_command("pdsr_control", "tsmc_node", "-p",
                                       "controller:=pd_example", "-p", "pd_example.kq:=1.0"),
                          env=ros_environment(ros_domain), capture_output=True, text=True,
                          timeout=2 * START_TIMEOUT_S, stdin=subprocess.DEVNULL)
    assert typo.returncode == 2
    assert "unknown parameter 'pd_example.kq' (closest known: 'pd_example.kp')" in \
        typo.stdout + typo.stderr

