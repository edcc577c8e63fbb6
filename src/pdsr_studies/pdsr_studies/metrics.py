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
    accumulator = MetricsAccumulator(torque_min=0.0, torque_max=0.0, tolerances=(tolerance,))
    zeros = np.zeros(np.shape(t))
    accumulator.add_block(t, error, zeros, zeros)
    return accumulator.settling_times()[0][0]


def _or_none(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


class MetricsAccumulator:
    """The metrics of :func:`compute_metrics`, accumulated sample by sample (streaming).

    One accumulator follows ``runs`` runs at once (all sampled at the same times); its state
    is a few numbers per run, whatever the run's length, so a batch study needs no stored
    series. :func:`compute_metrics` feeds a stored series to it as one block: the definitions
    exist once, here. Samples go in with :meth:`add_sample` (buffered, ``block`` samples per
    numpy pass) or :meth:`add_block`; :meth:`results` gives one dict per run.

    Settling time online: a sample with ``|e| >= tol`` (or NaN) marks the run unsettled; the
    first sample after it that is inside the band records its time as the candidate. The
    candidate of the last sample is the settling time (none while unsettled).

    Args:
        runs: number of runs; per-run inputs are arrays of this length (None: scalars).
        torque_min, torque_max: the limits for ``saturated_fraction`` [N m].
        x0: start position [m] per run (or one for all) for ``final_position_offset``;
            None: the first sample's ``x``.
        block: samples buffered by :meth:`add_sample` before one numpy pass (memory
            ``4 * block * runs`` floats).
        tolerances: the settling bands [rad] of :meth:`settling_times` (default those of
            ``SETTLING_TOLERANCES``; :meth:`results` needs the default).
    """

    def __init__(self, runs: int | None = None, *, torque_min: float, torque_max: float,
                 x0: Any = None, block: int = 256,
                 tolerances: Sequence[float] | None = None) -> None:
        if torque_min > torque_max:
            raise ValueError("torque_min must not exceed torque_max")
        if block < 1:
            raise ValueError(f"block must be >= 1, got {block}")
        self._runs = runs
        shape = (1,) if runs is None else (runs,)
        self._torque_min = torque_min
        self._torque_max = torque_max
        self._tolerances = tuple(SETTLING_TOLERANCES.values() if tolerances is None
                                 else tolerances)
        self._x0 = None if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float),
                                                           shape).copy()
        self._count = 0
        self._t0 = math.nan
        self._t_last = math.nan
        # settling: candidate time (NaN while unsettled) per tolerance and run
        self._settle = np.full((len(self._tolerances), *shape), math.nan)
        self._rms_sum = np.zeros(shape)
        self._rms_count = 0
        self._steady_sum = np.zeros(shape)
        self._steady_max = np.full(shape, -math.inf)
        self._steady_count = 0
        self._steady_t_first = math.nan
        self._steady_t_last = math.nan
        self._variation = np.zeros(shape)
        self._steady_variation = np.zeros(shape)
        self._saturated = np.zeros(shape, dtype=np.int64)
        self._u_min = np.full(shape, math.inf)
        self._u_max = np.full(shape, -math.inf)
        self._u_last = np.zeros(shape)
        self._last_steady = False
        self._x_first: np.ndarray | None = None
        self._x_last: np.ndarray | None = None
        self._has_x = True
        self._block = block
        self._buffer = np.empty((4, block, *shape))
        self._buffer_t = np.empty(block)
        self._buffered = 0

    @property
    def samples(self) -> int:
        """Samples taken so far (including buffered ones)."""
        return self._count + self._buffered

    def add_sample(self, t: float, error: Any, torque: Any, torque_unsaturated: Any,
                   x: Any = None) -> None:
        """One sample at time ``t`` [s] (each value a float or an array over runs)."""
        if x is None:
            self._has_x = False
        i = self._buffered
        self._buffer_t[i] = t
        buffer = self._buffer
        buffer[0, i] = error
        buffer[1, i] = torque
        buffer[2, i] = torque_unsaturated
        buffer[3, i] = 0.0 if x is None else x
        self._buffered = i + 1
        if self._buffered == self._block:
            self._flush()

    def _flush(self) -> None:
        k = self._buffered
        if k:
            self._buffered = 0
            buffer = self._buffer
            self._add(self._buffer_t[:k], buffer[0, :k], buffer[1, :k], buffer[2, :k],
                      buffer[3, :k] if self._has_x else None)

    def add_block(self, t: Any, error: Any, torque: Any, torque_unsaturated: Any,
                  x: Any = None) -> None:
        """Samples at times ``t`` (1-D, increasing) [s]; the others shaped ``(len(t),)`` or
        ``(len(t), runs)``."""
        self._flush()
        t_arr = np.asarray(t, dtype=float)
        if t_arr.ndim != 1:
            raise ValueError("t must be one-dimensional")
        shape = (t_arr.size,) if self._runs is None else (t_arr.size, self._runs)
        arrays = []
        for name, values in (("error", error), ("torque", torque),
                             ("torque_unsaturated", torque_unsaturated), ("x", x)):
            if values is None:
                arrays.append(None)
                continue
            arr = np.asarray(values, dtype=float)
            if arr.shape != shape:
                raise ValueError(f"{name} has {arr.size} samples, t has {t_arr.size}"
                                 if self._runs is None else
                                 f"{name} has shape {arr.shape}, expected {shape}")
            arrays.append(arr.reshape(t_arr.size, -1))
        if x is None:
            self._has_x = False
        if t_arr.size:
            self._add(t_arr, *arrays)

    def _add(self, t: np.ndarray, e: np.ndarray, u: np.ndarray, v: np.ndarray,
             x: np.ndarray | None) -> None:
        """The update for a block of ``K`` samples (arrays ``(K, runs)``)."""
        k = t.size
        if self._count == 0:
            self._t0 = float(t[0])
            self._u_last = u[0].copy()
            self._last_steady = False
        elapsed = t - self._t0
        self._t_last = float(t[-1])
        magnitude = np.abs(e)
        for j, tolerance in enumerate(self._tolerances):
            outside = ~(magnitude < tolerance)
            any_outside = outside.any(axis=0)
            last = k - 1 - np.argmax(outside[::-1], axis=0)
            # inside after the last violation: the sample after it; no violation in the
            # block: the block's first sample if unsettled so far, else unchanged
            after = np.where(last + 1 < k, t[np.minimum(last + 1, k - 1)], math.nan)
            settle = self._settle[j]
            fresh = np.where(np.isnan(settle), t[0], settle)
            self._settle[j] = np.where(any_outside, after, fresh)
        rms = elapsed >= RMS_WINDOW_START
        if rms.any():
            e_rms = e[rms]
            self._rms_sum = self._rms_sum + np.sum(e_rms * e_rms, axis=0)
            self._rms_count += int(np.count_nonzero(rms))
        steady = elapsed >= STEADY_WINDOW_START
        du = np.abs(np.diff(u, axis=0, prepend=u[:1] if self._count == 0 else
                            self._u_last[np.newaxis]))
        self._variation = self._variation + np.sum(du, axis=0)
        if steady.any():
            e_steady = e[steady]
            self._steady_sum = self._steady_sum + np.sum(e_steady, axis=0)
            self._steady_max = np.maximum(self._steady_max, np.max(np.abs(e_steady), axis=0))
            self._steady_count += int(np.count_nonzero(steady))
            steady_t = t[steady]
            if math.isnan(self._steady_t_first):
                self._steady_t_first = float(steady_t[0])
            self._steady_t_last = float(steady_t[-1])
            # a pair (n-1, n) counts when both samples are in the window
            pair = steady & np.concatenate(([self._last_steady], steady[:-1]))
            self._steady_variation = self._steady_variation + np.sum(du[pair], axis=0)
        self._last_steady = bool(steady[-1])
        self._saturated = self._saturated + np.count_nonzero(
            (v < self._torque_min) | (v > self._torque_max), axis=0)
        self._u_min = np.minimum(self._u_min, np.min(u, axis=0))
        self._u_max = np.maximum(self._u_max, np.max(u, axis=0))
        self._u_last = u[-1].copy()
        if x is not None:
            if self._x_first is None:
                self._x_first = x[0].copy()
            self._x_last = x[-1].copy()
        self._count += k

    def settling_times(self) -> list[list[float | None]]:
        """Per tolerance, per run: the settling time [s] (None: unsettled at the end)."""
        self._flush()
        return [[None if math.isnan(value) else float(value) for value in row]
                for row in self._settle]

    def results(self) -> list[dict[str, float | None]]:
        """The metrics of each run (keys ``METRIC_KEYS``; ``None`` where undefined)."""
        self._flush()
        if self._count == 0:
            raise ValueError("metrics need at least one sample")
        runs = self._rms_sum.shape[0]
        span = (self._steady_t_last - self._steady_t_first if self._steady_count >= 2
                else 0.0)
        if self._tolerances != tuple(SETTLING_TOLERANCES.values()):
            raise ValueError("results() needs the default settling tolerances")
        settling = self.settling_times()
        out = []
        for i in range(runs):
            result: dict[str, float | None] = {}
            for j, key in enumerate(SETTLING_TOLERANCES):
                result[key] = settling[j][i]
            result["rms_error_after_1s"] = (
                float(np.sqrt(self._rms_sum[i] / self._rms_count)) if self._rms_count
                else None)
            if self._steady_count:
                result["max_abs_error_after_2s"] = float(self._steady_max[i])
                result["mean_error_after_2s"] = float(self._steady_sum[i] / self._steady_count)
            else:
                result["max_abs_error_after_2s"] = None
                result["mean_error_after_2s"] = None
            result["control_total_variation"] = float(self._variation[i])
            result["control_variation_rate_after_2s"] = (
                float(self._steady_variation[i]) / span if span > 0.0 else None)
            result["saturated_fraction"] = float(self._saturated[i] / self._count)
            result["u_min"] = float(self._u_min[i])
            result["u_max"] = float(self._u_max[i])
            if not self._has_x or self._x_last is None:
                result["final_position_offset"] = None
            else:
                start = self._x_first[i] if self._x0 is None else self._x0[i]
                result["final_position_offset"] = _or_none(float(self._x_last[i]) -
                                                           float(start))
            result["duration"] = float(self._t_last - self._t0)
            out.append({key: result[key] for key in METRIC_KEYS})
        return out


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

    The stored series goes through :class:`MetricsAccumulator` as one block.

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
    if t_arr.ndim != 1 or t_arr.size == 0:
        raise ValueError("metrics need at least one sample")
    if x is not None and len(x) == 0:
        x = None
    accumulator = MetricsAccumulator(torque_min=torque_min, torque_max=torque_max, x0=x0)
    accumulator.add_block(t_arr, error, torque, torque_unsaturated, x)
    return accumulator.results()[0]


def write_metrics(path: str | Path, metrics: Mapping[str, Any]) -> None:
    """Write ``metrics`` as JSON (``None`` -> ``null``; NaN is refused, not written)."""
    Path(path).write_text(json.dumps(dict(metrics), indent=2, allow_nan=False) + "\n")
