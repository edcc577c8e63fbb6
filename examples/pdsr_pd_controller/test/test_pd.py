"""The PD example plug-in: its law on hand-computed samples, its closed loop on the model (the
textbook error dynamics), and its registration: pdsr_offline and a batch run it."""

from __future__ import annotations

import json
import math
import subprocess

import pytest
from pdsr_common.testing import node_command
from pdsr_control.controller_base import Measurement
from pdsr_control.controller_model import drift, input_gain
from pdsr_control.controllers import make_controller, update_parameters
from pdsr_control.parameters import ControllerConfig
from pdsr_control.plugins import controller_names, load_plugin
from pdsr_pd_controller.pd import PLUGIN, PdController, pd_law


def test_law_on_hand_computed_samples():
    # desired = 0 - 100 * 0.1 - 20 * (-0.2) = -6; u = (-6 - (-50)) / 150 = 44 / 150
    desired, u = pd_law(0.1, -0.2, 0.0, 0.0, 0.0, -50.0, 150.0, 100.0, 20.0)
    assert desired == pytest.approx(-6.0) and u == pytest.approx(44.0 / 150.0)
    # with a moving reference: desired = 2 - 4 * (0.3 - 0.1) - 1 * (0 - 0.5) = 1.7;
    # u = (1.7 - 0.2) / 3 = 0.5
    desired, u = pd_law(0.3, 0.0, 0.1, 0.5, 2.0, 0.2, 3.0, 4.0, 1.0)
    assert desired == pytest.approx(1.7) and u == pytest.approx(0.5)


def test_controller_compensates_the_model_and_saturates():
    config = ControllerConfig.from_parameters({"controller": "pd_example",
                                               "pd_example.kp": 50.0, "pd_example.kd": 10.0})
    controller = make_controller(config)
    assert isinstance(controller, PdController) and controller.name == "pd_example"
    out = controller.update(Measurement(0.0, 0.1, 0.0, 0.0))  # level plane: theta_e = 0
    f, g = drift(config.model, 0.1, 0.0, 0.0), input_gain(config.model, 0.1)
    assert out.virtual_control == pytest.approx(-5.0)  # -50 * 0.1
    assert out.torque_unsaturated == pytest.approx((-5.0 - f) / g)
    assert out.observer_reset and not controller.update(Measurement(0.001, 0.1, 0.0, 0.0)
                                                         ).observer_reset
    stiff = make_controller(ControllerConfig.from_parameters({
        "controller": "pd_example", "pd_example.kp": 1.0e6}))
    assert stiff.update(Measurement(0.0, -0.1, 0.0, 0.0)).torque == 1.5  # output.torque_max
    assert stiff.update(Measurement(0.0, 0.1, 0.0, 0.0)).torque == -1.0  # output.torque_min


def test_closed_loop_on_its_own_model_is_critically_damped():
    # kp = w^2, kd = 2 w: e(t) = e0 (1 + w t) exp(-w t) for theta_ddot = f + g u exactly
    w, e0, period = 10.0, 0.05, 1.0e-4
    config = ControllerConfig.from_parameters({
        "controller": "pd_example", "pd_example.kp": w * w, "pd_example.kd": 2.0 * w,
        "control_rate_hz": 1.0 / period, "output.torque_min": -100.0,
        "output.torque_max": 100.0})
    controller = make_controller(config)
    theta, theta_dot = e0, 0.0
    for n in range(5000):  # 0.5 s, semi-implicit Euler (error O(w Ts) = 1e-3 of e0)
        u = controller.update(Measurement(n * period, theta, theta_dot, 0.0)).torque
        theta_ddot = drift(config.model, theta, theta_dot, 0.0) + input_gain(config.model,
                                                                              theta) * u
        theta_dot += theta_ddot * period
        theta += theta_dot * period
        t = (n + 1) * period
        assert theta == pytest.approx(e0 * (1 + w * t) * math.exp(-w * t), abs=2e-3 * e0)


def test_registered_and_changed_at_run_time():
    assert "pd_example" in controller_names() and load_plugin("pd_example") is PLUGIN
    config = ControllerConfig.from_parameters({"controller": "pd_example"})
    controller = make_controller(config)
    new = update_parameters(controller, config, {"pd_example.kd": 5.0})
    assert new.gains.kd == 5.0 and controller.gains.kd == 5.0
    with pytest.raises(ValueError, match=r"'tsmc\.k' is not read by the running 'pd_example'"):
        update_parameters(controller, new, {"tsmc.k": 900.0})
    with pytest.raises(ValueError, match=r"position_hold\.enabled"):
        ControllerConfig.from_parameters({"controller": "pd_example",
                                          "position_hold.enabled": True})


@pytest.mark.slow  # pdsr_offline processes
def test_pdsr_offline_and_a_batch_run_it(tmp_path):
    common = ["--scenario", "constant_slope", "--controller", "pd_example", "--duration", "1"]
    single = subprocess.run([*node_command("pdsr_studies", "pdsr_offline"), *common, "--out",
                             str(tmp_path / "one")], capture_output=True, text=True, timeout=120)
    assert single.returncode == 0, single.stderr
    metrics = json.loads((tmp_path / "one" / "metrics.json").read_text())
    assert metrics["duration"] == 1.0 and 0.0 < metrics["u_max"] <= 1.5
    # no spread: every run of the batch is the single run (the scalar form per run)
    batch = subprocess.run([*node_command("pdsr_studies", "pdsr_offline"), *common, "--out",
                            str(tmp_path / "batch"), "--batch", "2", "--workers", "1",
                            "--mass-spread", "0", "--slope-offset-spread", "0",
                            "--slope-amplitude-spread", "0"],
                           capture_output=True, text=True, timeout=120)
    assert batch.returncode == 0, batch.stderr
    runs = json.loads((tmp_path / "batch" / "batch.json").read_text())["per_run"]
    assert len(runs) == 2 and all(run["metrics"] == metrics for run in runs)
    # its own gain can be swept (the default 100 is the single run; 200 is another run)
    sweep = subprocess.run([*node_command("pdsr_studies", "pdsr_offline"), *common, "--out",
                            str(tmp_path / "sweep"), "--sweep", "pd_example.kp=100:200:2",
                            "--workers", "1"], capture_output=True, text=True, timeout=120)
    assert sweep.returncode == 0, sweep.stderr
    points = json.loads((tmp_path / "sweep" / "batch.json").read_text())["per_run"]
    assert [p["sweep"] for p in points] == [{"pd_example.kp": 100.0}, {"pd_example.kp": 200.0}]
    assert points[0]["metrics"] == metrics and points[1]["metrics"] != metrics
    unknown = subprocess.run([*node_command("pdsr_studies", "pdsr_offline"), "--scenario",
                              "constant_slope", "--controller", "pid", "--out",
                              str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert unknown.returncode == 2
    assert "registered: tsmc, smc, pd_example" in unknown.stderr.strip().splitlines()[-1]
