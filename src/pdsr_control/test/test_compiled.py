"""The compiled batch law follows the scalar controller sample by sample over a run.

Tolerance: 1e-12 relative (of max(|value|, 1)). The compiled functions are the controller's
own (same code objects, numba instead of CPython), numba calls the same libm for sin, cos,
asin, sqrt and ``**`` and does not reassociate without fastmath, so the expected difference is
0; the bound leaves room for an LLVM that contracts a*b+c into one fused multiply-add (one
rounding less per contraction), which would still be far below 1e-12 over these runs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pdsr_control.controller_base import Discretization, Measurement
from pdsr_control.controllers import make_controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.position_hold import PositionHoldConfig
from pdsr_control_test_plant import (
    ReferencePlant,
    ReferenceRobot,
    paper_disturbance,
    paper_variable_slope,
)

from pdsr_control import compiled

RELATIVE = 1e-12
DURATION = 1.5  # [s] through the reaching phase into the chattering regime
COPIES = 3
CONFIGS = {
    "tsmc": ControllerConfig(),
    "tsmc_boundary_layer": ControllerConfig(boundary_width=0.05),
    "smc": ControllerConfig(controller="smc"),
    "smc_boundary_layer": ControllerConfig(controller="smc", boundary_width=0.5),
    "tsmc_implicit": ControllerConfig(discretization=Discretization("implicit")),
    "tsmc_implicit_no_prediction": ControllerConfig(
        discretization=Discretization("implicit", disturbance_prediction=False)),
    "tsmc_implicit_250hz": ControllerConfig(control_rate_hz=250.0,
                                            discretization=Discretization("implicit")),
    "smc_implicit": ControllerConfig(controller="smc", discretization=Discretization("implicit")),
    "tsmc_implicit_filters": ControllerConfig(discretization=Discretization(
        "implicit", disturbance_filter_hz=20.0, velocity_filter_hz=5.0)),
    "tsmc_implicit_disturbance_filter": ControllerConfig(discretization=Discretization(
        "implicit", disturbance_filter_hz=50.0)),
    "smc_implicit_velocity_filter": ControllerConfig(
        controller="smc", discretization=Discretization("implicit", velocity_filter_hz=20.0)),
    "tsmc_implicit_sampled_surface_50hz": ControllerConfig(
        control_rate_hz=50.0, discretization=Discretization("implicit", sampled_surface=True)),
}
APPLIED_MISSING_FROM = 0.5  # [s]: from the sample at 0.5 s on no applied torque is reported


def samples_reported(config) -> int:
    """Samples before the one at APPLIED_MISSING_FROM."""
    return round(APPLIED_MISSING_FROM / config.control_period)
FORMS = ["python"] + (["numba"] if compiled.available() else [])


def scalar_run(config):
    """The class-based controller in closed loop with the independent test plant; returns the
    measurements it saw and its outputs (and its observer state after each sample)."""
    controller = make_controller(config)
    plant = ReferencePlant(ReferenceRobot(), paper_variable_slope, paper_disturbance,
                           substeps=1)
    measurements, outputs = [], []
    applied = math.nan
    for n in range(round(DURATION / config.control_period)):
        t = n * config.control_period
        phi, theta, phi_dot, theta_dot = plant.state
        alpha, alpha_dot, alpha_ddot = paper_variable_slope(t)
        m = Measurement(t, theta, theta_dot, alpha, alpha_dot, alpha_ddot, phi, phi_dot,
                        applied if n < samples_reported(config) else math.nan)
        out = controller.update(m)
        measurements.append(m)
        outputs.append((out.torque, out.torque_unsaturated, out.equilibrium,
                        getattr(controller, "observer_state", None), out.sample_period,
                        out.disturbance_prediction_valid))
        plant.step(out.torque)
        applied = out.torque
    return measurements, outputs


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= RELATIVE * max(abs(b), 1.0)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_law_equals_the_scalar_controller_over_a_run(name, form):
    config = CONFIGS[name]
    measurements, outputs = scalar_run(config)
    law = compiled.CompiledController(config, COPIES, python=form == "python")
    saturated = predicted = 0
    for m, (torque, unsaturated, equilibrium, z_next, period, valid) in zip(
            measurements, outputs, strict=True):
        # the same measurement in every run: each copy must give the scalar result
        got = law.update(Measurement(m.t, *(np.full(COPIES, v) for v in (
            m.theta, m.theta_dot, m.alpha, m.alpha_dot, m.alpha_ddot, m.phi, m.phi_dot,
            m.applied_torque))))
        assert period == config.control_period  # regular stamps: the nominal period
        predicted += valid
        for values, expected in ((got.torque, torque), (got.torque_unsaturated, unsaturated),
                                 (got.equilibrium, equilibrium)):
            assert all(_close(float(v), expected) for v in values), (m.t, values, expected)
        if z_next is not None:
            z = law.observer_state
            assert all(_close(float(v), z_next) for v in z), (m.t, z, z_next)
        saturated += unsaturated != torque
    # the run covers both the saturated and the unsaturated law (TSMC) or at least moves
    assert len({o[0] for o in outputs}) > min(100, len(outputs) // 2)
    if name in ("tsmc", "tsmc_implicit"):
        assert 0 < saturated < len(outputs)
    # the delayed disturbance estimate: used while the applied torque is reported (not on
    # the first sample), never after (with the disturbance filter: its held value after);
    # never without prediction
    discretization = config.discretization
    if discretization.implicit and discretization.disturbance_filter_hz > 0.0:
        assert predicted == len(outputs) - 1
    elif name.startswith("tsmc_implicit") and discretization.disturbance_prediction:
        assert predicted == samples_reported(config) - 1
    else:
        assert predicted == 0


def test_compiled_law_refuses_what_it_does_not_run():
    config = dataclasses.replace(ControllerConfig(),
                                 position_hold=PositionHoldConfig(enabled=True))
    assert not compiled.supports(config) and compiled.supports(ControllerConfig())
    assert all(compiled.supports(c) for c in CONFIGS.values())
    with pytest.raises(ValueError, match="position_hold"):
        compiled.CompiledController(config, 2, python=True)


@pytest.mark.parametrize("form", FORMS)
def test_compiled_law_refuses_a_slope_beyond_the_climb_limit(form):
    law = compiled.CompiledController(ControllerConfig(), 2, python=form == "python")
    limit = ControllerConfig().model.climb_limit
    alpha = np.array([0.1, limit + 0.01])
    with pytest.raises(ValueError, match="climb limit"):
        law.update(Measurement(0.0, np.zeros(2), np.zeros(2), alpha))
    assert math.isfinite(law.update(Measurement(0.0, np.zeros(2), np.zeros(2),
                                                np.array([0.1, 0.2]))).torque[1])


def test_source_digest_follows_every_source_of_the_compiled_law(tmp_path, monkeypatch):
    """numba's cache checks only the compiled function's own file: the digest in the names
    must change when any source changes (else an edited law would run its old machine code)."""
    module = tmp_path / "law_source_probe.py"
    module.write_text("def law(x):\n    return x + 1.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import law_source_probe

    before = compiled.source_digest(*compiled.LAW_SOURCES, law_source_probe)
    assert before == compiled.source_digest(*compiled.LAW_SOURCES, law_source_probe)
    module.write_text("def law(x):\n    return x + 10.0\n")
    assert compiled.source_digest(*compiled.LAW_SOURCES, law_source_probe) != before
    if compiled.available():
        import sys

        tag = compiled.source_digest(*compiled.LAW_SOURCES, sys.modules["pdsr_control.compiled"])
        for forms in compiled.kernels().values():
            for function in forms:
                assert function.py_func.__qualname__.endswith(f"_{tag}")
