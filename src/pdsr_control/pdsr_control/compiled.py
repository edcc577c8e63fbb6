"""Compiled batch law: the TSMC/SMC per run with numba, from the scalar controllers' source.

``numba.njit`` of the very functions the class-based controllers call
(:func:`pdsr_control.sliding.sig` & co, :func:`pdsr_control.controller_model.drift`,
``input_gain``, ``equilibrium_terms``, :func:`pdsr_control.tsmc.tsmc_law`,
:func:`pdsr_control.smc.smc_law`), their globals rebound to the compiled helpers; a short loop
over runs (:func:`tsmc_runs`, :func:`smc_runs`) does per run what ``update`` does between
those calls. One step of the law over a chunk is then one call instead of ~100 numpy calls
(:mod:`pdsr_control.vector`, the fallback without numba).

Scope: the options a batch study runs (boundary layer, output limits, any gains and model);
not the position-hold outer loop (:func:`supports` says so; the batch then uses the numpy
form). The model is passed as a :data:`ModelConstants` named tuple with the attribute names
of :class:`pdsr_control.controller_model.ControllerModel` that ``drift`` and ``input_gain``
read. numba's ``sin``, ``cos``, ``asin``, ``sqrt`` and ``**`` call the same libm as CPython,
so a compiled run follows the scalar controller to rounding (the tests: 1e-12).
"""

from __future__ import annotations

import math
import types
from collections import namedtuple
from collections.abc import Callable
from typing import Any

import numpy as np

from pdsr_control import controller_model, sliding, smc, tsmc
from pdsr_control.controller_model import CLIMB_LIMIT_MARGIN

ModelConstants = namedtuple("ModelConstants", (
    "shell_radius", "mass_centre_radius", "coupling", "delta_base", "total_mass", "gravity",
    "inertia_j"))
"""The controller model's constants that the compiled ``drift``/``input_gain`` read."""


def model_constants(model: controller_model.ControllerModel) -> ModelConstants:
    """:data:`ModelConstants` of ``model``."""
    return ModelConstants(*(float(getattr(model, name)) for name in ModelConstants._fields))


def tsmc_runs(z, fresh, theta, theta_dot, alpha, alpha_dot, alpha_ddot, model, ratio_c, margin,
              gains, width, period, torque_min, torque_max, torque, torque_unsaturated,
              equilibrium, valid):
    """``TsmcController.update`` for each run ``i`` (no position hold), in place: ``z`` is the
    observer state per run (``fresh``: first sample, ``z = theta_dot``); writes ``torque``,
    ``torque_unsaturated``, ``equilibrium`` and ``valid`` (False: the slope of run ``i`` is at
    the climb limit of the model, nothing else written for it). ``gains``: ``(k, gamma,
    epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta)``."""
    k, gamma, epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta = gains
    for i in range(theta.shape[0]):
        w = ratio_c * sin(alpha[i])
        if 1.0 - w * w < margin:
            valid[i] = False
            continue
        valid[i] = True
        theta_e, theta_e_dot, theta_e_ddot = equilibrium_terms(ratio_c, alpha[i], alpha_dot[i],
                                                               alpha_ddot[i])
        f = drift(model, theta[i], theta_dot[i], alpha[i])
        g = input_gain(model, theta[i])
        zi = theta_dot[i] if fresh else z[i]
        out = tsmc_law(zi, theta[i], theta_dot[i], theta_e, theta_e_dot, theta_e_ddot, f, g, k,
                       gamma, epsilon, e0, alpha1, beta1, e1, delta, mu, e2, tau, eta, width,
                       period, torque_min, torque_max)
        torque[i] = out[0]
        torque_unsaturated[i] = out[1]
        z[i] = out[2]
        equilibrium[i] = theta_e


def smc_runs(theta, theta_dot, alpha, alpha_dot, alpha_ddot, model, ratio_c, margin, gains,
             width, torque_min, torque_max, torque, torque_unsaturated, equilibrium, valid):
    """``SmcController.update`` for each run (no position hold); as :func:`tsmc_runs`.
    ``gains``: ``(lambda, switching_gain, tau)``."""
    lambda_, switching_gain, tau = gains
    for i in range(theta.shape[0]):
        w = ratio_c * sin(alpha[i])
        if 1.0 - w * w < margin:
            valid[i] = False
            continue
        valid[i] = True
        theta_e, theta_e_dot, theta_e_ddot = equilibrium_terms(ratio_c, alpha[i], alpha_dot[i],
                                                               alpha_ddot[i])
        f = drift(model, theta[i], theta_dot[i], alpha[i])
        g = input_gain(model, theta[i])
        out = smc_law(theta[i], theta_dot[i], theta_e, theta_e_dot, theta_e_ddot, f, g, lambda_,
                      switching_gain, tau, width, torque_min, torque_max)
        torque[i] = out[0]
        torque_unsaturated[i] = out[1]
        equilibrium[i] = theta_e


