"""A realtime run's timing summary, written by the driver at its end, and the health gate.

ROS-free. The driver (plant_node, or a robot driver on
:class:`pdsr_driver.driver_node.DriverNode`) writes :class:`RunSummary` as JSON to
``plant.summary_path`` when a realtime run reaches its end. The
gate (:func:`degraded_reasons`) calls a run **degraded** when more than ``max_late_percent`` of
its steps were late, the watchdog tripped after the first command (the trip before it, while
the controller starts, is expected), or periods were skipped. ``scripts/run_scenario.sh`` runs

    python3 -m pdsr_driver.run_summary SUMMARY.json [--max-late PCT] [--metrics metrics.json]

which prints the summary, adds it to metrics.json (key ``realtime``) and exits
:data:`EXIT_DEGRADED` (3, "completed, degraded") or 0; 1 for a missing or malformed file (one
line naming it). Definitions of late, round trip and skipped: docs/driver-contract.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Mapping, Sequence
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any

DEFAULT_MAX_LATE_PERCENT = 2.0
"""Largest share of late steps [%] of a healthy realtime run."""
EXIT_HEALTHY = 0
EXIT_ERROR = 1
EXIT_DEGRADED = 3
"""Exit code of a run that completed (bag, metrics and figures written) but was degraded."""
METRICS_KEY = "realtime"
"""Key of the summary in metrics.json."""


@dataclass(frozen=True)
class RunSummary:
    """Timing of one realtime run (counts over the whole run; times in ms; NaN: none)."""

    steps: int
    control_rate_hz: float
    achieved_rate_hz: float
    late_commands: int
    watchdog_trips: int
    watchdog_trips_after_first_command: int
    skipped_periods: int
    answered: int
    round_trip_p50_ms: float
    round_trip_p99_ms: float
    round_trip_max_ms: float
    states_published: int = 0
    """States the driver published (seq 0 .. states_published - 1): what a whole recording of
    the run holds (pdsr_bag.stream_check); 0 in a summary written before it was counted."""

    @property
    def late_percent(self) -> float:
        """Late steps as a share of all steps [%] (0 for a run without steps)."""
        return 100.0 * self.late_commands / self.steps if self.steps > 0 else 0.0


def _json_number(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def summary_mapping(summary: RunSummary) -> dict[str, Any]:
    """The summary as a JSON-ready mapping (NaN as null), with ``late_percent``."""
    data = {key: _json_number(value) for key, value in asdict(summary).items()}
    data["late_percent"] = summary.late_percent
    return data


def write_summary(summary: RunSummary, path: str | os.PathLike[str]) -> None:
    """Write the summary to ``path`` (whole or not at all: through a temporary file)."""
    target = Path(path)
    temporary = target.with_name(target.name + ".tmp")
    temporary.write_text(json.dumps(summary_mapping(summary), indent=2) + "\n")
    temporary.replace(target)


def from_mapping(data: Mapping[str, Any]) -> RunSummary:
    """Build from a mapping as :func:`summary_mapping` makes; ``ValueError`` naming a missing
    or ill-typed field."""
    values: dict[str, Any] = {}
    for field in fields(RunSummary):
        if field.name not in data and field.default is not MISSING:
            continue  # a field added later: an older summary keeps its default
        if field.name not in data:
            raise ValueError(f"field '{field.name}' missing")
        value = data[field.name]
        if field.type == "int":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ValueError(f"field '{field.name}' must be an integer >= 0, got {value!r}")
        elif value is None:
            value = math.nan
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"field '{field.name}' must be a number, got {value!r}")
        values[field.name] = value if field.type == "int" else float(value)
    return RunSummary(**values)


def read_summary(path: str | os.PathLike[str]) -> RunSummary:
    """Read a summary file; ``ValueError`` (one line naming the file) if missing or malformed."""
    try:
        data = json.loads(Path(path).read_text())
        if not isinstance(data, dict):
            raise ValueError("not a JSON object")
        return from_mapping(data)
    except (OSError, ValueError) as error:
        raise ValueError(f"realtime summary {path}: {error}") from None


def degraded_reasons(summary: RunSummary, max_late_percent: float = DEFAULT_MAX_LATE_PERCENT
                     ) -> list[str]:
    """Why the run is degraded (empty: healthy): late share above ``max_late_percent``, a
    watchdog trip after the first command, skipped periods."""
    reasons = []
    if summary.late_percent > max_late_percent:
        reasons.append(f"late {summary.late_percent:.2f} % of the steps "
                       f"({summary.late_commands} of {summary.steps}) > {max_late_percent:g} %")
    if summary.watchdog_trips_after_first_command > 0:
        reasons.append(f"{summary.watchdog_trips_after_first_command} watchdog trip(s) after "
                       "the first command")
    if summary.skipped_periods > 0:
        reasons.append(f"{summary.skipped_periods} skipped period(s)")
    return reasons


def summary_line(summary: RunSummary) -> str:
    """One line: late share, watchdog trips after the first command, round trips, skipped."""
    return (f"late {summary.late_percent:.2f} % ({summary.late_commands} of {summary.steps} "
            f"steps), watchdog trips after the first command: "
            f"{summary.watchdog_trips_after_first_command}, round trip p50/p99/max "
            f"{summary.round_trip_p50_ms:.3f}/{summary.round_trip_p99_ms:.3f}/"
            f"{summary.round_trip_max_ms:.3f} ms, skipped periods: {summary.skipped_periods}, "
            f"achieved {summary.achieved_rate_hz:.1f} of {summary.control_rate_hz:g} Hz")


def add_to_metrics(metrics_path: Path, summary: RunSummary, reasons: Sequence[str],
                   max_late_percent: float) -> None:
    """Add the summary and the gate's verdict to a metrics.json under :data:`METRICS_KEY`."""
    metrics = json.loads(metrics_path.read_text()) if metrics_path.exists() else {}
    metrics[METRICS_KEY] = {**summary_mapping(summary), "max_late_percent": max_late_percent,
                            "degraded": bool(reasons), "degraded_reasons": list(reasons)}
    metrics_path.write_text(json.dumps(metrics, indent=2) + "\n")


def main(argv: Sequence[str] | None = None) -> int:
    """The gate's command line (module docstring); returns the exit code."""
    parser = argparse.ArgumentParser(prog="python3 -m pdsr_driver.run_summary",
                                     description="the health gate of a realtime run")
    parser.add_argument("summary", help="the JSON file the driver wrote (plant.summary_path)")
    parser.add_argument("--max-late", type=float, default=DEFAULT_MAX_LATE_PERCENT,
                        help="largest healthy share of late steps [%%] (default %(default)g)")
    parser.add_argument("--metrics", help="metrics.json to add the summary to (key realtime)")
    options = parser.parse_args(argv)
    if not (math.isfinite(options.max_late) and options.max_late >= 0.0):
        print(f"run_summary: --max-late must be a percentage >= 0, got {options.max_late}",
              file=sys.stderr)
        return EXIT_ERROR
    try:
        summary = read_summary(options.summary)
    except ValueError as error:
        print(f"run_summary: {error}", file=sys.stderr)
        return EXIT_ERROR
    reasons = degraded_reasons(summary, options.max_late)
    if options.metrics:
        add_to_metrics(Path(options.metrics), summary, reasons, options.max_late)
    print(f"[run] realtime: {summary_line(summary)}")
    if reasons:
        print(f"[run] completed, degraded: {'; '.join(reasons)}", file=sys.stderr)
        return EXIT_DEGRADED
    return EXIT_HEALTHY


if __name__ == "__main__":
    sys.exit(main())
