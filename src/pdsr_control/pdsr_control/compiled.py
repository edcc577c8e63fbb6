"""Compiled batch law: the TSMC/SMC per run with numba, from the scalar controllers' source.

``numba.njit`` of the very functions the class-based controllers call
(:func:`pdsr_control.sliding.sig`, ``implicit_step`` & co,
:func:`pdsr_control.controller_model.drift`, ``input_gain``, ``equilibrium_terms``,
:func:`pdsr_control.tsmc.tsmc_law`, ``tsmc_implicit_law``, ``delayed_disturbance``,
``applied_torque_offset``, ``filter_disturbance``, ``estimate_velocity``, ``low_pass``,
``low_pass_coefficient``, :func:`pdsr_control.smc.smc_law`, ``smc_implicit_law``), their
globals rebound to the compiled helpers. Per law (:func:`law_key`: explicit or implicit TSMC or
SMC) a short ``*_sample`` function does for one run what ``update`` does between those calls,
and :func:`law_runs` loops it over runs. One step of the law over a chunk is then one call
instead of ~100 numpy calls (:mod:`pdsr_control.vector`, the fallback without numba); a batch
loop may also call the compiled ``*_sample`` inside its own compiled step loop
(:mod:`pdsr_studies.batch_loop`).

Scope: every law, discretization and option a batch study runs (boundary layer, output limits,
implicit disturbance prediction, the velocity and disturbance filters, any gains and model);
not the position-hold outer loop (:func:`supports` says so; the batch then uses the numpy
form). The model is passed as a :data:`ModelConstants` named tuple with the attribute names of
:class:`pdsr_control.controller_model.ControllerModel` that ``drift`` and ``input_gain`` read.
The implicit laws take the sample's period and ``consecutive`` from a
:class:`pdsr_control.sample_period.SamplePeriod` kept by the caller (the stamps are the same
for every run). numba's ``sin``, ``cos``, ``asin``, ``sqrt`` and ``**`` call the same libm as
CPython, so a compiled run follows the scalar controller to rounding (the tests: 1e-12).
"""

from __future__ import annotations

import hashlib
import math
import sys
import types
from collections import namedtuple
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from pdsr_common.rebinding import rebind

from pdsr_control import controller_model, sliding, smc, tsmc
from pdsr_control.controller_model import CLIMB_LIMIT_MARGIN
from pdsr_control.sample_period import PeriodRule, SamplePeriod
from pdsr_control.vector import SCALAR_ONLY

ModelConstants = namedtuple("ModelConstants", (
    "shell_radius", "mass_centre_radius", "coupling", "delta_base", "total_mass", "gravity",
    "inertia_j"))
"""The controller model's constants that the compiled ``drift``/``input_gain`` read."""


def model_constants(model: controller_model.ControllerModel) -> ModelConstants:
    """:data:`ModelConstants` of ``model``."""
    return ModelConstants(*(float(getattr(model, name)) for name in ModelConstants._fields))


LAW_STATE_ROWS = 8
"""Rows of a compiled law's state array ``(LAW_STATE_ROWS, runs)``: the observer ``z``; the
implicit TSMC's previous sample: ``theta_dot`` (or its estimate), ``f``, ``g``, ``d_hat`` and
whether it was valid (1.0 / 0.0); the disturbance filter's state; the torque commanded for the
previous sample."""


def reference(ratio_c, margin, alpha, alpha_dot, alpha_ddot):
    """``(within, theta_e, theta_e_dot, theta_e_ddot)`` of every law: the equilibrium and its
    first two time derivatives on the slope ``alpha`` [rad] moving at ``alpha_dot``
    [rad/s], ``alpha_ddot`` [rad/s^2]; ``within`` False (and zeros) where the slope is
    within ``margin`` of the model's climb limit (``ratio_c sin(alpha)`` near 1)."""
    w = ratio_c * sin(alpha)
    if 1.0 - w * w < margin:
        return False, 0.0, 0.0, 0.0
    theta_e, theta_e_dot, theta_e_ddot = equilibrium_terms(ratio_c, alpha, alpha_dot,
                                                           alpha_ddot)
    return True, theta_e, theta_e_dot, theta_e_ddot