sin = math.sin
equilibrium_terms = controller_model.equilibrium_terms
drift = controller_model.drift
input_gain = controller_model.input_gain
tsmc_law = tsmc.tsmc_law
smc_law = smc.smc_law
"""The python form of the loops above calls the scalar functions themselves."""


def _rebind(function: Callable, name: str, **bindings: Any) -> Callable:
    scope = dict(function.__globals__)
    scope.update(bindings)
    copy = types.FunctionType(function.__code__, scope, name, function.__defaults__,
                              function.__closure__)
    copy.__qualname__ = name
    return copy


_KERNELS: dict[str, Callable] | None = None


def kernels() -> dict[str, Callable]:
    """The compiled ``tsmc_runs`` and ``smc_runs`` (ImportError without numba)."""
    global _KERNELS  # a cache of compiled code, not state of a computation
    if _KERNELS is None:
        import numba

        jit = numba.njit(cache=True)
        helpers = {name: jit(_rebind(getattr(sliding, name), f"compiled_{name}"))
                   for name in ("sig", "sig_rate", "switch", "saturate", "robust_inverse")}
        model = {
            "drift": jit(_rebind(controller_model.drift, "compiled_drift")),
            "input_gain": jit(_rebind(controller_model.input_gain, "compiled_input_gain")),
            "equilibrium_terms": jit(_rebind(controller_model.equilibrium_terms,
                                             "compiled_equilibrium_terms")),
        }
        laws = {"tsmc_law": jit(_rebind(tsmc.tsmc_law, "compiled_tsmc_law", **helpers)),
                "smc_law": jit(_rebind(smc.smc_law, "compiled_smc_law", **helpers))}
        _KERNELS = {name: jit(_rebind(globals()[name], f"compiled_{name}", **model, **laws))
                    for name in ("tsmc_runs", "smc_runs")}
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
    ControllerConfig`): no position hold, the explicit discretization (the implicit one runs
    in the numpy vector form)."""
    return not config.position_hold.enabled and not config.discretization.implicit


CompiledOutput = namedtuple("CompiledOutput", ("torque", "torque_unsaturated", "equilibrium"))
"""What :meth:`CompiledController.update` returns: arrays over runs."""


class CompiledController:
    """The compiled law over ``runs`` runs, with the ``update(measurement)`` of the vector
    controllers (fields of the measurement: arrays over runs or floats); returns
    :data:`CompiledOutput`. ``python=True`` runs the same loops uncompiled (tests)."""

    def __init__(self, config: Any, runs: int, python: bool = False) -> None:
        if not supports(config):
            raise ValueError("the compiled batch law does not run position_hold")
        self.name = config.controller
        self._config = config
        self._runs = runs
        model = config.model
        self._model = model_constants(model)
        self._ratio_c = model.shell_radius / model.mass_centre_radius
        functions = ({"tsmc_runs": tsmc_runs, "smc_runs": smc_runs} if python else kernels())
        self._kernel = functions[f"{config.controller}_runs"]
        self._z = np.zeros(runs)
        self._fresh = True
        if config.controller == "tsmc":
            g = config.tsmc
            self._gains = (float(g.k), float(g.gamma), float(g.epsilon), g.p0 / g.q0,
                           float(g.alpha1), float(g.beta1), g.p1 / g.q1, float(g.delta),
                           float(g.mu), g.p2 / g.q2, float(g.tau), float(g.eta))
        else:
            g = config.smc
            self._gains = (float(g.lambda_), float(g.switching_gain), float(g.tau))

    def _array(self, value: Any) -> np.ndarray:
        return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float),
                                                    (self._runs,)))

    def update(self, measurement: Any) -> CompiledOutput:
        m = measurement
        theta, theta_dot, alpha, alpha_dot, alpha_ddot = (self._array(v) for v in (
            m.theta, m.theta_dot, m.alpha, m.alpha_dot, m.alpha_ddot))
        torque = np.empty(self._runs)
        unsaturated = np.empty(self._runs)
        equilibrium = np.empty(self._runs)
        valid = np.empty(self._runs, dtype=np.bool_)
        config = self._config
        limits = config.limits
        if self.name == "tsmc":
            self._kernel(self._z, self._fresh, theta, theta_dot, alpha, alpha_dot, alpha_ddot,
                         self._model, self._ratio_c, CLIMB_LIMIT_MARGIN, self._gains,
                         config.boundary_width, config.control_period, limits.torque_min,
                         limits.torque_max, torque, unsaturated, equilibrium, valid)
        else:
            self._kernel(theta, theta_dot, alpha, alpha_dot, alpha_ddot, self._model,
                         self._ratio_c, CLIMB_LIMIT_MARGIN, self._gains, config.boundary_width,
                         limits.torque_min, limits.torque_max, torque, unsaturated, equilibrium,
                         valid)
        if not valid.all():  # the scalar check raises with its message
            i = int(np.flatnonzero(~valid)[0])
            controller_model.equilibrium_reference(config.model, float(alpha[i]), 0.0, 0.0)
            raise ValueError(f"run {i}: slope at the climb limit of the controller's model")
        self._fresh = False
        return CompiledOutput(torque, unsaturated, equilibrium)
