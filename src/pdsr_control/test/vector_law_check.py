"""Test helper: the vector law (many runs at once) against one scalar law per run."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pytest
from pdsr_control.controller_base import Measurement
from pdsr_control.controllers import make_controller
from pdsr_control.parameters import ControllerConfig
from pdsr_control.vector import make_vector_controller

TOLERANCE = 1e-9
"""Relative and absolute tolerance of a vector output against the scalar one."""


def random_samples(seed: int, theta_e: float, alpha: float, runs: int = 4, samples: int = 60
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Seeded (theta [rad], theta_dot [rad/s], applied torque [N m]), each (samples, runs),
    wandering around ``theta_e``, and a different slope per run (alpha [rad], (runs,))."""
    rng = np.random.default_rng(seed)
    theta = theta_e + np.cumsum(rng.normal(0.0, 2e-3, (samples, runs)), axis=0)
    theta_dot = rng.normal(0.0, 0.3, (samples, runs))
    applied = rng.uniform(-1.0, 1.5, (samples, runs))
    return theta, theta_dot, applied, alpha + 0.01 * np.arange(runs)


def assert_vector_law_equals_scalar_laws(
    config: ControllerConfig, theta: np.ndarray, theta_dot: np.ndarray, applied: np.ndarray,
    alpha: np.ndarray, fields: Sequence[str], stamps: Iterable[int] | None = None,
) -> None:
    """Feed sample n (of ``stamps``, default all) to the vector law and to run i's scalar law;
    every output of ``fields`` and the prediction's validity must agree run by run."""
    samples, runs = theta.shape
    vector_controller = make_vector_controller(config)
    scalar_controllers = [make_controller(config) for _ in range(runs)]
    for n in range(samples) if stamps is None else stamps:
        t = n * config.control_period
        got = vector_controller.update(Measurement(t, theta[n], theta_dot[n], alpha,
                                                   applied_torque=applied[n]))
        for i, scalar in enumerate(scalar_controllers):
            expected = scalar.update(Measurement(t, float(theta[n, i]), float(theta_dot[n, i]),
                                                 float(alpha[i]),
                                                 applied_torque=float(applied[n, i])))
            for name in fields:
                value = np.broadcast_to(getattr(got, name), (runs,))[i]
                assert value == pytest.approx(getattr(expected, name), rel=TOLERANCE,
                                              abs=TOLERANCE), (name, n, i)
            valid = np.broadcast_to(got.disturbance_prediction_valid, (runs,))[i]
            assert bool(valid) == expected.disturbance_prediction_valid, (n, i)