def tsmc_sample(state, i, fresh, period, consecutive, theta, theta_dot, alpha, alpha_dot,
                alpha_ddot, applied, model, ratio_c, margin, gains, width, torque_min,
                torque_max):
    """``TsmcController.update`` (explicit, no position hold) for run ``i``: reads and writes
    its observer state ``state[0, i]`` (``fresh``: first sample, ``z = theta_dot``). Returns
    ``(valid, torque, torque_unsaturated, equilibrium)``; ``valid`` False: the slope is at the
    climb limit of the model (nothing written). ``gains``: ``(k, gamma, epsilon, e0, alpha1,
    beta1, e1, delta, mu, e2, tau, eta)``; ``consecutive`` and ``applied`` are not used (the
    signature is that of every law here)."""
    k, gamma, epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta = gains
    within, theta_e, theta_e_dot, theta_e_ddot = reference(ratio_c, margin, alpha, alpha_dot,
                                                           alpha_ddot)
    if not within:
        return False, 0.0, 0.0, 0.0
    f = drift(model, theta, theta_dot, alpha)
    g = input_gain(model, theta)
    z = theta_dot if fresh else state[0, i]
    out = tsmc_law(z, theta, theta_dot, theta_e, theta_e_dot, theta_e_ddot, f, g, k, gamma,
                   epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta, width, period,
                   torque_min, torque_max)
    state[0, i] = out[2]
    return True, out[0], out[1], theta_e


def tsmc_implicit_sample(state, i, fresh, period, consecutive, theta, theta_dot, alpha,
                         alpha_dot, alpha_ddot, applied, model, ratio_c, margin, gains, width,
                         torque_min, torque_max):
    """``TsmcController.update`` with ``discretization: implicit`` for run ``i``, as
    :func:`tsmc_sample`: ``state[1:4, i]`` hold the previous sample's ``theta_dot``, ``f``,
    ``g``; ``period`` and ``consecutive`` are those of the controller's
    :class:`pdsr_control.sample_period.SamplePeriod`; ``applied``: the sample's
    ``applied_torque`` [N m] (NaN: not reported). ``gains``: those of :func:`tsmc_sample`,
    ``implicit.disturbance_prediction``, ``implicit.disturbance_filter_hz``,
    ``implicit.velocity_filter_hz`` (the filters' state in ``state[4:7, i]``) and
    ``implicit.sampled_surface``."""
    (k, gamma, epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta, predict,
     disturbance_cutoff, velocity_cutoff, sampled_surface) = gains
    within, theta_e, theta_e_dot, theta_e_ddot = reference(ratio_c, margin, alpha, alpha_dot,
                                                           alpha_ddot)
    if not within:
        return False, 0.0, 0.0, 0.0
    adjacent = not fresh and consecutive
    if velocity_cutoff > 0.0 and adjacent:
        theta_dot = estimate_velocity(theta_dot, state[1, i], state[2, i], state[3, i],
                                      state[4, i], state[5, i] != 0.0, applied, period,
                                      low_pass_coefficient(velocity_cutoff, period))
    if fresh:
        z = theta_dot
    elif adjacent:  # moved to the torque really applied over [t_{n-1}, t_n]
        z = state[0, i] + applied_torque_offset(applied, state[7, i], state[3, i], period)
    else:
        z = state[0, i]
    f = drift(model, theta, theta_dot, alpha)
    g = input_gain(model, theta)
    d_hat = 0.0
    valid = False
    if predict and adjacent:
        d_hat, valid = delayed_disturbance(theta_dot, state[1, i], state[2, i], state[3, i],
                                           applied, period)
    if disturbance_cutoff > 0.0:
        filtered, d_hat, valid = filter_disturbance(
            math.nan if fresh else state[6, i], d_hat, valid,
            low_pass_coefficient(disturbance_cutoff, period))
        state[6, i] = filtered
    state[1, i] = theta_dot
    state[2, i] = f
    state[3, i] = g
    state[4, i] = d_hat
    state[5, i] = 1.0 if valid else 0.0
    out = tsmc_implicit_law(z, theta, theta_dot, theta_e, theta_e_dot, theta_e_ddot, f, g,
                            predict, d_hat, k, gamma, epsilon, e0, alpha1, beta1, e1, delta,
                            mu, e2, tau, eta, period, torque_min, torque_max,
                            sampled_surface)
    state[0, i] = out[2]
    state[7, i] = out[0]
    return True, out[0], out[1], theta_e


