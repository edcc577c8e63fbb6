"""The batch step loop compiled: plant, actuator and law of a block of samples in one call.

:func:`run_block` does for each run of a chunk, for the samples ``n0 .. n1 - 1``, what
:func:`pdsr_studies.batch.run_batch`'s step-by-step loop does: the law at ``t_n`` (a ``*_sample``
function of :mod:`pdsr_control.compiled`), the tracking error and position for the metrics,
the actuator (:func:`actuate`), and the plant's RK4 period (:func:`pdsr_sim.kernels.rk4`), run
after run, the state kept in arrays between blocks. The slope, the implicit laws' sample
periods and the metrics (:class:`pdsr_studies.metrics.MetricsAccumulator`, one ``add_block``
per block of ``METRICS_BLOCK`` samples) stay in numpy, once per block: the same functions on
the same numbers, so a fused run gives the same bits as the step-by-step one (a test checks).

:func:`compiled_block` is ``numba.njit`` of :func:`run_block` with its globals bound to the
compiled law and plant. Without numba the batch keeps the step-by-step numpy path.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

from pdsr_common.rebinding import rebind

from pdsr_control import compiled
from pdsr_sim import kernels

PLANT_STATE_ROWS = 5
"""Rows of the plant state array ``(PLANT_STATE_ROWS, runs)``: ``phi``, ``theta``,
``phi_dot``, ``theta_dot`` and the torque applied over the period that ended at the sample."""
BUFFER_ROWS = 4
"""Rows of the per-block output ``(BUFFER_ROWS, samples, runs)``: error, torque,
torque_unsaturated, x (the inputs of ``MetricsAccumulator.add_block``)."""
TRACE_ROWS = 6
"""Rows of the optional per-sample trace ``(TRACE_ROWS, samples, runs)``: ``phi``, ``theta``,
``phi_dot``, ``theta_dot``, the torque applied over the period that ended at the sample and
the law's equilibrium (the offline runner's series; a batch passes ``(TRACE_ROWS, 0, runs)``:
nothing recorded)."""


def actuate(command, bound, safe, torque_min, torque_max):
    """The torque the batch's actuator applies for ``command`` [N m]: the safe torque for a
    command whose magnitude exceeds ``bound`` (or is not finite), then the actuator limits
    (as :meth:`pdsr_sim.simulator.PlantSimulator.actuate`, without its counters)."""
    torque = command if abs(command) <= bound else safe
    if torque < torque_min:
        return torque_min
    if torque > torque_max:
        return torque_max
    return torque


def run_block(n0, n1, last, period, substeps, variant, injection, constants, disturbed,
              d_offset, d_amplitude, d_frequency, d_phase, alpha, alpha_dot, alpha_ddot,
              law_period, consecutive, plant, law_state, model, ratio_c, margin, gains,
              width, out_min, out_max, bound, safe, act_min, act_max, buffer, trace):
    """Samples ``n0 <= n < n1`` of every run (``last``: the sample at the horizon, where the
    run ends after the law). ``constants``: ``(13, runs)`` of
    :func:`pdsr_sim.kernels.model_constants`; ``alpha*``: the slope per sample and run,
    ``(n1 - n0, runs)``; ``law_period``, ``consecutive``: per sample; ``plant``: the plant
    state (:data:`PLANT_STATE_ROWS`), ``law_state``: the law's
    (:data:`pdsr_control.compiled.LAW_STATE_ROWS`), both updated in place; ``buffer``:
    receives error, torque, torque_unsaturated and x per sample and run; ``trace``, unless it
    holds no samples, the state of :data:`TRACE_ROWS` per sample and run. Returns -1, or
    ``j * runs + i`` for the first sample ``n0 + j`` of a run ``i`` whose slope the law refused
    (the climb limit; the block is not finished then)."""
    record = trace.shape[1] > 0
    for i in range(plant.shape[1]):
        k = constants[:, i]
        c = (k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7], k[8], k[9], k[10], k[11], k[12])
        rho = c[0]
        x0 = c[2]
        phi = plant[0, i]
        theta = plant[1, i]
        phi_dot = plant[2, i]
        theta_dot = plant[3, i]
        applied = plant[4, i]
        for j in range(n1 - n0):
            n = n0 + j
            ok, torque, unsaturated, theta_e = law_sample(
                law_state, i, n == 0, law_period[j], consecutive[j], theta, theta_dot,
                alpha[j, i], alpha_dot[j, i], alpha_ddot[j, i], applied, model, ratio_c, margin,
                gains, width, out_min, out_max)
            if not ok:
                return j * plant.shape[1] + i
            if record:
                trace[0, j, i] = phi
                trace[1, j, i] = theta
                trace[2, j, i] = phi_dot
                trace[3, j, i] = theta_dot
                trace[4, j, i] = applied
                trace[5, j, i] = theta_e
            buffer[0, j, i] = theta - theta_e
            buffer[1, j, i] = torque
            buffer[2, j, i] = unsaturated
            buffer[3, j, i] = x0 + rho * phi
            if n == last:
                break
            applied = actuate(torque, bound, safe, act_min, act_max)
            ctx = (variant, injection, c, n * period, applied, alpha[j, i], alpha_dot[j, i],
                   alpha_ddot[j, i], disturbed, d_offset, d_amplitude, d_frequency, d_phase)
            phi, theta, phi_dot, theta_dot = rk4(ctx, phi, theta, phi_dot, theta_dot, period,
                                                 substeps)
        plant[0, i] = phi
        plant[1, i] = theta
        plant[2, i] = phi_dot
        plant[3, i] = theta_dot
        plant[4, i] = applied
    return -1


law_sample = compiled.tsmc_sample
rk4 = kernels.rk4
"""The law and plant of the source form (:func:`compiled_block` rebinds them per law)."""


_COMPILED: dict[str, Callable] = {}


def compiled_block(key: str) -> Callable:
    """``numba.njit`` of :func:`run_block` for the law ``key``, with the compiled law
    (:func:`pdsr_control.compiled.kernels`) and plant (``kernels.forms("numba")``);
    ImportError without numba. The names end with the
    :func:`pdsr_control.compiled.source_digest` of every source they are made of (numba's
    cache would otherwise not see an edit of the law or the plant)."""
    if key not in _COMPILED:
        import numba

        tag = compiled.source_digest(*compiled.LAW_SOURCES, compiled, kernels,
                                     sys.modules[__name__])
        jit = numba.njit(cache=True)
        _COMPILED[key] = jit(rebind(
            run_block, f"compiled_run_block_{key}_{tag}",
            law_sample=compiled.kernels()[key].sample, rk4=kernels.forms("numba")["rk4"],
            actuate=jit(rebind(actuate, f"compiled_actuate_{tag}"))))
    return _COMPILED[key]
