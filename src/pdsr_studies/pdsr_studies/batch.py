"""Batch studies: many parameter variants of one scenario, vectorised over runs (no ROS).

``pdsr_offline --batch N [--seed S] [--mass-spread F] [--slope-offset-spread R]
[--slope-amplitude-spread F] [--sweep NAME=START:STOP:COUNT ...] [--workers W]
[--scheduler local|tcp://HOST:PORT] [--keep-series I,J] --scenario ... --out DIR`` writes
``DIR/batch.json`` and ``DIR/batch.csv``: every run's parameters and metrics
(:mod:`pdsr_studies.metrics`) and a summary (mean, p5, p50, p95 per metric).
:func:`run_study` runs the variants in chunks over ``W`` local processes or on a Dask cluster.

Monte Carlo distributions (independent, ``numpy.random.default_rng(seed)``), per run ``i``:

- ``robot.shell_mass`` and ``robot.pendulum_mass``: nominal times ``1 + U(-F, F)`` with
  ``F = --mass-spread`` (default 0.10, i.e. +-10 %); the plant's masses only: the controller
  keeps its nominal ``model.*`` (the point of the study: model uncertainty).
- ``profile.offset``: nominal ``+ U(-R, R)`` rad, ``R = --slope-offset-spread`` (default 0.02).
- ``profile.amplitude``: nominal times ``1 + U(-F, F)``, ``F = --slope-amplitude-spread``
  (default 0.10).

Sweeps (:func:`sweep_variants`): ``--sweep NAME=START:STOP:COUNT`` takes ``COUNT`` evenly
spaced values of the float parameter ``NAME`` (``numpy.linspace``); several ``--sweep`` give
their grid product. Each grid point runs the nominal parameters, or with ``--batch N`` the
same ``N`` Monte Carlo draws about that point (common random numbers).

Each variant is validated as a single run would be (robot parameters, climb limit).

The sensor model (``sensor.*``, :mod:`pdsr_sim.sensors`) is each run's own: a variant may set
``sensor.*`` keys (e.g. its own ``sensor.seed``); run ``i`` then gets the readings that
``pdsr_offline`` with those parameters gets (:class:`pdsr_sim.sensors.SensorBank`). The
metrics are taken on the true state.

The link model (``link.*``, :mod:`pdsr_sim.link`) is not in the batch loops: a study with any
``link.*`` delay, jitter or loss set is refused with one line naming the parameter.

Same source as ``pdsr_offline``: the plant is :func:`pdsr_sim.kernels.rk4` (numpy form over
runs, or the numba form run by run in parallel when numba is installed), the controller is
:mod:`pdsr_control.compiled` with numba (the scalar law functions compiled, one call per step
for all runs; not with position hold) or else :mod:`pdsr_control.vector` (the scalar
controllers' update code on arrays); a plug-in controller (``controller: NAME``,
docs/controllers.md) runs its own vector form, or one scalar controller per run when it has
none (:class:`pdsr_control.plugins.ScalarPerRun`: the same numbers as ``pdsr_offline``, slower).
The slope is
``SineProfile.__call__``'s code on arrays. The protocol is the offline runner's: sample at
``t_n``, controller, actuator, integrate. The metrics are accumulated while stepping
(:class:`pdsr_studies.metrics.MetricsAccumulator`): a run in flight holds a few numbers, not
its series; the series of selected runs can be kept for plotting.

Runs of one :func:`run_batch` share everything but the robot (``robot.*``) and the slope's
offset and amplitude (those are arrays over runs); :func:`run_study` groups the variants so
(a sweep over a controller gain or the control rate gives one group per value).
"""

from __future__ import annotations

