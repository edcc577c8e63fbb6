"""The metrics of a run (:mod:`pdsr_studies.metrics`) as a short text table, with their units
(ROS-free; printed by pdsr_offline, the units also label the study figures)."""

from __future__ import annotations

from collections.abc import Mapping

METRIC_UNITS = {
    "settling_time_1e-2": "s", "settling_time_1e-3": "s", "rms_error_after_1s": "rad",
    "max_abs_error_after_2s": "rad", "mean_error_after_2s": "rad",
    "control_total_variation": "N m", "control_variation_rate_after_2s": "N m/s",
    "saturated_fraction": "", "u_min": "N m", "u_max": "N m", "final_position_offset": "m",
    "duration": "s",
}
"""Units of the metrics of :mod:`pdsr_studies.metrics` (its docstring; "" for a share)."""
NO_VALUE = "-"
"""What the table shows for a metric without a value (``None``, e.g. never settled)."""


def format_value(value: float | None) -> str:
    """A metric's value with 6 significant digits; :data:`NO_VALUE` for ``None``."""
    return NO_VALUE if value is None else f"{value:.6g}"


def format_metrics_table(metrics: Mapping[str, float | None]) -> str:
    """``metric  value  unit`` lines under a header, in the order of ``metrics``; no trailing
    newline."""
    rows = [("metric", "value", "unit")] + [
        (key, format_value(value), METRIC_UNITS.get(key, "")) for key, value in metrics.items()]
    name_width = max(len(row[0]) for row in rows)
    value_width = max(len(row[1]) for row in rows)
    return "\n".join(f"{name:<{name_width}}  {value:>{value_width}}  {unit}".rstrip()
                     for name, value, unit in rows)
