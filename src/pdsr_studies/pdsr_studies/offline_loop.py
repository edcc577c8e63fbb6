"""The offline runner's loop compiled: a whole ``pdsr_offline`` run in one numba call.

:func:`run_series` does what :func:`pdsr_studies.offline.run`'s step loop does with
``PlantSimulator`` and the class-based controller, for the configurations of
:func:`unsupported` (None): the batch's fused loop (:func:`pdsr_studies.batch_loop.run_block`:
the law's ``*_sample`` function of :mod:`pdsr_control.compiled`, the actuator, the plant's
:func:`pdsr_sim.kernels.rk4`) over one run and every sample, recording the state per sample
(``trace``). The slope per sample is :func:`pdsr_sim.slope_profiles.sine_terms` compiled (a
sine profile), the constant itself, or the profile object called per sample (every other
type); the implicit laws' sample periods come from the controller's own
:class:`pdsr_control.sample_period.SamplePeriod`. The same functions on the same numbers, so
the series are the step loop's bit for bit (test_offline_loop checks every scenario).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import Any

import numpy as np
from pdsr_common.rebinding import rebind
from pdsr_sim.slope_profiles import ConstantProfile, SineProfile, SlopeProfile, sine_terms

NOT_COMPILED_SCALAR = "numba is not available (or PDSR_NUMBA=0)"
NOT_COMPILED_BAG = "--bag (the bag's ControllerState holds every field of the controller's output)"
NOT_COMPILED_SENSORS = "the sensor model (sensor.*)"
NOT_COMPILED_LINK = "the link model (link.*)"
NOT_COMPILED_LAW = ("a law the compiled form does not run (position hold, delay compensation, "
                    "a plug-in controller)")


def unsupported(plant: Any, controller: Any, bag: bool) -> str | None:
    """Why :func:`run_series` cannot run a run of ``plant`` (a ``PlantConfig``) and
    ``controller`` (a ``ControllerConfig``), with a bag when ``bag``; None when it can."""
    from pdsr_sim import kernels

    if bag:
        return NOT_COMPILED_BAG
    if plant.sensor.enabled:
        return NOT_COMPILED_SENSORS
    if plant.link.enabled:
        return NOT_COMPILED_LINK
    from pdsr_control import compiled

    if not compiled.supports(controller) or controller.delay_compensation.enabled:
        return NOT_COMPILED_LAW
    if kernels.default_scalar_backend() != "numba":
        return NOT_COMPILED_SCALAR
    return None


def sine_samples(offset, amplitude, angular_frequency, phase, t, alpha, alpha_dot, alpha_ddot):
    """:func:`sine_terms` at each ``t[j]`` [s], into ``alpha[j]``, ``alpha_dot[j]``,
    ``alpha_ddot[j]``."""
    for j in range(t.shape[0]):
        alpha[j], alpha_dot[j], alpha_ddot[j] = sine_terms(offset, amplitude,
                                                           angular_frequency, phase, t[j])


_COMPILED: dict[str, Callable] = {}


def compiled_sine_samples() -> Callable:
    """``numba.njit`` of :func:`sine_samples` (its name carries the digest of its sources,
    as :func:`pdsr_studies.batch_loop.compiled_block`'s)."""
    if "sine" not in _COMPILED:
        import numba

        from pdsr_control import compiled
        from pdsr_sim import slope_profiles

        tag = compiled.source_digest(slope_profiles, sys.modules[__name__])
        jit = numba.njit(cache=True)
        _COMPILED["sine"] = jit(rebind(
            sine_samples, f"compiled_sine_samples_{tag}",
            sine_terms=jit(rebind(sine_terms, f"compiled_sine_terms_{tag}"))))
    return _COMPILED["sine"]


def slope_columns(profile: SlopeProfile, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """``(alpha, alpha_dot, alpha_ddot)`` of ``profile`` at the times ``t`` [s], each of shape
    ``(samples, 1)``: the values ``profile(t[j])`` gives."""
    columns = tuple(np.empty((t.shape[0], 1)) for _ in range(3))
    if type(profile) is SineProfile:
        compiled_sine_samples()(float(profile.offset), float(profile.amplitude),
                                float(profile.angular_frequency), float(profile.phase), t,
                                *(c[:, 0] for c in columns))
    elif type(profile) is ConstantProfile:
        columns[0][:] = profile.offset
        columns[1][:] = 0.0
        columns[2][:] = 0.0
    else:
        for j, t_j in enumerate(t.tolist()):
            slope = profile(t_j)
            columns[0][j, 0], columns[1][j, 0], columns[2][j, 0] = (
                slope.alpha, slope.alpha_dot, slope.alpha_ddot)
    return columns


def run_series(plant: Any, controller: Any, profile: SlopeProfile) -> dict[str, list[float]]:
    """The series of :func:`pdsr_studies.offline.run` for a configuration that
    :func:`unsupported` accepts; ``ValueError`` (the class-based controller's message) where
    the law refuses the slope (the climb limit of its model)."""
    from pdsr_control.controller_model import equilibrium_reference
    from pdsr_control.sample_period import PeriodRule, SamplePeriod
    from pdsr_sim.disturbances import sinusoid_parameters
    from pdsr_sim.plant_model import injection_code, robot_constants, variant_code

    from pdsr_control import compiled
    from pdsr_studies import batch_loop

    steps = plant.horizon_steps
    samples = steps + 1
    t = np.arange(samples) * plant.period
    alpha, alpha_dot, alpha_ddot = slope_columns(profile, t)
    law_period = np.full(samples, controller.control_period)
    consecutive = np.ones(samples, dtype=np.bool_)
    if controller.discretization.implicit:
        sample_period = SamplePeriod(PeriodRule(controller.control_period))
        for j, t_j in enumerate(t.tolist()):
            law_period[j] = sample_period.update(t_j)
            consecutive[j] = sample_period.consecutive
    state = np.zeros((batch_loop.PLANT_STATE_ROWS, 1))
    state[:4, 0] = (plant.initial_phi, plant.initial_theta, plant.initial_phi_dot,
                    plant.initial_theta_dot)
    buffer = np.empty((batch_loop.BUFFER_ROWS, samples, 1))
    trace = np.empty((batch_loop.TRACE_ROWS, samples, 1))
    constants = np.array(robot_constants(plant.robot), dtype=float)[:, np.newaxis]
    kernel = batch_loop.compiled_block(compiled.law_key(controller))
    refused = kernel(0, samples, steps, plant.period, plant.substeps,
                     variant_code(plant.model_variant), injection_code(plant.disturbance.injection),
                     constants, *sinusoid_parameters(plant.disturbance), alpha, alpha_dot,
                     alpha_ddot, law_period, consecutive, state,
                     np.zeros((compiled.LAW_STATE_ROWS, 1)), *compiled.law_arguments(controller),
                     plant.commands.max_command_magnitude, plant.commands.safe_torque,
                     plant.actuator.torque_min, plant.actuator.torque_max, buffer, trace)
    if refused >= 0:
        equilibrium_reference(controller.model, float(alpha[refused, 0]),
                              float(alpha_dot[refused, 0]), float(alpha_ddot[refused, 0]))
        raise compiled.climb_limit_error(controller, 0, float(alpha[refused, 0]))
    phi, theta, phi_dot, theta_dot, applied, equilibrium = (row[:, 0] for row in trace)
    error, torque, torque_unsaturated, x = (row[:, 0] for row in buffer)
    rejected = int(np.count_nonzero(~(np.abs(torque[:steps])
                                      <= plant.commands.max_command_magnitude)))
    series = {key: values.tolist() for key, values in (
        ("t", t), ("theta", theta), ("theta_dot", theta_dot), ("alpha", alpha[:, 0]),
        ("phi", phi), ("phi_dot", phi_dot), ("x", x), ("applied_torque", applied),
        ("error", error), ("equilibrium", equilibrium), ("torque", torque),
        ("torque_unsaturated", torque_unsaturated))}
    for key in ("theta", "theta_dot", "phi", "phi_dot"):  # no sensor model: what was measured
        series[f"{key}_measured"] = list(series[key])
    return {**series, "rejected_commands": [rejected], "watchdog_trips": [0]}