import difflib
import itertools
import math
import multiprocessing
import os
import signal
import sys
import time
import types
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from pdsr_common.rebinding import rebind
from pdsr_sim.disturbances import sinusoid_parameters
from pdsr_sim.plant_model import injection_code, variant_code
from pdsr_sim.sensors import SensorBank
from pdsr_sim.simulator import PlantConfig
from pdsr_sim.slope_profiles import (
    ConstantProfile,
    SineProfile,
    SlopeProfileConfig,
    make_slope_profile,
    sine_terms,
    validate_profile,
)

from pdsr_sim import kernels

DEFAULT_MASS_SPREAD = 0.10
DEFAULT_SLOPE_OFFSET_SPREAD = 0.02
DEFAULT_SLOPE_AMPLITUDE_SPREAD = 0.10
PERTURBED = ("robot.shell_mass", "robot.pendulum_mass", "profile.offset", "profile.amplitude")
PERCENTILES = (5, 50, 95)
MAX_CHUNK_RUNS = 4096
"""Beyond this many runs per chunk numpy's per-call cost per run no longer shrinks measurably."""
MIN_CHUNK_RUNS = 64
"""Default chunks hold at least this many runs (fewer, and the per-call cost dominates)."""
CHUNKS_PER_WORKER = 4
"""Default chunks per worker: finished chunks report progress and survive a Ctrl-C."""
METRICS_BLOCK = 64
"""Samples buffered per run before the metrics accumulator's numpy pass (32 B each: 2 kB a run)."""
SERIES_KEYS = ("error", "torque", "torque_unsaturated", "x")
"""The per-sample series a kept run stores (and ``t``)."""
VECTOR_PREFIXES = ("robot.", "sensor.")
VECTOR_PARAMETERS = ("profile.offset", "profile.amplitude")
"""Parameters that may differ between the runs of one :func:`run_batch` (arrays over runs)."""

_NP_MATH = types.SimpleNamespace(sin=np.sin, cos=np.cos)


class _VectorSineProfile(SineProfile):
    __call__ = rebind(SineProfile.__call__, "SineProfile_call_vector",
                      sine_terms=rebind(sine_terms, "sine_terms_vector", math=_NP_MATH))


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


NOT_SWEEPABLE_PREFIXES = ("bag.",)
NOT_SWEEPABLE = ("plant.command_timeout", "profile.step_time", "profile.ramp_rate",
                 "profile.ramp_start", "profile.ramp_end")
"""Float parameters a batch run does not read (recorder, realtime watchdog, profile types the
batch does not run): sweeping them would change nothing, so it is refused."""


@dataclass(frozen=True)
class Sweep:
    """``--sweep NAME=START:STOP:COUNT``: ``COUNT`` values ``numpy.linspace(START, STOP)``."""

    name: str
    start: float
    stop: float
    count: int

    @property
    def values(self) -> list[float]:
        return np.linspace(self.start, self.stop, self.count).tolist()


def sweepable_parameters(parameters: Mapping[str, Any]) -> list[str]:
    """The float parameters of ``parameters`` a batch run reads (names, sorted)."""
    return sorted(name for name, value in parameters.items()
                  if isinstance(value, float) and name not in NOT_SWEEPABLE
                  and not name.startswith(NOT_SWEEPABLE_PREFIXES))


def parse_sweep(text: str, parameters: Mapping[str, Any]) -> Sweep:
    """Parse and validate ``NAME=START:STOP:COUNT`` against the float parameters of
    ``parameters``; ``ValueError`` naming the closest known parameter for an unknown one."""
    name, equals, spec = text.partition("=")
    name = name.strip()
    parts = spec.split(":")
    if not equals or not name or len(parts) != 3:
        raise ValueError(f"--sweep {text!r}: expected NAME=START:STOP:COUNT")
    known = sweepable_parameters(parameters)
    if name not in known:
        if name in parameters:
            raise ValueError(f"--sweep: parameter '{name}' = {parameters[name]!r} is not a "
                             "float parameter a batch run reads")
        close = difflib.get_close_matches(name, known, n=1, cutoff=0.0)
        hint = f" (closest: {close[0]})" if close else ""
        raise ValueError(f"--sweep: unknown parameter '{name}'{hint}")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise ValueError(f"--sweep {text!r}: START and STOP must be numbers, COUNT an "
                         "integer") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise ValueError(f"--sweep {text!r}: START and STOP must be finite")
    if count < 1:
        raise ValueError(f"--sweep {text!r}: COUNT must be >= 1")
    if count == 1 and start != stop:
        raise ValueError(f"--sweep {text!r}: one value needs START == STOP")
    return Sweep(name, start, stop, count)


