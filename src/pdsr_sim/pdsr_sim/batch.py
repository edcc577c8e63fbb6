"""Batch Monte Carlo: many parameter variants of one scenario in one vectorised run (no ROS).

``pdsr_offline --batch N [--seed S] [--mass-spread F] [--slope-offset-spread R]
[--slope-amplitude-spread F] [--workers W] --scenario ... --out DIR`` writes
``DIR/batch.json``: every run's perturbed parameters and metrics (:mod:`pdsr_control.metrics`)
and a summary (mean, p5, p50, p95 per metric). :func:`run_study` runs the variants in
memory-bounded chunks over ``W`` processes.

Distributions (independent, ``numpy.random.default_rng(seed)``), per run ``i``:

- ``robot.shell_mass`` and ``robot.pendulum_mass``: nominal times ``1 + U(-F, F)`` with
  ``F = --mass-spread`` (default 0.10, i.e. +-10 %); the plant's masses only: the controller
  keeps its nominal ``model.*`` (the point of the study: model uncertainty).
- ``profile.offset``: nominal ``+ U(-R, R)`` rad, ``R = --slope-offset-spread`` (default 0.02).
- ``profile.amplitude``: nominal times ``1 + U(-F, F)``, ``F = --slope-amplitude-spread``
  (default 0.10).

Each variant is validated as a single run would be (robot parameters, climb limit).

Same source as ``pdsr_offline``: the plant is :func:`pdsr_sim.kernels.rk4` (numpy form over
runs, or the numba form run by run in parallel when numba is installed), the controller is
:mod:`pdsr_control.vector` (the scalar controllers' update code on arrays), the slope is
``SineProfile.__call__``'s code on arrays. The protocol is the offline runner's: sample at
``t_n``, controller, actuator, integrate.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import types
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from pdsr_sim import kernels
from pdsr_sim.disturbances import sinusoid_parameters
from pdsr_sim.plant_model import injection_code, variant_code
from pdsr_sim.simulator import PlantConfig
from pdsr_sim.slope_profiles import (
    ConstantProfile,
    SineProfile,
    SlopeProfileConfig,
    make_slope_profile,
    validate_profile,
)

DEFAULT_MASS_SPREAD = 0.10
DEFAULT_SLOPE_OFFSET_SPREAD = 0.02
DEFAULT_SLOPE_AMPLITUDE_SPREAD = 0.10
PERTURBED = ("robot.shell_mass", "robot.pendulum_mass", "profile.offset", "profile.amplitude")
PERCENTILES = (5, 50, 95)
CHUNK_BYTES = 2 << 30
"""Memory of the per-sample series (4 float64 per run and sample) one :func:`run_study` chunk
may take: the more runs integrated together, the less numpy's per-call cost per run
(docs/performance.md), but an 80 s run at 1 kHz holds 2.6 MB."""
MAX_CHUNK_RUNS = 4096
"""Beyond this many runs per chunk the per-call cost no longer shrinks measurably."""
SERIES_PER_RUN = 4  # error, torque, torque_unsaturated, x

_NP_MATH = types.SimpleNamespace(sin=np.sin, cos=np.cos)


class _VectorSineProfile(SineProfile):
    __call__ = kernels._rebind(SineProfile.__call__, "SineProfile_call_vector", math=_NP_MATH)


def sample_variants(parameters: Mapping[str, Any], runs: int, seed: int,
                    mass_spread: float = DEFAULT_MASS_SPREAD,
                    slope_offset_spread: float = DEFAULT_SLOPE_OFFSET_SPREAD,
                    slope_amplitude_spread: float = DEFAULT_SLOPE_AMPLITUDE_SPREAD
                    ) -> list[dict[str, float]]:
    """The per-run overrides of ``PERTURBED`` (see the module docstring)."""
    if runs < 1:
        raise ValueError(f"--batch must be >= 1, got {runs}")
    for name, value in (("--mass-spread", mass_spread),
                        ("--slope-amplitude-spread", slope_amplitude_spread)):
        if not 0.0 <= value < 1.0:
            raise ValueError(f"{name} must be in [0, 1), got {value}")
    if not (math.isfinite(slope_offset_spread) and slope_offset_spread >= 0.0):
        raise ValueError(f"--slope-offset-spread must be >= 0, got {slope_offset_spread}")
    plant = PlantConfig.from_parameters(parameters)
    slope = SlopeProfileConfig.from_parameters(parameters)
    rng = np.random.default_rng(seed)
    draws = rng.uniform(-1.0, 1.0, size=(runs, 4))
    return [{"robot.shell_mass": plant.robot.shell_mass * (1.0 + mass_spread * row[0]),
             "robot.pendulum_mass": plant.robot.pendulum_mass * (1.0 + mass_spread * row[1]),
             "profile.offset": slope.offset + slope_offset_spread * row[2],
             "profile.amplitude": slope.amplitude * (1.0 + slope_amplitude_spread * row[3])}
            for row in draws.tolist()]


def run_batch(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
              backend: str | None = None) -> dict[str, np.ndarray]:
    """Run every variant (``parameters`` updated by it) over the horizon at once.

    ``backend``: ``numba`` (plant kernel per run, parallel) or ``numpy`` (arrays over runs);
    default numba when available (``PDSR_NUMBA=0``: numpy). Returns per-sample arrays of shape
    ``(samples, runs)``: ``t`` (1-D), ``error``, ``torque``, ``torque_unsaturated``, ``x``.
    """
    from pdsr_control.controller_base import Measurement
    from pdsr_control.parameters import ControllerConfig
    from pdsr_control.vector import make_vector_controller

    if backend is None:
        backend = "numba" if kernels.default_scalar_backend() == "numba" else "numpy"
    configs = []
    for variant in variants:
        merged = {**parameters, **variant}
        plant = PlantConfig.from_parameters(merged)
        slope_config = SlopeProfileConfig.from_parameters(merged)
        validate_profile(make_slope_profile(slope_config), plant.robot, plant.actuator,
                         plant.horizon)
        configs.append((plant, slope_config))
    plant0, slope0 = configs[0]
    for plant, slope in configs:
        if plant.robot.shell_radius != plant0.robot.shell_radius or plant.actuator != \
                plant0.actuator or plant.disturbance != plant0.disturbance or \
                plant.model_variant != plant0.model_variant or plant.horizon != plant0.horizon:
            raise ValueError("batch variants may differ only in masses and slope offset/amplitude")
        if slope.type != slope0.type:
            raise ValueError("batch variants must share the slope profile type")
    controller_config = ControllerConfig.from_parameters(parameters)
    if controller_config.control_rate_hz != plant0.control_rate_hz:
        raise ValueError(f"the controller's control_rate_hz ({controller_config.control_rate_hz}) "
                         f"differs from the plant's ({plant0.control_rate_hz})")
    runs = len(configs)

    def column(values: list[float]) -> np.ndarray:
        return np.array(values, dtype=float)

    if slope0.type == "sine":
        profile = _VectorSineProfile(column([s.offset for _, s in configs]),
                                     column([s.amplitude for _, s in configs]),
                                     slope0.angular_frequency, slope0.phase)
    elif slope0.type == "constant":
        profile = ConstantProfile(column([s.offset for _, s in configs]))
    else:
        raise ValueError(f"batch mode supports profile.type sine and constant, not "
                         f"{slope0.type!r}")
    robots = [p.robot for p, _ in configs]
    constants = kernels.model_constants(*(column([getattr(r, name) for r in robots]) for name in (
        "shell_mass", "pendulum_mass", "shell_radius", "pendulum_length", "shell_inertia",
        "initial_position", "gravity")))
    constants_2d = np.ascontiguousarray(np.stack([np.broadcast_to(k, (runs,))
                                                  for k in constants]))
    disturbance = sinusoid_parameters(plant0.disturbance)
    variant = variant_code(plant0.model_variant)
    injection = injection_code(plant0.disturbance.injection)
    controller = make_vector_controller(controller_config)
    forms = kernels.forms(backend)
    period, substeps, steps = plant0.period, plant0.substeps, plant0.horizon_steps
    limits, safe, bound = plant0.actuator, plant0.safe_torque, plant0.max_command_magnitude
    rho, x0 = constants_2d[0], constants_2d[2]
    ones = np.ones(runs)
    phi = plant0.initial_phi * ones
    theta = plant0.initial_theta * ones
    phi_dot = plant0.initial_phi_dot * ones
    theta_dot = plant0.initial_theta_dot * ones
    shape = (steps + 1, runs)
    out = {"error": np.empty(shape), "torque": np.empty(shape),
           "torque_unsaturated": np.empty(shape), "x": np.empty(shape)}
    rk4, rk4_runs = forms["rk4"], forms["rk4_runs"]
    for n in range(steps + 1):
        t = n * period
        slope = profile(t)
        result = controller.update(Measurement(t, theta, theta_dot, slope.alpha, slope.alpha_dot,
                                               slope.alpha_ddot, phi, phi_dot))
        out["error"][n] = theta - result.equilibrium
        out["torque"][n] = result.torque
        out["torque_unsaturated"][n] = result.torque_unsaturated
        out["x"][n] = x0 + rho * phi
        if n == steps:
            break
        command = np.where(np.abs(result.torque) <= bound, result.torque, safe)
        torque = np.minimum(np.maximum(command, limits.torque_min), limits.torque_max)
        alpha = slope.alpha * ones
        alpha_dot = slope.alpha_dot * ones
        alpha_ddot = slope.alpha_ddot * ones
        if backend == "numpy":
            ctx = (variant, injection, constants, t, torque, alpha, alpha_dot, alpha_ddot,
                   *disturbance)
            phi, theta, phi_dot, theta_dot = rk4(ctx, phi, theta, phi_dot, theta_dot, period,
                                                 substeps)
        else:
            rk4_runs(variant, injection, constants_2d, t, torque, alpha, alpha_dot, alpha_ddot,
                     *disturbance, phi, theta, phi_dot, theta_dot, period, substeps)
    out["t"] = np.arange(steps + 1) * period
    return out


def batch_metrics(series: Mapping[str, np.ndarray], torque_min: float, torque_max: float
                  ) -> list[dict[str, float | None]]:
    """:func:`pdsr_control.metrics.compute_metrics` of each run."""
    from pdsr_control.metrics import compute_metrics

    # One transposed copy per signal, so that each run's samples are contiguous.
    error, torque, unsaturated, x = (np.ascontiguousarray(series[key].T) for key in (
        "error", "torque", "torque_unsaturated", "x"))
    return [compute_metrics(series["t"], error[i], torque[i], unsaturated[i], x[i], None,
                            torque_min, torque_max) for i in range(error.shape[0])]


def _study_chunk(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
                 backend: str | None, threads: int | None) -> list[dict[str, float | None]]:
    """:func:`run_batch` + :func:`batch_metrics` of one chunk; ``threads``: numba's thread
    count in this process (``None``: numba's default)."""
    if threads is not None and kernels.numba_available():
        import numba

        numba.set_num_threads(threads)
    actuator = PlantConfig.from_parameters(parameters).actuator
    return batch_metrics(run_batch(parameters, variants, backend), actuator.torque_min,
                         actuator.torque_max)


def default_workers() -> int:
    """The CPUs this process may run on."""
    return len(os.sched_getaffinity(0))


def chunk_runs_for(samples: int) -> int:
    """Runs per chunk such that a chunk's series of ``samples`` samples fit ``CHUNK_BYTES``."""
    per_run = SERIES_PER_RUN * np.dtype(float).itemsize * samples
    return max(1, min(MAX_CHUNK_RUNS, CHUNK_BYTES // per_run))


def run_study(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
              backend: str | None = None, workers: int = 1,
              chunk_runs: int | None = None) -> list[dict[str, float | None]]:
    """Metrics of every variant, in order: :func:`run_batch` over chunks of at most
    ``chunk_runs`` variants (default :func:`chunk_runs_for` the horizon), spread over
    ``workers`` processes (each with one numba thread) when > 1."""
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    if chunk_runs is None:
        chunk_runs = chunk_runs_for(PlantConfig.from_parameters(parameters).horizon_steps + 1)
    if chunk_runs < 1:
        raise ValueError(f"chunk_runs must be >= 1, got {chunk_runs}")
    size = min(chunk_runs, math.ceil(len(variants) / workers))
    chunks = [variants[i:i + size] for i in range(0, len(variants), size)]
    if workers == 1 or len(chunks) == 1:
        return [m for chunk in chunks for m in _study_chunk(parameters, chunk, backend, None)]
    # spawn, not fork: numba's thread pool and the parent's state are not fork-safe.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(chunks)), mp_context=context) as pool:
        futures = [pool.submit(_study_chunk, dict(parameters), list(chunk), backend, 1)
                   for chunk in chunks]
        return [m for future in futures for m in future.result()]


def summarise(metrics: Sequence[Mapping[str, float | None]]) -> dict[str, dict[str, Any]]:
    """Per metric: count of runs with a value, mean, p5, p50, p95 (``None`` values left out)."""
    summary: dict[str, dict[str, Any]] = {}
    for key in metrics[0]:
        values = np.array([m[key] for m in metrics if m[key] is not None], dtype=float)
        entry: dict[str, Any] = {"runs_with_value": int(values.size)}
        if values.size:
            entry["mean"] = float(np.mean(values))
            for q in PERCENTILES:
                entry[f"p{q}"] = float(np.percentile(values, q))
        summary[key] = entry
    return summary
