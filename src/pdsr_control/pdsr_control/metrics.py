"""Performance metrics of one run, on the control samples (plain Python + numpy, no ROS).

Used by the offline runner and the bag tools, so one run gives the same numbers everywhere.
Inputs are per control sample ``n``: time ``t_n`` [s], tracking error ``e_n = theta_n -
reference_n`` [rad], the saturated torque command ``u_n`` (what the controller sent) and the
unsaturated one ``v_n`` [N m], the position ``x_n`` [m].

Keys of :func:`compute_metrics` (JSON, exactly these names; ``None`` -> ``null``):

- ``settling_time_1e-2``, ``settling_time_1e-3``: the first ``t_n`` such that ``|e_m| < tol``
  for every ``m >= n`` (strict). ``None`` if the last sample violates it.
- ``rms_error_after_1s``: ``sqrt(mean(e_n^2))`` over samples with ``t_n >= t_0 + 1 s``.
- ``max_abs_error_after_2s``: ``max |e_n|`` over ``t_n >= t_0 + 2 s``.
- ``mean_error_after_2s``: signed ``mean(e_n)`` over ``t_n >= t_0 + 2 s`` (a bias).
- ``control_total_variation``: ``sum_{n>=1} |u_n - u_{n-1}|`` over the whole run [N m],
  ``u`` = saturated command.
- ``control_variation_rate_after_2s``: the same sum over consecutive pairs with both samples at
  ``t >= t_0 + 2 s``, divided by that window's span ``t_last - t_first`` [N m/s] (a chattering
  measure independent of the run length).
- ``saturated_fraction``: share of samples with ``v_n < torque_min`` or ``v_n > torque_max``
  (strictly outside the limits).
- ``u_min``, ``u_max``: extremes of the saturated command ``u`` [N m].
- ``final_position_offset``: ``x(T) - x0`` [m] (last sample); ``None`` without positions.
- ``duration``: ``t_last - t_0`` [s].

Windows that hold no sample give ``None``. Times are relative to the first sample ``t_0``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

SETTLING_TOLERANCES = {"settling_time_1e-2": 1e-2, "settling_time_1e-3": 1e-3}
"""Key -> tolerance on ``|e|`` [rad]."""
RMS_WINDOW_START = 1.0
"""[s] after the first sample."""
STEADY_WINDOW_START = 2.0
"""[s] after the first sample, for the max/mean error and the control variation rate."""

METRIC_KEYS = (
    "settling_time_1e-2",
    "settling_time_1e-3",
    "rms_error_after_1s",
    "max_abs_error_after_2s",
    "mean_error_after_2s",
    "control_total_variation",
    "control_variation_rate_after_2s",
    "saturated_fraction",
    "u_min",
    "u_max",
    "final_position_offset",
    "duration",
)


def settling_time(t: np.ndarray, error: np.ndarray, tolerance: float) -> float | None:
    """First ``t_n`` after which ``|e| < tolerance`` up to the end; None if the last violates."""
    outside = np.flatnonzero(~(np.abs(error) < tolerance))
    if outside.size == 0:
        return float(t[0])
    last = int(outside[-1])
    if last == t.size - 1:
        return None
    return float(t[last + 1])


def _or_none(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def compute_metrics(
    t: Sequence[float],
    error: Sequence[float],
    torque: Sequence[float],
    torque_unsaturated: Sequence[float],
    x: Sequence[float] | None,
    x0: float | None,
    torque_min: float,
    torque_max: float,
) -> dict[str, float | None]:
    """All metrics of one run (see the module docstring for the exact definitions).

    Args:
        t: sample times [s], increasing.
        error: ``theta - reference`` per sample [rad].
        torque: saturated torque command per sample [N m].
        torque_unsaturated: the law's output before saturation per sample [N m].
        x: position along the plane per sample [m], or None.
        x0: start position [m] for ``final_position_offset`` (None: ``x[0]``).
        torque_min, torque_max: the limits for ``saturated_fraction`` [N m].
    """
    t_arr = np.asarray(t, dtype=float)
    e_arr = np.asarray(error, dtype=float)
    u_arr = np.asarray(torque, dtype=float)
    v_arr = np.asarray(torque_unsaturated, dtype=float)
    if t_arr.ndim != 1 or t_arr.size == 0:
        raise ValueError("metrics need at least one sample")
    for name, arr in (("error", e_arr), ("torque", u_arr), ("torque_unsaturated", v_arr)):
        if arr.shape != t_arr.shape:
            raise ValueError(f"{name} has {arr.size} samples, t has {t_arr.size}")
    if torque_min > torque_max:
        raise ValueError("torque_min must not exceed torque_max")

    elapsed = t_arr - t_arr[0]
    result: dict[str, float | None] = {}
    for key, tolerance in SETTLING_TOLERANCES.items():
        result[key] = settling_time(t_arr, e_arr, tolerance)

    after_rms = elapsed >= RMS_WINDOW_START
    result["rms_error_after_1s"] = (
        float(np.sqrt(np.mean(e_arr[after_rms] ** 2))) if after_rms.any() else None
    )
    steady = elapsed >= STEADY_WINDOW_START
    if steady.any():
        result["max_abs_error_after_2s"] = float(np.max(np.abs(e_arr[steady])))
        result["mean_error_after_2s"] = float(np.mean(e_arr[steady]))
    else:
        result["max_abs_error_after_2s"] = None
        result["mean_error_after_2s"] = None

    result["control_total_variation"] = float(np.sum(np.abs(np.diff(u_arr))))
    u_steady = u_arr[steady]
    t_steady = t_arr[steady]
    span = float(t_steady[-1] - t_steady[0]) if t_steady.size >= 2 else 0.0
    result["control_variation_rate_after_2s"] = (
        float(np.sum(np.abs(np.diff(u_steady)))) / span if span > 0.0 else None
    )
    result["saturated_fraction"] = float(np.mean((v_arr < torque_min) | (v_arr > torque_max)))
    result["u_min"] = float(np.min(u_arr))
    result["u_max"] = float(np.max(u_arr))
    if x is None or len(x) == 0:
        result["final_position_offset"] = None
    else:
        x_arr = np.asarray(x, dtype=float)
        start = float(x_arr[0]) if x0 is None else float(x0)
        result["final_position_offset"] = _or_none(float(x_arr[-1]) - start)
    result["duration"] = float(elapsed[-1])
    return {key: result[key] for key in METRIC_KEYS}


def write_metrics(path: str | Path, metrics: Mapping[str, Any]) -> None:
    """Write ``metrics`` as JSON (``None`` -> ``null``; NaN is refused, not written)."""
    Path(path).write_text(json.dumps(dict(metrics), indent=2, allow_nan=False) + "\n")