def sweep_points(sweeps: Sequence[Sweep]) -> list[dict[str, float]]:
    """The grid product of ``sweeps`` (the first varies slowest), one dict per point."""
    names = [s.name for s in sweeps]
    if len(set(names)) != len(names):
        raise ValueError(f"--sweep: a parameter is swept twice ({', '.join(names)})")
    return [dict(zip(names, point, strict=True))
            for point in itertools.product(*(s.values for s in sweeps))]


def sweep_variants(parameters: Mapping[str, Any], points: Sequence[Mapping[str, float]],
                   runs_per_point: int | None, seed: int, **spreads: float
                   ) -> list[dict[str, float]]:
    """The variants of a sweep, point after point (:func:`sweep_points`): the point itself
    (``runs_per_point`` None) or ``runs_per_point`` Monte Carlo draws of
    :func:`sample_variants` about it (the same seed at every point: common random numbers).
    ``spreads``: the keyword arguments of :func:`sample_variants`."""
    variants = []
    for point in points:
        if runs_per_point is None:
            variants.append(dict(point))
            continue
        merged = {**parameters, **point}
        for draw in sample_variants(merged, runs_per_point, seed, **spreads):
            variants.append({**point, **draw})
    return variants


def is_vector_parameter(name: str) -> bool:
    """True if runs of one :func:`run_batch` may differ in parameter ``name``."""
    return name in VECTOR_PARAMETERS or name.startswith(VECTOR_PREFIXES)


def group_key(variant: Mapping[str, float]) -> tuple:
    """The overrides of ``variant`` that :func:`run_batch` cannot vary within a chunk."""
    return tuple(sorted((k, v) for k, v in variant.items() if not is_vector_parameter(k)))


@dataclass
class BatchResult:
    """What :func:`run_batch` returns: per-run metrics (in order) and the kept series.

    ``series[i]`` (for ``i`` in ``keep``) holds ``t`` and ``SERIES_KEYS`` as 1-D arrays.
    """

    metrics: list[dict[str, float | None]]
    series: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)


LAWS = ("compiled", "numpy")
LOOPS = ("fused", "steps")
"""``fused``: the compiled step loop of :mod:`pdsr_studies.batch_loop` (one call per block of
samples); ``steps``: one law call and one plant call per sample from Python."""