def smc_sample(state, i, fresh, period, consecutive, theta, theta_dot, alpha, alpha_dot,
               alpha_ddot, applied, model, ratio_c, margin, gains, width, torque_min,
               torque_max):
    """``SmcController.update`` (explicit, no position hold) for run ``i``, as
    :func:`tsmc_sample` (no state). ``gains``: ``(lambda, switching_gain, tau)``."""
    lambda_, switching_gain, tau = gains
    within, theta_e, theta_e_dot, theta_e_ddot = reference(ratio_c, margin, alpha, alpha_dot,
                                                           alpha_ddot)
    if not within:
        return False, 0.0, 0.0, 0.0
    f = drift(model, theta, theta_dot, alpha)
    g = input_gain(model, theta)
    out = smc_law(theta, theta_dot, theta_e, theta_e_dot, theta_e_ddot, f, g, lambda_,
                  switching_gain, tau, width, torque_min, torque_max)
    return True, out[0], out[1], theta_e


def smc_implicit_sample(state, i, fresh, period, consecutive, theta, theta_dot, alpha,
                        alpha_dot, alpha_ddot, applied, model, ratio_c, margin, gains, width,
                        torque_min, torque_max):
    """``SmcController.update`` with ``discretization: implicit`` for run ``i``, as
    :func:`smc_sample`, with the sample's ``period`` [s] and ``consecutive``. ``gains``:
    those of :func:`smc_sample` and ``implicit.velocity_filter_hz`` (the filtered
    ``theta_dot`` of the previous sample in ``state[1, i]``)."""
    lambda_, switching_gain, tau, velocity_cutoff = gains
    within, theta_e, theta_e_dot, theta_e_ddot = reference(ratio_c, margin, alpha, alpha_dot,
                                                           alpha_ddot)
    if not within:
        return False, 0.0, 0.0, 0.0
    if velocity_cutoff > 0.0:
        if not fresh and consecutive:
            theta_dot = low_pass(state[1, i], theta_dot,
                                 low_pass_coefficient(velocity_cutoff, period))
        state[1, i] = theta_dot
    f = drift(model, theta, theta_dot, alpha)
    g = input_gain(model, theta)
    out = smc_implicit_law(theta, theta_dot, theta_e, theta_e_dot, theta_e_ddot, f, g, lambda_,
                           switching_gain, tau, period, torque_min, torque_max)
    return True, out[0], out[1], theta_e


def law_runs(state, fresh, period, consecutive, theta, theta_dot, alpha, alpha_dot, alpha_ddot,
             applied, model, ratio_c, margin, gains, width, torque_min, torque_max, torque,
             torque_unsaturated, equilibrium, valid):
    """``law_sample`` (one of the ``*_sample`` functions above, bound per law) for each run
    ``i`` of the arrays, in place: writes ``torque``, ``torque_unsaturated``, ``equilibrium``
    and ``valid``."""
    for i in range(theta.shape[0]):
        ok, u, v, theta_e = law_sample(state, i, fresh, period, consecutive, theta[i],
                                       theta_dot[i], alpha[i], alpha_dot[i], alpha_ddot[i],
                                       applied[i], model, ratio_c, margin, gains, width,
                                       torque_min, torque_max)
        valid[i] = ok
        if ok:
            torque[i] = u
            torque_unsaturated[i] = v
            equilibrium[i] = theta_e


LAW_SAMPLES = {"tsmc": tsmc_sample, "tsmc_implicit": tsmc_implicit_sample,
               "smc": smc_sample, "smc_implicit": smc_implicit_sample}
"""The per-run law of each :func:`law_key`."""


sin = math.sin
equilibrium_terms = controller_model.equilibrium_terms
drift = controller_model.drift
input_gain = controller_model.input_gain
tsmc_law = tsmc.tsmc_law
tsmc_implicit_law = tsmc.tsmc_implicit_law
delayed_disturbance = tsmc.delayed_disturbance
applied_torque_offset = tsmc.applied_torque_offset
filter_disturbance = tsmc.filter_disturbance
estimate_velocity = tsmc.estimate_velocity
low_pass = sliding.low_pass
low_pass_coefficient = sliding.low_pass_coefficient
smc_law = smc.smc_law
smc_implicit_law = smc.smc_implicit_law
law_sample = tsmc_sample
"""The python form of the functions above calls the scalar functions themselves."""


LawForms = namedtuple("LawForms", ("sample", "runs"))
"""The per-run function of a law (``*_sample``) and its loop over runs (:func:`law_runs`)."""


def python_forms() -> dict[str, LawForms]:
    """The uncompiled forms by :func:`law_key` (what the compiled ones are compiled from)."""
    return {key: LawForms(sample, rebind(law_runs, f"{key}_runs", law_sample=sample))
            for key, sample in LAW_SAMPLES.items()}


LAW_SOURCES = (sliding, controller_model, tsmc, smc)
"""The modules whose functions the compiled law is made of (besides this one)."""


