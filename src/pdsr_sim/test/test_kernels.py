"""The single source of the plant's arithmetic: its python, numpy and numba forms agree."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from pdsr_sim.disturbances import DisturbanceConfig
from pdsr_sim.plant_model import DISTURBANCE_INJECTIONS, MODEL_VARIANTS, robot_constants
from pdsr_sim.robot_parameters import RobotParameters
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeProfileConfig, make_slope_profile

from pdsr_sim import kernels

RELATIVE = 1e-12
SEED = 7
STATES = 200
OTHER_ROBOT = RobotParameters(shell_mass=0.5, pendulum_mass=1.2, shell_radius=0.12,
                              pendulum_length=0.07, shell_inertia=0.004, initial_position=-0.4,
                              gravity=9.7)
ROBOTS = (RobotParameters(), OTHER_ROBOT)
FORMS_TO_CHECK = ["numpy"] + (["numba"] if kernels.numba_available() else [])


def _random_arguments(rng: random.Random) -> tuple[float, ...]:
    return (rng.uniform(-5, 5), rng.uniform(-math.pi, math.pi), rng.uniform(-3, 3),
            rng.uniform(-6, 6), rng.uniform(-0.7, 0.7), rng.uniform(-0.3, 0.3),
            rng.uniform(-0.5, 0.5), rng.uniform(-2, 2), rng.uniform(-2, 2))


def _close(a: float, b: float) -> bool:
    return abs(a - b) <= RELATIVE * max(abs(a), abs(b), 1e-300)


def _vector(form: str, name: str, code: int, constants: tuple, rows: list[tuple[float, ...]]):
    """Call ``form`` once: on arrays over all rows (numpy), or row by row (numba)."""
    function = kernels.forms(form)[name]
    if form == "numpy":
        columns = [np.array(column) for column in zip(*rows, strict=True)]
        return list(zip(*(np.asarray(x) for x in function(code, constants, *columns)),
                        strict=True))
    return [function(code, constants, *row) for row in rows]


@pytest.mark.parametrize("form", FORMS_TO_CHECK)
@pytest.mark.parametrize("robot", ROBOTS, ids=["reference", "other"])
@pytest.mark.parametrize("variant", MODEL_VARIANTS)
def test_accelerations_agree_across_forms(form, robot, variant):
    rng = random.Random(SEED)
    rows = [_random_arguments(rng) for _ in range(STATES)]
    code = kernels.VARIANT_CODES[variant]
    constants = robot_constants(robot)
    scalar = [kernels.accelerations(code, constants, *row) for row in rows]
    other = _vector(form, "accelerations", code, constants, rows)
    for row, expected, got in zip(rows, scalar, other, strict=True):
        assert _close(expected[0], got[0]) and _close(expected[1], got[1]), (row, expected, got)


@pytest.mark.parametrize("form", FORMS_TO_CHECK)
@pytest.mark.parametrize("injection", DISTURBANCE_INJECTIONS)
def test_disturbance_force_agrees_across_forms(form, injection):
    rng = random.Random(SEED + 1)
    rows = [(rng.uniform(-math.pi, math.pi), rng.uniform(-6, 6)) for _ in range(STATES)]
    code = kernels.INJECTION_CODES[injection]
    constants = robot_constants(OTHER_ROBOT)
    scalar = [kernels.disturbance_force(code, constants, *row) for row in rows]
    other = _vector(form, "disturbance_force", code, constants, rows)
    for row, expected, got in zip(rows, scalar, other, strict=True):
        assert _close(expected[0], got[0]) and _close(expected[1], got[1]), (row, expected, got)


def test_numpy_form_takes_per_run_constants():
    """Constants as arrays over runs (batch mode): run i equals the scalar run of robot i."""
    masses = np.array([1.2, 1.7, 2.1])
    constants = kernels.model_constants(0.3, masses, 0.1, 0.08, 0.002, 1.0, 9.81)
    state = (0.2, 0.3, -0.1, 0.4, 0.35, 0.01, -0.002, 0.5, 0.5)
    vector = kernels.forms("numpy")["accelerations"](0, constants, *state)
    for i, mass in enumerate(masses):
        single = kernels.accelerations(
            0, robot_constants(RobotParameters(pendulum_mass=float(mass))), *state)
        assert _close(single[0], vector[0][i]) and _close(single[1], vector[1][i])
    assert not _close(float(vector[1][0]), float(vector[1][2]))  # the masses matter


@pytest.mark.parametrize("form", FORMS_TO_CHECK)
@pytest.mark.parametrize("disturbance", ["paper", "none", "constant"])
def test_rk4_period_agrees_across_forms(form, disturbance):
    config = PlantConfig(disturbance=DisturbanceConfig(type=disturbance, offset=1.5),
                         initial_theta=0.2, initial_phi_dot=0.5)
    reference = PlantSimulator(config, backend="python")
    profile = make_slope_profile(SlopeProfileConfig())
    ctx_args = (reference._variant, reference._injection, reference._constants)
    state = reference.state
    rk4 = kernels.forms(form)["rk4"]
    for n in range(50):
        slope = profile(n * config.period)
        torque = 0.3 * math.sin(0.1 * n)
        reference.step(torque, slope)
        ctx = (*ctx_args, n * config.period, torque, slope.alpha, slope.alpha_dot,
               slope.alpha_ddot, *reference._disturbance_parameters)
        state = tuple(float(x) for x in rk4(ctx, *state, config.period, config.substeps))
        assert all(_close(a, b) for a, b in zip(state, reference.state, strict=True)), n


def test_numba_switch(monkeypatch):
    monkeypatch.setenv(kernels.NUMBA_ENV, "0")
    assert kernels.default_scalar_backend() == "python"
    assert PlantSimulator(PlantConfig()).backend == "python"
    monkeypatch.setenv(kernels.NUMBA_ENV, "maybe")
    with pytest.raises(ValueError, match="PDSR_NUMBA"):
        kernels.default_scalar_backend()
    monkeypatch.setenv(kernels.NUMBA_ENV, "1")
    if kernels.numba_available():
        assert kernels.default_scalar_backend() == "numba"
    else:
        with pytest.raises(ImportError, match="numba"):
            kernels.default_scalar_backend()


def test_numba_form_exists_wherever_numba_imports(monkeypatch):
    """numba is a dependency: where it imports, its form must build and be the default."""
    pytest.importorskip("numba")
    monkeypatch.delenv(kernels.NUMBA_ENV, raising=False)
    assert kernels.numba_available()
    assert set(kernels.forms("numba")) == set(kernels.forms("python"))
    assert kernels.default_scalar_backend() == "numba"


def test_rk4_runs_steps_each_run_as_rk4_alone():
    """The batch step (python form: prange = range) on two robots with their own torque and
    slope sample equals rk4 run by run, in place on the state arrays."""
    masses = [1.2, 2.1]
    constants = np.array([robot_constants(RobotParameters(pendulum_mass=m)) for m in masses]).T
    torque, alpha = np.array([0.3, -0.2]), np.array([0.35, 0.1])
    alpha_dot, alpha_ddot = np.array([0.01, -0.02]), np.array([0.5, -1.0])
    start = [(0.0, 0.2, 0.1, -0.3), (0.5, -0.1, 0.0, 0.2)]
    phi, theta, phi_dot, theta_dot = np.array(start, dtype=float).T.copy()
    disturbance = (True, 0.5, 1.0, 2.0, 0.3)  # disturbed, offset, amplitude, frequency, phase
    kernels.forms("python")["rk4_runs"](0, 0, constants, 0.01, torque, alpha, alpha_dot,
                                        alpha_ddot, *disturbance, phi, theta, phi_dot,
                                        theta_dot, 1e-3, 2)
    for i, mass in enumerate(masses):
        ctx = (0, 0, robot_constants(RobotParameters(pendulum_mass=mass)), 0.01, torque[i],
               alpha[i], alpha_dot[i], alpha_ddot[i], *disturbance)
        alone = kernels.rk4(ctx, *start[i], 1e-3, 2)
        assert (phi[i], theta[i], phi_dot[i], theta_dot[i]) == alone, i
    assert theta[0] != start[0][1]  # the step moved the state


def test_no_numba_form_where_numba_cannot_be_imported(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "numba", None)  # import numba -> ImportError
    monkeypatch.setattr(kernels, "_FORMS", {})
    monkeypatch.delenv(kernels.NUMBA_ENV, raising=False)
    assert kernels.numba_available() is False
    assert kernels.default_scalar_backend() == "python"