def run_batch(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
              backend: str | None = None, keep: Sequence[int] = (),
              block: int = METRICS_BLOCK, law: str | None = None,
              loop: str | None = None) -> BatchResult:
    """Run every variant (``parameters`` updated by it) over the horizon at once.

    ``backend``: ``numba`` (plant kernel per run, parallel) or ``numpy`` (arrays over runs);
    default numba when available (``PDSR_NUMBA=0``: numpy). ``law``: ``compiled``
    (:mod:`pdsr_control.compiled`, numba) or ``numpy`` (:mod:`pdsr_control.vector`); default
    compiled with the numba backend when the configuration allows (no position hold), else
    numpy. ``loop``: ``fused`` (:mod:`pdsr_studies.batch_loop`: law, actuator and plant of
    ``block`` samples in one compiled call; needs the numba backend, the compiled law and no
    sensor model) or ``steps``; default fused where it can run. Both give the same bits. The
    metrics are accumulated while stepping (``block`` samples per numpy pass); ``keep``:
    indices of the variants whose per-sample series are stored too.
    Variants may differ only in ``robot.*``, ``sensor.*`` and
    ``profile.offset``/``profile.amplitude`` (:func:`run_study` groups them so); else
    ``ValueError``.
    """
    from pdsr_control.parameters import ControllerConfig
    from pdsr_control.plugins import make_vector_controller

    from pdsr_studies.metrics import MetricsAccumulator

    if not variants:
        raise ValueError("a batch needs at least one variant")
    if backend is None:
        backend = "numba" if kernels.default_scalar_backend() == "numba" else "numpy"
    shared = group_key(variants[0])
    configs = []
    for variant in variants:
        if group_key(variant) != shared:
            raise ValueError("batch variants may differ only in robot.*, sensor.* and the slope "
                             "offset/amplitude (run_study groups the others)")
        merged = {**parameters, **variant}
        plant = PlantConfig.from_parameters(merged)
        plant.link.refuse("batch studies")
        slope_config = SlopeProfileConfig.from_parameters(merged)
        validate_profile(make_slope_profile(slope_config), plant.robot, plant.actuator,
                         plant.horizon)
        configs.append((plant, slope_config))
    plant0, slope0 = configs[0]
    for plant, slope in configs:  # what the arrays below cannot vary (a check of the above)
        if replace(plant, robot=plant0.robot, sensor=plant0.sensor) != plant0 or replace(
                slope, offset=slope0.offset, amplitude=slope0.amplitude) != slope0:
            raise ValueError("batch variants may differ only in robot.*, sensor.* and the slope "
                             "offset/amplitude")
    controller_config = ControllerConfig.from_parameters({**parameters, **variants[0]})
    if controller_config.control_rate_hz != plant0.control_rate_hz:
        raise ValueError(f"the controller's control_rate_hz ({controller_config.control_rate_hz}) "
                         f"differs from the plant's ({plant0.control_rate_hz})")
    runs = len(configs)
    keep = sorted(set(keep))
    if keep and not (0 <= keep[0] and keep[-1] < runs):
        raise ValueError(f"keep indices must be in [0, {runs}), got {keep}")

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
    if law is None:
        from pdsr_control import compiled

        law = "compiled" if backend == "numba" and compiled.supports(controller_config) \
            else "numpy"
    if law == "compiled":
        from pdsr_control.compiled import CompiledController

        controller = CompiledController(controller_config, runs)
    elif law == "numpy":
        controller = make_vector_controller(controller_config, runs)
    else:
        raise ValueError(f"unknown batch law {law!r} (one of {', '.join(LAWS)})")
    forms = kernels.forms(backend)
    period, steps, limits = plant0.period, plant0.horizon_steps, plant0.actuator
    kept = np.empty((len(SERIES_KEYS), steps + 1, len(keep))) if keep else None
    sensors = (SensorBank([p.sensor for p, _ in configs], samples=steps + 1)
               if any(p.sensor.enabled for p, _ in configs) else None)
    can_fuse = law == "compiled" and backend == "numba" and sensors is None
    if loop is None:
        loop = "fused" if can_fuse else "steps"
    # the fused loop hands over whole blocks (add_block): no sample buffer of its own needed
    accumulator = MetricsAccumulator(runs, torque_min=limits.torque_min,
                                     torque_max=limits.torque_max,
                                     block=1 if loop == "fused" else block)
    if loop == "fused":
        if not can_fuse:
            raise ValueError("the fused batch loop needs the numba backend, the compiled law "
                             "and no sensor model")
        _run_fused(controller_config, runs, profile, plant0, constants_2d, disturbance,
                   variant, injection, accumulator, kept, keep, block)
    elif loop != "steps":
        raise ValueError(f"unknown batch loop {loop!r} (one of {', '.join(LOOPS)})")
    else:
        _run_steps(controller, runs, profile, plant0, constants, constants_2d, disturbance,
                   variant, injection, forms, backend, sensors, accumulator, kept, keep)
    series = {}
    if kept is not None:
        t_all = np.arange(steps + 1) * period
        for j, i in enumerate(keep):
            series[i] = {"t": t_all, **{key: kept[k, :, j].copy()
                                        for k, key in enumerate(SERIES_KEYS)}}
    return BatchResult(accumulator.results(), series)