def source_digest(*modules: types.ModuleType) -> str:
    """A short hash of the source files of ``modules``. The compiled functions carry it in
    their names: numba's on-disk cache (``cache=True``) checks only the file of the function
    it compiled, not the files of the functions that one calls, so without it an edit of, say,
    ``tsmc_law`` would be answered with the machine code of its previous version; with it, the
    edited sources get entries of their own (the old ones stay unused in ``__pycache__``)."""
    digest = hashlib.sha256()
    for module in modules:
        digest.update(Path(module.__file__).read_bytes())
    return digest.hexdigest()[:16]


_KERNELS: dict[str, LawForms] | None = None


def kernels() -> dict[str, LawForms]:
    """The compiled forms by :func:`law_key` (ImportError without numba); each function's
    name ends with :func:`source_digest` of the law's sources."""
    global _KERNELS  # a cache of compiled code, not state of a computation
    if _KERNELS is None:
        import numba

        tag = source_digest(*LAW_SOURCES, sys.modules[__name__])

        def jit(function: Callable) -> Callable:
            function.__qualname__ = f"{function.__qualname__}_{tag}"
            return numba.njit(cache=True)(function)
        helpers = {name: jit(rebind(getattr(sliding, name), f"compiled_{name}"))
                   for name in ("sig", "sig_rate", "switch", "saturate", "robust_inverse",
                                "implicit_root")}
        helpers["implicit_step"] = jit(rebind(sliding.implicit_step, "compiled_implicit_step",
                                              implicit_root=helpers["implicit_root"]))
        signed_root = jit(rebind(sliding.signed_root, "compiled_signed_root",
                                 implicit_root=helpers["implicit_root"]))
        helpers["sampled_error_acceleration"] = jit(rebind(
            sliding.sampled_error_acceleration, "compiled_sampled_error_acceleration",
            signed_root=signed_root))
        low_pass = jit(rebind(sliding.low_pass, "compiled_low_pass"))
        functions = {
            "filter_disturbance": jit(rebind(tsmc.filter_disturbance,
                                             "compiled_filter_disturbance", low_pass=low_pass)),
            "estimate_velocity": jit(rebind(tsmc.estimate_velocity,
                                            "compiled_estimate_velocity", low_pass=low_pass)),
            "drift": jit(rebind(controller_model.drift, "compiled_drift")),
            "input_gain": jit(rebind(controller_model.input_gain, "compiled_input_gain")),
            "reference": jit(rebind(reference, "compiled_reference", equilibrium_terms=jit(
                rebind(controller_model.equilibrium_terms, "compiled_equilibrium_terms")))),
            "delayed_disturbance": jit(rebind(tsmc.delayed_disturbance,
                                              "compiled_delayed_disturbance")),
            "applied_torque_offset": jit(rebind(tsmc.applied_torque_offset,
                                                "compiled_applied_torque_offset")),
            "low_pass": low_pass,
            "low_pass_coefficient": jit(rebind(sliding.low_pass_coefficient,
                                               "compiled_low_pass_coefficient")),
            "tsmc_law": jit(rebind(tsmc.tsmc_law, "compiled_tsmc_law", **helpers)),
            "tsmc_implicit_law": jit(rebind(tsmc.tsmc_implicit_law,
                                            "compiled_tsmc_implicit_law", **helpers)),
            "smc_law": jit(rebind(smc.smc_law, "compiled_smc_law", **helpers)),
            "smc_implicit_law": jit(rebind(smc.smc_implicit_law, "compiled_smc_implicit_law",
                                           **helpers)),
        }
        compiled = {}
        for key, function in LAW_SAMPLES.items():
            sample = jit(rebind(function, f"compiled_{key}_sample", **functions))
            compiled[key] = LawForms(sample, jit(rebind(law_runs, f"compiled_{key}_runs",
                                                        law_sample=sample)))
        _KERNELS = compiled
    return _KERNELS


