"""``pdsr_plot --study BATCH.json``: a batch study's metrics against its swept parameter.

    pdsr_plot --study DIR/batch.json --out DIR [--parameter NAME] [--metric KEY ...]

Reads the ``batch.json`` of ``pdsr_offline --batch/--sweep`` and writes one PNG per metric,
``study_<metric>.png``: the metric against the swept parameter ``NAME`` (default: the first
``--sweep``), the median of the runs at each value with their p25-p75 and p5-p95 bands; with
several swept parameters, one line per combination of the others. A study without a sweep
(Monte Carlo only) gives a histogram per metric with its p5, p50 and p95. Runs without a
value (``null``, e.g. never settled) are left out and counted in the title.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pdsr_studies.metrics_table import METRIC_UNITS

BANDS = ((5, 95), (25, 75))
"""Percentile bands drawn around the median (outer first)."""
SKIPPED_METRICS = ("duration",)
"""Metrics that are the same for every run of a study (not drawn by default)."""


def metric_label(key: str) -> str:
    """Axis label of a metric: ``key [unit]``; a share says so; an unknown key stays bare."""
    unit = METRIC_UNITS.get(key)
    if unit is None:
        return key
    return f"{key} [{unit}]" if unit else f"{key} (share of samples)"


def parameter_label(name: str) -> str:
    """Axis label of a swept parameter: ``name [unit]`` from the parameter schema (bare when
    the schema gives no unit or does not know the name)."""
    try:
        from pdsr_common.parameter_registry import registered_schemas

        units = {spec.name: spec.unit for specs in registered_schemas().values()
                 for spec in specs}
    except Exception:  # no installed schemas (e.g. a bare checkout): no unit
        units = {}
    unit = units.get(name, "")
    return f"{name} [{unit}]" if unit else name


def runs_per_point(x: Sequence[float]) -> str:
    """How many runs each point of a line is: ``"16"``, or ``"15-16"`` if they differ."""
    counts = [list(x).count(value) for value in sorted(set(x))]
    low, high = min(counts), max(counts)
    return f"{low}" if low == high else f"{low}-{high}"


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2, no usage dump
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="pdsr_plot --study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--study", required=True, metavar="BATCH_JSON",
                        help="batch.json of pdsr_offline --batch/--sweep (or its directory)")
    parser.add_argument("--out", required=True, help="output directory (created)")
    parser.add_argument("--parameter", default=None, metavar="NAME",
                        help="swept parameter on the x axis (default: the first --sweep)")
    parser.add_argument("--metric", action="append", default=None, metavar="KEY",
                        help="metric to draw (repeat; default: every metric with a value)")
    return parser


def load_study(path: Path) -> dict[str, Any]:
    """The batch.json document (``path`` may be its directory); ValueError if it is not one."""
    if path.is_dir():
        path = path / "batch.json"
    try:
        document = json.loads(path.read_text())
    except OSError as error:
        raise ValueError(f"cannot read {path}: {error.strerror or error}") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is not JSON: {error}") from error
    if not isinstance(document, dict) or "per_run" not in document:
        raise ValueError(f"{path} is not a batch.json of pdsr_offline --batch")
    return document


def percentile_lines(x: Sequence[float], y: Sequence[float | None]
                     ) -> tuple[np.ndarray, dict[int, np.ndarray], int]:
    """Distinct ``x`` values (sorted) and, per percentile of ``BANDS`` and 50, the percentile
    of the ``y`` values at each (NaN where none); also the number of ``None`` values left out."""
    xs = np.array(sorted(set(x)), dtype=float)
    levels = sorted({50, *(q for band in BANDS for q in band)})
    lines = {q: np.full(xs.size, np.nan) for q in levels}
    missing = 0
    for k, value in enumerate(xs):
        at = [v for xi, v in zip(x, y, strict=True) if xi == value]
        present = [v for v in at if v is not None]
        missing += len(at) - len(present)
        if present:
            for q in levels:
                lines[q][k] = np.percentile(present, q)
    return xs, lines, missing


def make_study_figures(document: dict[str, Any], out: Path, parameter: str | None,
                       metrics: Sequence[str] | None) -> list[Path]:
    """Write the figures (see the module docstring); returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = document["per_run"]
    if not rows:
        raise ValueError("the study holds no finished run")
    known = list(rows[0]["metrics"])
    chosen = list(metrics) if metrics else [k for k in known if k not in SKIPPED_METRICS]
    for key in chosen:
        if key not in known:
            raise ValueError(f"unknown metric {key!r} (one of {', '.join(known)})")
    swept = [s["name"] for s in document.get("sweep", [])]
    if parameter is not None and parameter not in swept:
        raise ValueError(f"--parameter {parameter!r} was not swept in this study (swept: "
                         f"{', '.join(swept) or 'none'})")
    parameter = parameter or (swept[0] if swept else None)
    others = [name for name in swept if name != parameter]
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for key in chosen:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        values = [r["metrics"][key] for r in rows]
        if parameter is None:
            present = np.array([v for v in values if v is not None], dtype=float)
            if present.size:
                ax.hist(present, bins=min(50, max(5, present.size // 10)), color="C0")
                for q, style in ((5, ":"), (50, "-"), (95, ":")):
                    ax.axvline(np.percentile(present, q), color="k", linestyle=style,
                               label=f"p{q}")
                ax.legend()
            ax.set_xlabel(metric_label(key))
            ax.set_ylabel("runs")
            missing = len(values) - present.size
        else:
            missing = 0
            per_point: list[str] = []
            combos = sorted({tuple(r["sweep"][n] for n in others) for r in rows})
            for c, combo in enumerate(combos):
                members = [r for r in rows if tuple(r["sweep"][n] for n in others) == combo]
                x_values = [r["sweep"][parameter] for r in members]
                xs, lines, gone = percentile_lines(x_values, [r["metrics"][key] for r in members])
                per_point.append(runs_per_point(x_values))
                missing += gone
                color = f"C{c % 10}"
                label = ", ".join(f"{n} = {v:g}" for n, v in zip(others, combo, strict=True))
                for (low, high), alpha in zip(BANDS, (0.15, 0.3), strict=True):
                    ax.fill_between(xs, lines[low], lines[high], color=color, alpha=alpha,
                                    linewidth=0)
                ax.plot(xs, lines[50], color=color, marker="o", markersize=3,
                        label=label or "median")
            ax.set_xlabel(parameter_label(parameter))
            ax.set_ylabel(metric_label(key))
            counts = sorted(set(per_point))
            each = counts[0] if len(counts) == 1 else ", ".join(counts)
            ax.legend(title=f"median, p25-p75, p5-p95; each point {each} runs",
                      fontsize="small")
        title = key + (f" ({missing} runs without a value)" if missing else "")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        path = out / f"study_{key}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(path)
    return written


def main(args: Sequence[str]) -> int:
    options = build_parser().parse_args(list(args))
    try:
        document = load_study(Path(options.study))
        written = make_study_figures(document, Path(options.out), options.parameter,
                                     options.metric)
    except ValueError as error:
        print(f"pdsr_plot: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"pdsr_plot: error: cannot write to {options.out}: {error.strerror or error}",
              file=sys.stderr)
        return 1
    for path in written:
        print(path)
    return 0