def _run_steps(controller: Any, runs: int, profile: Any, plant0: PlantConfig, constants: tuple,
               constants_2d: np.ndarray, disturbance: tuple, variant: int, injection: int,
               forms: Mapping[str, Callable], backend: str, sensors: SensorBank | None,
               accumulator: Any, kept: np.ndarray | None, keep: Sequence[int]) -> None:
    """The step-by-step loop of :func:`run_batch`: one law call and one plant call per
    sample."""
    from pdsr_control.controller_base import Measurement

    period, substeps, steps = plant0.period, plant0.substeps, plant0.horizon_steps
    limits, safe, bound = (plant0.actuator, plant0.commands.safe_torque,
                           plant0.commands.max_command_magnitude)
    rho, x0 = constants_2d[0], constants_2d[2]
    ones = np.ones(runs)
    phi = plant0.initial_phi * ones
    theta = plant0.initial_theta * ones
    phi_dot = plant0.initial_phi_dot * ones
    theta_dot = plant0.initial_theta_dot * ones
    rk4, rk4_runs = forms["rk4"], forms["rk4_runs"]
    applied = np.zeros(runs)  # the torque applied over the period that ended at sample n
    for n in range(steps + 1):
        t = n * period
        slope = profile(t)
        if sensors is None:
            measured = (theta, theta_dot, phi, phi_dot)
        else:
            measured = sensors.read(theta, theta_dot, phi, phi_dot)
        # phi and theta_dot are copied: the integrators update the state arrays in place, the
        # position hold keeps the first sample's phi as its reference and the implicit TSMC
        # keeps this sample's theta_dot for the next one
        result = controller.update(Measurement(t, measured[0],
                                               np.array(measured[1], dtype=float), slope.alpha,
                                               slope.alpha_dot, slope.alpha_ddot,
                                               np.array(measured[2], dtype=float),
                                               measured[3], applied, n - 1))
        error = theta - result.equilibrium
        x = x0 + rho * phi
        accumulator.add_sample(t, error, result.torque, result.torque_unsaturated, x)
        if kept is not None:
            for j, values in enumerate((error, result.torque, result.torque_unsaturated, x)):
                kept[j, n] = np.broadcast_to(values, (runs,))[keep]
        if n == steps:
            break
        command = np.where(np.abs(result.torque) <= bound, result.torque, safe)
        torque = np.minimum(np.maximum(command, limits.torque_min), limits.torque_max)
        applied = torque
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