def available() -> bool:
    """True if numba is importable."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def supports(config: Any) -> bool:
    """True if the compiled law runs ``config`` (a :class:`pdsr_control.parameters.
    ControllerConfig`): every law and discretization, without position hold (that runs in
    the numpy vector form); the TSMC and the SMC only (a plug-in runs its own vector form)."""
    return config.controller in ("tsmc", "smc") and not config.position_hold.enabled


def law_key(config: Any) -> str:
    """``tsmc``, ``tsmc_implicit``, ``smc`` or ``smc_implicit``: the key of ``config``'s law
    in :data:`LAW_SAMPLES`."""
    return config.controller + ("_implicit" if config.discretization.implicit else "")


LawArguments = namedtuple("LawArguments", (
    "model", "ratio_c", "margin", "gains", "width", "torque_min", "torque_max"))
"""The arguments after ``applied`` of every ``*_sample`` function (fixed for a run)."""


def law_arguments(config: Any) -> LawArguments:
    """:data:`LawArguments` of ``config`` (a ``ControllerConfig`` that :func:`supports`)."""
    if not supports(config):
        raise ValueError("the compiled batch law does not run position_hold")
    if config.delay_compensation.enabled:
        raise ValueError(SCALAR_ONLY)
    model = config.model
    if config.controller == "tsmc":
        g = config.tsmc
        gains = (float(g.k), float(g.gamma), float(g.epsilon), g.p0 / g.q0, float(g.alpha1),
                 float(g.beta1), g.p1 / g.q1, float(g.delta), float(g.mu), g.p2 / g.q2,
                 float(g.tau), float(g.eta))
        discretization = config.discretization
        if discretization.implicit:
            gains = (*gains, bool(discretization.disturbance_prediction),
                     float(discretization.disturbance_filter_hz),
                     float(discretization.velocity_filter_hz),
                     bool(discretization.sampled_surface))
    else:
        g = config.smc
        gains = (float(g.lambda_), float(g.switching_gain), float(g.tau))
        if config.discretization.implicit:
            gains = (*gains, float(config.discretization.velocity_filter_hz))
    return LawArguments(model_constants(model), model.shell_radius / model.mass_centre_radius,
                        CLIMB_LIMIT_MARGIN, gains, float(config.boundary_width),
                        float(config.limits.torque_min), float(config.limits.torque_max))


def climb_limit_error(config: Any, run: int, alpha: float) -> ValueError:
    """The error for run ``run`` whose slope ``alpha`` [rad] a law refused (``valid``
    False): the scalar controller's message."""
    try:
        controller_model.equilibrium_reference(config.model, alpha, 0.0, 0.0)
    except ValueError as error:
        return ValueError(f"run {run}: {error}")
    return ValueError(f"run {run}: slope at the climb limit of the controller's model")


CompiledOutput = namedtuple("CompiledOutput", ("torque", "torque_unsaturated", "equilibrium"))
"""What :meth:`CompiledController.update` returns: arrays over runs."""


class CompiledController:
    """The compiled law over ``runs`` runs, with the ``update(measurement)`` of the vector
    controllers (fields of the measurement: arrays over runs or floats); returns
    :data:`CompiledOutput`. ``python=True`` runs the same functions uncompiled (tests)."""

    def __init__(self, config: Any, runs: int, python: bool = False) -> None:
        self._arguments = law_arguments(config)
        self.name = config.controller
        self._config = config
        self._runs = runs
        self._implicit = config.discretization.implicit
        self._kernel = (python_forms() if python else kernels())[law_key(config)].runs
        self._state = np.zeros((LAW_STATE_ROWS, runs))
        self._fresh = True
        self._sample_period = SamplePeriod(PeriodRule(config.control_period))

    @property
    def observer_state(self) -> np.ndarray:
        """``z`` per run for the next sample [rad/s] (TSMC; meaningless before the first)."""
        return self._state[0]

    def _array(self, value: Any) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float),
                                                    (self._runs,)))

    def update(self, measurement: Any) -> CompiledOutput:
        m = measurement
        theta, theta_dot, alpha, alpha_dot, alpha_ddot, applied = (self._array(v) for v in (
            m.theta, m.theta_dot, m.alpha, m.alpha_dot, m.alpha_ddot, m.applied_torque))
        if self._implicit:
            period = self._sample_period.update(float(m.t))
            consecutive = self._sample_period.consecutive
        else:
            period, consecutive = self._config.control_period, True
        torque = np.empty(self._runs)
        unsaturated = np.empty(self._runs)
        equilibrium = np.empty(self._runs)
        valid = np.empty(self._runs, dtype=np.bool_)
        self._kernel(self._state, self._fresh, period, consecutive, theta, theta_dot, alpha,
                     alpha_dot, alpha_ddot, applied, *self._arguments, torque, unsaturated,
                     equilibrium, valid)
        if not valid.all():  # the scalar check's message
            i = int(np.flatnonzero(~valid)[0])
            raise climb_limit_error(self._config, i, float(alpha[i]))
        self._fresh = False
        return CompiledOutput(torque, unsaturated, equilibrium)