def _run_fused(controller_config: Any, runs: int, profile: Any, plant0: PlantConfig,
               constants_2d: np.ndarray, disturbance: tuple, variant: int, injection: int,
               accumulator: Any, kept: np.ndarray | None, keep: Sequence[int],
               block: int) -> None:
    """The loop of :func:`run_batch` as one compiled call per block of ``block`` samples
    (:func:`pdsr_studies.batch_loop.run_block`); the slope, the sample periods and the metrics
    per block in numpy."""
    from pdsr_control.sample_period import PeriodRule, SamplePeriod

    from pdsr_control import compiled
    from pdsr_studies import batch_loop

    kernel = batch_loop.compiled_block(compiled.law_key(controller_config))
    arguments = compiled.law_arguments(controller_config)
    implicit = controller_config.discretization.implicit
    sample_period = SamplePeriod(PeriodRule(controller_config.control_period))
    period, substeps, steps = plant0.period, plant0.substeps, plant0.horizon_steps
    limits = plant0.actuator
    plant = np.zeros((batch_loop.PLANT_STATE_ROWS, runs))
    plant[:4] = np.array([plant0.initial_phi, plant0.initial_theta, plant0.initial_phi_dot,
                          plant0.initial_theta_dot])[:, np.newaxis]
    law_state = np.zeros((compiled.LAW_STATE_ROWS, runs))
    buffer = np.empty((batch_loop.BUFFER_ROWS, block, runs))
    no_trace = np.empty((batch_loop.TRACE_ROWS, 0, runs))
    law_period = np.full(block, controller_config.control_period)
    consecutive = np.ones(block, dtype=np.bool_)
    n0 = 0
    while n0 <= steps:
        n1 = min(n0 + block, steps + 1)
        size = n1 - n0
        t = np.arange(n0, n1) * period
        slope = profile(t[:, np.newaxis])
        alpha, alpha_dot, alpha_ddot = (
            np.ascontiguousarray(np.broadcast_to(np.asarray(v, dtype=float), (size, runs)))
            for v in (slope.alpha, slope.alpha_dot, slope.alpha_ddot))
        if implicit:
            for j, t_j in enumerate(t.tolist()):
                law_period[j] = sample_period.update(t_j)
                consecutive[j] = sample_period.consecutive
        refused = kernel(n0, n1, steps, period, substeps, variant, injection, constants_2d,
                         *disturbance, alpha, alpha_dot, alpha_ddot, law_period, consecutive,
                         plant, law_state, *arguments, plant0.commands.max_command_magnitude,
                         plant0.commands.safe_torque, limits.torque_min, limits.torque_max,
                         buffer, no_trace)
        if refused >= 0:
            j, i = divmod(refused, runs)
            raise compiled.climb_limit_error(controller_config, i, float(alpha[j, i]))
        block_values = buffer[:, :size]
        accumulator.add_block(t, *block_values)
        if kept is not None:
            kept[:, n0:n1] = block_values[:, :, keep]
        n0 = n1


def series_metrics(series: Mapping[str, np.ndarray], torque_min: float, torque_max: float
                   ) -> dict[str, float | None]:
    """:func:`pdsr_studies.metrics.compute_metrics` of one kept series (see
    :class:`BatchResult`)."""
    from pdsr_studies.metrics import compute_metrics

    return compute_metrics(series["t"], series["error"], series["torque"],
                           series["torque_unsaturated"], series["x"], None, torque_min,
                           torque_max)


def _study_chunk(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
                 backend: str | None, threads: int | None, keep: Sequence[int] = (),
                 law: str | None = None, loop: str | None = None) -> BatchResult:
    """:func:`run_batch` of one chunk; ``threads``: numba's thread count in this process
    (``None``: numba's default)."""
    if threads is not None and kernels.numba_available():
        import numba

        numba.set_num_threads(threads)
    return run_batch(parameters, variants, backend, keep, law=law, loop=loop)


def default_workers() -> int:
    """The CPUs this process may run on."""
    return len(os.sched_getaffinity(0))


def default_chunk_runs(runs: int, workers: int) -> int:
    """Runs per chunk: ``CHUNKS_PER_WORKER`` chunks per worker, within
    ``[MIN_CHUNK_RUNS, MAX_CHUNK_RUNS]``, and no more than an even share per worker."""
    share = math.ceil(runs / workers)
    wanted = math.ceil(runs / (workers * CHUNKS_PER_WORKER))
    return max(1, min(share, MAX_CHUNK_RUNS, max(MIN_CHUNK_RUNS, wanted)))


def plan_chunks(variants: Sequence[Mapping[str, float]], chunk_runs: int) -> list[list[int]]:
    """Indices of the variants per chunk: variants grouped by :func:`group_key` (in order of
    first appearance), each group cut into chunks of at most ``chunk_runs``."""
    if chunk_runs < 1:
        raise ValueError(f"chunk_runs must be >= 1, got {chunk_runs}")
    groups: dict[tuple, list[int]] = {}
    for i, variant in enumerate(variants):
        groups.setdefault(group_key(variant), []).append(i)
    return [members[j:j + chunk_runs] for members in groups.values()
            for j in range(0, len(members), chunk_runs)]


@dataclass
class Study:
    """What :func:`run_study` returns.

    Attributes:
        metrics: per variant, in order: its metrics, or None if it did not finish
            (interrupted study).
        series: the kept series by variant index (see :class:`BatchResult`).
        interrupted: True if a ``KeyboardInterrupt`` (Ctrl-C) stopped the study.
        engine: ``"in-process"``, ``"pool"`` or ``"dask"``.
    """

    metrics: list[dict[str, float | None] | None]
    series: dict[int, dict[str, np.ndarray]] = field(default_factory=dict)
    interrupted: bool = False
    engine: str = "in-process"

    @property
    def completed(self) -> int:
        """Runs that finished."""
        return sum(m is not None for m in self.metrics)


ProgressCallback = Callable[[int, int], None]
"""Called as ``progress(runs_done, runs_total)`` after each finished chunk."""


class StderrProgress:
    """A :data:`ProgressCallback` printing ``runs done / total``, the rate and an ETA to a
    stream (stderr), on the first finished chunk, then at most every ``interval`` seconds,
    and at the end."""

    def __init__(self, prefix: str = "pdsr_offline", interval: float = 5.0,
                 stream: Any = None, clock: Callable[[], float] = time.monotonic) -> None:
        self._prefix = prefix
        self._interval = interval
        self._stream = stream
        self._clock = clock
        self._started = clock()
        self._printed: float | None = None

    def __call__(self, done: int, total: int) -> None:
        now = self._clock()
        if self._printed is not None and done < total and now - self._printed < self._interval:
            return
        self._printed = now
        elapsed = now - self._started
        eta = elapsed / done * (total - done) if done else math.inf
        print(f"{self._prefix}: {done}/{total} runs done ({100.0 * done / total:.0f} %), "
              f"{elapsed:.0f} s elapsed, ETA {_duration(eta)}",
              file=self._stream or sys.stderr, flush=True)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 120.0:
        return f"{seconds:.0f} s"
    if seconds < 7200.0:
        return f"{seconds / 60.0:.1f} min"
    return f"{seconds / 3600.0:.1f} h"


def _ignore_sigint() -> None:
    """Pool worker initializer: Ctrl-C reaches the whole process group; only the parent
    handles it (and then stops the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _chunk_task(task: tuple) -> tuple[int, BatchResult]:
    index, parameters, variants, backend, keep, law, loop = task
    return index, _study_chunk(parameters, variants, backend, 1, keep, law, loop)


def run_study(parameters: Mapping[str, Any], variants: Sequence[Mapping[str, float]],
              backend: str | None = None, workers: int = 1, chunk_runs: int | None = None,
              scheduler: str | None = None, keep_series: Sequence[int] = (),
              progress: ProgressCallback | None = None, law: str | None = None,
              loop: str | None = None) -> Study:
    """Metrics of every variant, in order (see :class:`Study`).

    The variants run in chunks of :func:`plan_chunks` (``chunk_runs`` default
    :func:`default_chunk_runs`). Engines: ``scheduler`` None: ``workers`` local processes
    (one numba thread each; in this process when 1); ``"local"``: a Dask ``LocalCluster`` of
    ``workers`` single-threaded worker processes; ``"tcp://HOST:PORT"`` (any Dask address):
    that cluster's workers. Every engine computes the same chunks, so the same numbers.
    ``keep_series``: variant indices whose series are kept; ``law``, ``loop``: those of
    :func:`run_batch`. A ``KeyboardInterrupt`` stops
    the study and returns what finished (``interrupted``).
    """
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    runs = len(variants)
    if runs == 0:
        raise ValueError("a study needs at least one variant")
    keep = set(keep_series)
    if keep and not (0 <= min(keep) and max(keep) < runs):
        raise ValueError(f"--keep-series indices must be in [0, {runs}), got "
                         f"{sorted(keep)}")
    client = cluster = None
    if scheduler is not None:
        client, cluster = _dask_client(scheduler, workers)
        workers = max(1, sum(client.nthreads().values()))
    try:
        chunks = plan_chunks(variants, chunk_runs or default_chunk_runs(runs, workers))
        tasks = [(c, dict(parameters), [dict(variants[i]) for i in chunk], backend,
                  [j for j, i in enumerate(chunk) if i in keep], law, loop)
                 for c, chunk in enumerate(chunks)]
        study = Study([None] * runs)
        done = 0

        def collect(c: int, result: BatchResult) -> None:
            nonlocal done
            for j, i in enumerate(chunks[c]):
                study.metrics[i] = result.metrics[j]
                if j in result.series:
                    study.series[i] = result.series[j]
            done += len(chunks[c])
            if progress is not None:
                progress(done, runs)

        try:
            if client is not None:
                study.engine = "dask"
                _run_dask(client, tasks, collect)
            elif workers == 1 or len(chunks) == 1:
                for task in tasks:
                    collect(*_chunk_task(task))
            else:
                study.engine = "pool"
                _run_pool(min(workers, len(chunks)), tasks, collect)
        except KeyboardInterrupt:
            study.interrupted = True
        return study
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _run_pool(processes: int, tasks: list[tuple], collect: Callable) -> None:
    # spawn, not fork: numba's thread pool and the parent's state are not fork-safe.
    context = multiprocessing.get_context("spawn")
    pool = context.Pool(processes, initializer=_ignore_sigint)
    try:
        for c, result in pool.imap_unordered(_chunk_task, tasks):
            collect(c, result)
        pool.close()
    except BaseException:
        pool.terminate()  # stops the running chunks too (Ctrl-C, an error in a chunk)
        raise
    finally:
        pool.join()


def _dask_client(scheduler: str, workers: int) -> tuple[Any, Any]:
    """A ``distributed.Client`` for ``scheduler`` (and the ``LocalCluster`` it started)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError as error:
        raise ValueError("--scheduler needs dask.distributed (scripts/setup.sh installs it): "
                         f"{error}") from error
    if scheduler == "local":
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise
    if "://" not in scheduler:
        raise ValueError(f"--scheduler must be 'local' or an address like tcp://HOST:PORT, got "
                         f"{scheduler!r}")
    try:
        return Client(scheduler, timeout=DASK_CONNECT_TIMEOUT), None
    except OSError as error:
        raise ValueError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from error


DASK_CONNECT_TIMEOUT = "30s"
"""How long to wait for a Dask scheduler to answer."""


def _run_dask(client: Any, tasks: list[tuple], collect: Callable) -> None:
    from distributed import as_completed

    futures = [client.submit(_chunk_task, task, pure=False, key=f"pdsr-chunk-{task[0]}")
               for task in tasks]
    try:
        for future in as_completed(futures):
            collect(*future.result())
    except BaseException:
        client.cancel(futures)
        raise


def summarise(metrics: Sequence[Mapping[str, float | None] | None]
              ) -> dict[str, dict[str, Any]]:
    """Per metric: count of runs with a value, mean, p5, p50, p95 (``None`` values and
    unfinished runs left out)."""
    finished = [m for m in metrics if m is not None]
    summary: dict[str, dict[str, Any]] = {}
    if not finished:
        return summary
    for key in finished[0]:
        values = np.array([m[key] for m in finished if m[key] is not None], dtype=float)
        entry: dict[str, Any] = {"runs_with_value": int(values.size)}
        if values.size:
            entry["mean"] = float(np.mean(values))
            for q in PERCENTILES:
                entry[f"p{q}"] = float(np.percentile(values, q))
        summary[key] = entry
    return summary
