"""pdsr_plot: paper-style figures and metrics.json from one or more recorded runs.

    pdsr_plot BAG [BAG ...] [--labels L ...] --out DIR [--limits LOW HIGH]
              [--zoom START] [--zoom-width S] [--strict]

BAG is a rosbag2 directory or a bare .mcap. Samples are joined on the plant's sequence number
(``PlantState.seq == TorqueCommand.state_seq == ControllerState.state_seq``). When the bag has
``plant_truth`` (the simulator's true state, published with the sensor model on), the figures
and metrics use it and ``output.png`` also shows the theta that ``plant_state`` reported;
without it (a perfect sensor, a real robot) ``plant_state`` is taken as the truth. Figures (one
column per bag, side by side): ``output.png`` (theta and the desired output),
``tracking_error.png``, ``control_input.png`` (with the torque limits), ``disturbance.png``
(estimated vs reconstructed compound disturbance), ``position.png`` and ``control_zoom.png``.
``metrics.json`` comes from :mod:`pdsr_studies.metrics`: the metrics object itself for one bag,
``{label: metrics}`` for several.

``pdsr_plot --study DIR/batch.json --out DIR [--parameter NAME] [--metric KEY ...]`` draws a
batch study instead (:mod:`pdsr_studies.study_plot`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pdsr_bag.bag_io import BagError, BagReader, print_warnings

DEFAULT_LIMITS = (-1.0, 1.5)
PLANT = "pdsr_msgs/msg/PlantState"
COMMAND = "pdsr_msgs/msg/TorqueCommand"
CONTROLLER = "pdsr_msgs/msg/ControllerState"
TRUTH_TOPIC = "plant_truth"
"""Last name part of the topic with the true state (same type as plant_state)."""
TRANSIENT_S = 0.5
"""Start-up time left out of the disturbance figure's y range [s]."""
ERROR_LATE_S = 1.0
"""The tracking-error figure's scale and its log panel follow the run from this long after its
start [s] (the window of the metrics' rms_error_after_1s; at most half the run): the start
transient, often 100x larger, would flatten the rest."""
ERROR_MARGIN = 0.15
"""Share of the late error's span added above and below it on the tracking-error axis."""
MIN_ERROR_SPAN = 1e-9
"""Smallest y span of the tracking-error axis [rad] (an error that is 0 throughout)."""
LOG_FLOOR = 1e-12
"""|e| below this is drawn at it on the log axis [rad]."""
LIMIT_KEYS = (("actuator.torque_min", "actuator.torque_max"),
              ("output.torque_min", "output.torque_max"))
FIGURES = ("output", "tracking_error", "control_input", "disturbance", "position",
           "control_zoom")
ENVELOPE_BINS = 600
"""Time bins of the full-horizon control figure's min/max band (one per ~1.5 px column)."""
MIN_SAMPLES_PER_BIN = 20
"""Fewer bins for short runs: a band needs several samples per bin."""
LIMIT_MARGIN = 0.15
"""Space around the torque limits (or the data) in the control figures, as a share of the span."""
FAR_LIMITS_FACTOR = 10.0
"""Torque limits beyond this many times the command's extent are left out of the control
axes (:func:`limits_are_far`)."""
MIN_TORQUE_SPAN = 1e-6
"""Smallest y span of a control axis [N m] (a constant command still gets an axis)."""
OBSERVERLESS_CONTROLLERS = ("smc",)
"""Controllers without a disturbance observer: no D_hat curves for them."""


class _ArgumentParser(argparse.ArgumentParser):
    def error(self, message: str) -> None:
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        sys.exit(2)


@dataclass
class Run:
    """One run's control samples, joined on seq."""

    label: str
    seq: np.ndarray
    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    x: np.ndarray
    applied_torque: np.ndarray
    reference: np.ndarray
    equilibrium: np.ndarray
    torque: np.ndarray
    torque_unsaturated: np.ndarray
    disturbance_estimate: np.ndarray
    drift: np.ndarray
    input_gain: np.ndarray
    virtual_control: np.ndarray
    controller: str
    limits: tuple[float, float]
    limits_source: str
    truncated: bool
    theta_measured: np.ndarray | None = None
    """theta as plant_state reported it, when the bag also has plant_truth (else None)."""
    applied_state_seq: np.ndarray | None = None
    """``PlantState.applied_state_seq`` per sample (-1: the safe torque or none); None when
    the bag predates the field."""

    def loop_delay(self) -> np.ndarray:
        """Per sample ``n`` whose period applied a command: ``n - 1 - applied_state_seq``,
        the whole periods between the state a command answered and the period it acted in
        (0: the next period, the lockstep handshake). Empty without the field."""
        if self.applied_state_seq is None:
            return np.empty(0, dtype=np.int64)
        applied = self.applied_state_seq
        return (self.seq - 1 - applied)[applied >= 0]

    @property
    def error(self) -> np.ndarray:
        """Tracking error theta - reference (the figure)."""
        return self.theta - self.reference

    @property
    def equilibrium_error(self) -> np.ndarray:
        """theta - theta_e(alpha) (the metrics' e_n; equals ``error`` without position hold)."""
        return self.theta - self.equilibrium

    def disturbance_reconstructed(self, kind: str = "compound") -> tuple[np.ndarray, np.ndarray]:
        """(t_n, value_n) reconstructed from the measured acceleration
        ``a_n = (theta_dot_{n+1} - theta_dot_n) / Ts`` and the controller model's ``f_n, g_n``:

        - ``"compound"``: ``D_n = a_n - f_n - v_r,n``, the paper's compound disturbance (eq 22:
          ``theta_ddot = f + v_r + D``), which the observer's ``D_hat`` estimates;
        - ``"external"``: ``d_n = a_n - f_n - g_n u_n`` with ``u_n`` the torque applied over
          ``[t_n, t_{n+1}]`` (``PlantState_{n+1}.applied_torque``): the external disturbance as
          the controller's model sees it (saturation and the robust inverse removed).

        Only consecutive seqs are used."""
        if self.seq.size < 2:
            return np.empty(0), np.empty(0)
        consecutive = np.diff(self.seq) == 1
        dt = np.diff(self.t)
        ok = consecutive & (dt > 0)
        accel = np.diff(self.theta_dot)[ok] / dt[ok]
        index = np.nonzero(ok)[0]
        applied = self.applied_torque[index + 1]
        if kind == "compound":
            value = accel - self.drift[index] - self.virtual_control[index]
        elif kind == "external":
            value = accel - self.drift[index] - self.input_gain[index] * applied
        else:
            raise ValueError(f"unknown disturbance kind {kind!r}")
        return self.t[index], value


def _limits_from_bag(reader: BagReader) -> tuple[tuple[float, float], str] | None:
    raw = reader.custom_data.get("pdsr_bag.parameters")
    if not raw:
        return None
    try:
        parameters = json.loads(raw)
    except ValueError:
        return None
    for low_key, high_key in LIMIT_KEYS:
        if low_key in parameters and high_key in parameters:
            try:
                return (float(parameters[low_key]), float(parameters[high_key])), "bag parameters"
            except (TypeError, ValueError):
                continue
    return None


def load_run(path: str, label: str, limits: tuple[float, float] | None, strict: bool) -> Run:
    reader = BagReader(path, allow_truncated=not strict)
    plants: dict[int, object] = {}
    truths: dict[int, object] = {}
    commands: dict[int, object] = {}
    controls: dict[int, object] = {}
    for item in reader.messages():
        if item.msgtype == PLANT:
            by_seq = truths if item.topic.rsplit("/", 1)[-1] == TRUTH_TOPIC else plants
            by_seq[int(item.message.seq)] = item.message
        elif item.msgtype == COMMAND:
            commands[int(item.message.state_seq)] = item.message
        elif item.msgtype == CONTROLLER:
            controls[int(item.message.state_seq)] = item.message
    print_warnings(reader, "pdsr_plot")  # damaged chunks, undecodable messages: skipped
    if strict and (reader.problems or reader.undecodable):
        raise BagError(f"{path}: {len(reader.problems)} integrity problems and "
                       f"{sum(reader.undecodable.values())} undecodable messages (--strict)")
    if reader.truncated:
        print(f"pdsr_plot: warning: {path} is truncated (recording did not close); "
              "using its complete part", file=sys.stderr)
    missing = [name for name, got in (("PlantState", plants), ("TorqueCommand", commands),
                                      ("ControllerState", controls)) if not got]
    if missing:
        raise BagError(f"{path}: no {', '.join(missing)} messages (not a pdsr run)")
    seqs = set(plants) & set(commands) & set(controls)
    if truths:
        seqs &= set(truths)
    seqs = sorted(seqs)
    if len(seqs) < 2:
        raise BagError(f"{path}: fewer than two samples with PlantState, TorqueCommand and "
                       "ControllerState of the same seq")
    if limits is not None:
        chosen, source = limits, "--limits"
    else:
        chosen, source = _limits_from_bag(reader) or (DEFAULT_LIMITS, "default")
    measured = [plants[s] for s in seqs]
    p = [truths[s] for s in seqs] if truths else measured
    c = [commands[s] for s in seqs]
    k = [controls[s] for s in seqs]

    def arr(values) -> np.ndarray:
        return np.asarray(list(values), dtype=float)

    return Run(
        label=label,
        seq=np.asarray(seqs, dtype=np.int64),
        t=arr(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in p),
        theta=arr(m.theta for m in p),
        theta_dot=arr(m.theta_dot for m in p),
        x=arr(m.x for m in p),
        applied_torque=arr(m.applied_torque for m in p),
        reference=arr(m.reference for m in k),
        # ControllerState.equilibrium (theta_e) is newer than some bags: fall back to reference.
        equilibrium=arr(getattr(m, "equilibrium", m.reference) for m in k),
        torque=arr(m.torque for m in c),
        torque_unsaturated=arr(m.torque_unsaturated for m in c),
        disturbance_estimate=arr(m.disturbance_estimate for m in k),
        drift=arr(m.drift for m in k),
        input_gain=arr(m.input_gain for m in k),
        virtual_control=arr(m.virtual_control for m in k),
        controller=str(k[0].controller),
        limits=(float(chosen[0]), float(chosen[1])),
        limits_source=source,
        truncated=reader.truncated,
        theta_measured=arr(m.theta for m in measured) if truths else None,
        applied_state_seq=(np.asarray([m.applied_state_seq for m in p], dtype=np.int64)
                           if hasattr(p[0], "applied_state_seq") else None),
    )


def loop_delay_summary(run: Run) -> str | None:
    """One line on which commands acted when (``PlantState.applied_state_seq``), or None when
    the bag predates the field or every command acted in the period after its state."""
    if run.applied_state_seq is None:
        return None
    delay = run.loop_delay()
    periods = max(run.seq.size - 1, 1)
    safe = int(np.count_nonzero(run.applied_state_seq[1:] < 0))
    if safe == 0 and not np.any(delay):
        return None
    text = (f"loop delay p50/max {np.median(delay):g}/{delay.max()} periods"
            if delay.size else "no command acted")
    return f"{run.label}: {text}, safe torque in {safe} of {periods} periods"


def run_metrics(run: Run) -> dict:
    from pdsr_studies.metrics import compute_metrics

    return compute_metrics(
        run.t, run.equilibrium_error, run.torque, run.torque_unsaturated, run.x, None,
        run.limits[0], run.limits[1],
    )


def run_title(label: str, controller: str) -> str:
    """A column's title: the run's label (scenario) and its controller, unless the label names it
    already (``variable_slope``, ``tsmc`` -> ``variable_slope: TSMC``; ``TSMC`` stays ``TSMC``)."""
    if not controller or controller.lower() in label.lower():
        return label
    return f"{label}: {controller.upper()}"


def default_label(bag: str) -> str:
    """A bag's label without --labels: its folder name, or its parent's for run_scenario.sh's
    ``DIR/bag`` layout (every such bag is called ``bag``)."""
    path = Path(bag.rstrip("/"))
    if path.name == "bag" and path.parent.name:
        return path.parent.name
    return path.stem if path.suffix == ".mcap" else path.name


def envelope(t: np.ndarray, y: np.ndarray, bins: int) -> tuple[np.ndarray, ...]:
    """``(t_mid, y_min, y_max, y_mean)`` of ``y`` over ``bins`` equal time bins (empty bins left
    out): a chattering signal drawn as a band instead of a solid block of lines."""
    if t.size == 0:
        return (np.empty(0),) * 4
    edges = np.linspace(float(t[0]), float(t[-1]), bins + 1)
    index = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, bins - 1)
    counts = np.bincount(index, minlength=bins)
    lows = np.full(bins, np.inf)
    highs = np.full(bins, -np.inf)
    np.minimum.at(lows, index, y)
    np.maximum.at(highs, index, y)
    means = np.bincount(index, weights=y, minlength=bins) / np.maximum(counts, 1)
    filled = counts > 0
    mids = 0.5 * (edges[:-1] + edges[1:])
    return mids[filled], lows[filled], highs[filled], means[filled]


def control_range(runs: list[Run], pin_to_limits: bool) -> tuple[float, float]:
    """Shared y range of the control figures [N m]: the torque limits with a margin (when
    ``pin_to_limits`` and the limits are not far beyond the command, see
    :func:`limits_are_far`), else the command's own range with a margin."""
    low = min(float(np.min(run.torque)) for run in runs)
    high = max(float(np.max(run.torque)) for run in runs)
    if pin_to_limits and not any(limits_are_far(run) for run in runs):
        low = min([low] + [run.limits[0] for run in runs])
        high = max([high] + [run.limits[1] for run in runs])
    span = max(high - low, MIN_TORQUE_SPAN)
    return low - LIMIT_MARGIN * span, high + LIMIT_MARGIN * span


def limits_are_far(run: Run) -> bool:
    """Whether the run's torque limits lie so far beyond its command that an axis spanning them
    would flatten it: the larger limit magnitude exceeds ``FAR_LIMITS_FACTOR`` times the
    command's extent (its largest magnitude or its span, whichever is larger). The
    no-saturation scenario's 1e6 N m limits around a 13.5 N m command are far; the paper's
    [-1, 1.5] N m around a smooth SMC command of 0.2-1.3 N m (or a constant 0.7 N m) are not.
    A command that is 0 throughout has nothing to flatten: its limits are never far."""
    extent = max(float(np.max(np.abs(run.torque))),
                 float(np.max(run.torque) - np.min(run.torque)))
    reach = max(abs(run.limits[0]), abs(run.limits[1]))
    return extent > 0.0 and reach > FAR_LIMITS_FACTOR * extent


def _columns(runs: list[Run], title: str, ylabel: str, height: float = 3.2):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(runs), figsize=(max(8.0, 5.6 * len(runs)), height), sharey=True,
                             squeeze=False, layout="constrained")
    fig.suptitle(title, fontsize=10 if "\n" in title else 12)
    for ax, run in zip(axes[0], runs, strict=True):
        ax.set_title(run_title(run.label, run.controller)
                     + (" (truncated bag)" if run.truncated else ""))
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    return fig, axes[0]


def make_figures(runs: list[Run], out: Path, zoom_start: float | None, zoom_width: float) -> list:
    """Draw every figure of :data:`FIGURES` for ``runs`` (one column each) into ``out``; returns
    the paths written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    builders = {
        "output": output_figure,
        "tracking_error": tracking_error_figure,
        "control_input": control_input_figure,
        "disturbance": disturbance_figure,
        "position": position_figure,
        "control_zoom": lambda r: control_zoom_figure(r, zoom_start, zoom_width),
    }
    written = []
    for name in FIGURES:
        fig = builders[name](runs)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def output_figure(runs: list[Run]):
    """theta (and, with plant_truth, the reported theta) against the desired output."""
    fig, axes = _columns(runs, "Output theta and desired output theta_e", "angle [rad]")
    for ax, run in zip(axes, runs, strict=True):
        if run.theta_measured is not None:
            ax.plot(run.t, run.theta_measured, ".", ms=1.5, color="tab:gray", alpha=0.5,
                    label="theta reported by the sensors")
        ax.plot(run.t, run.theta, label="theta (output)", lw=1.2)
        ax.plot(run.t, run.reference, "--", label="desired output", lw=1.2)
        if np.max(np.abs(run.equilibrium - run.reference)) > 1e-9:
            ax.plot(run.t, run.equilibrium, ":", label="theta_e(alpha)", lw=1.0)
        ax.legend(loc="best", fontsize=8)
    return fig


def late_start(run: Run) -> float:
    """Where the late part of ``run`` begins [s]: :data:`ERROR_LATE_S` after its first sample,
    at most half way through."""
    t0, t_end = float(run.t[0]), float(run.t[-1])
    return t0 + min(ERROR_LATE_S, 0.5 * (t_end - t0))


def error_range(runs: list[Run]) -> tuple[float, float]:
    """Shared y range of the tracking error [rad]: the late parts' extremes with a margin."""
    late = [run.error[run.t >= late_start(run)] for run in runs]
    values = np.concatenate(late)
    values = values[np.isfinite(values)]
    if not values.size:
        return -1.0, 1.0
    low, high = float(np.min(values)), float(np.max(values))
    pad = ERROR_MARGIN * max(high - low, MIN_ERROR_SPAN)
    return low - pad, high + pad


def tracking_error_figure(runs: list[Run]):
    """e = theta - desired output on an axis scaled by the late part of the run (the start
    transient runs off it; its peak is written in the corner), and below it |e| on a log
    scale over that late part."""
    import matplotlib.pyplot as plt

    fig, grid = plt.subplots(2, len(runs), figsize=(max(8.0, 5.6 * len(runs)), 4.6),
                             sharey="row", squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": (3, 2)})
    fig.suptitle("Tracking error e = theta - desired output", fontsize=12)
    y_low, y_high = error_range(runs)
    for column, run in enumerate(runs):
        ax, log_ax = grid[0][column], grid[1][column]
        ax.set_title(run_title(run.label, run.controller)
                     + (" (truncated bag)" if run.truncated else ""))
        ax.plot(run.t, run.error, lw=1.0, color="tab:red")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylim(y_low, y_high)
        peak = float(np.max(np.abs(run.error))) if run.error.size else 0.0
        if peak > max(abs(y_low), abs(y_high)):
            ax.text(0.99, 0.97, f"start transient off the axis: |e| up to {peak:.3g} rad",
                    transform=ax.transAxes, ha="right", va="top", fontsize=7)
        ax.grid(True, alpha=0.3)
        late = run.t >= late_start(run)
        log_ax.semilogy(run.t[late], np.maximum(np.abs(run.error[late]), LOG_FLOOR), lw=0.6,
                        color="tab:red")
        log_ax.set_xlim(ax.get_xlim())
        log_ax.set_xlabel("t [s]")
        log_ax.grid(True, alpha=0.3, which="both")
    grid[0][0].set_ylabel("e [rad]")
    grid[1][0].set_ylabel(f"|e| [rad], t >= t0 + {ERROR_LATE_S:g} s")
    return fig


def control_input_figure(runs: list[Run]):
    """The full horizon's command as a min/max band with the bin mean (a chattering command
    drawn sample by sample is a solid block), the law output's band and the torque limits."""
    fig, axes = _columns(runs, "Control input u with the torque limits\nmin/max band and mean "
                         "per time bin (the samples: control_zoom.png)", "torque [N m]")
    y_low, y_high = control_range(runs, pin_to_limits=True)
    for ax, run in zip(axes, runs, strict=True):
        bins = max(1, min(ENVELOPE_BINS, run.t.size // MIN_SAMPLES_PER_BIN))
        t_mid, law_low, law_high, _ = envelope(run.t, run.torque_unsaturated, bins)
        ax.fill_between(t_mid, np.maximum(law_low, y_low), np.minimum(law_high, y_high),
                        color="tab:gray", alpha=0.25, lw=0, label="law output (unsaturated)")
        t_mid, u_low, u_high, u_mean = envelope(run.t, run.torque, bins)
        ax.fill_between(t_mid, u_low, u_high, color="tab:blue", alpha=0.35, lw=0,
                        label="u (command), min-max")
        ax.plot(t_mid, u_mean, lw=1.0, color="tab:blue", label="u, bin mean")
        _limit_lines(ax, run, y_low, y_high, 0.9)
        ax.legend(loc="upper right", fontsize=7)
    axes[0].set_ylim(y_low, y_high)  # shared y; the law output beyond it is clipped
    return fig


def _limit_lines(ax, run: Run, y_low: float, y_high: float, lw: float) -> None:
    """The run's torque limits as dashed lines where they fall inside the axis, and a note."""
    low, high = run.limits
    shown = [value for value in (low, high) if y_low <= value <= y_high]
    for value in shown:
        ax.axhline(value, color="k", ls="--", lw=lw, label="_limit")
    where = "" if len(shown) == 2 else ", outside the axis"
    ax.text(0.01, 0.02, f"limits [{low:g}, {high:g}] N m ({run.limits_source}{where})",
            transform=ax.transAxes, fontsize=7)


def has_observer(run: Run) -> bool:
    """Whether the run's controller estimates the disturbance (the SMC has no observer: its
    D_hat field is 0 and is not drawn)."""
    return run.controller.lower() not in OBSERVERLESS_CONTROLLERS


def disturbance_figure(runs: list[Run]):
    """The observer's D_hat (only for controllers that have one) against the compound
    disturbance reconstructed from the measured acceleration, with 20 ms means; the y range
    is the steady part's, shared."""
    fig, axes = _columns(
        runs,
        "Compound disturbance: observer D_hat vs D reconstructed from measured acceleration\n"
        "D_n = (theta_dot[n+1] - theta_dot[n])/Ts - f_n - v_r,n;  external d_n: same - g_n u_n "
        "instead of v_r",
        "D [rad/s^2]", height=3.6,
    )
    shown = []
    for ax, run in zip(axes, runs, strict=True):
        t_true, d_true = run.disturbance_reconstructed()
        observer = has_observer(run)
        if observer:
            ax.plot(run.t, run.disturbance_estimate, lw=0.5, alpha=0.45,
                    label="D_hat (observer)", color="tab:purple")
        else:
            ax.text(0.01, 0.97, f"{run.controller.upper()}: no disturbance observer",
                    transform=ax.transAxes, fontsize=7, va="top",
                    bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        ax.plot(t_true, d_true, lw=0.8, alpha=0.8, label="D reconstructed", color="tab:green")
        window = max(1, round(0.02 / max(float(np.median(np.diff(run.t))), 1e-9)))
        if window > 1 and run.disturbance_estimate.size > window:  # chattering: show the mean
            kernel = np.ones(window) / window
            if observer:
                ax.plot(run.t[window - 1:],
                        np.convolve(run.disturbance_estimate, kernel, "valid"),
                        lw=1.2, color="k", label="D_hat, 20 ms mean")
            if d_true.size > window:
                ax.plot(t_true[window - 1:], np.convolve(d_true, kernel, "valid"), lw=1.2,
                        color="tab:orange", label="D reconstructed, 20 ms mean")
            t_ext, d_ext = run.disturbance_reconstructed("external")
            if d_ext.size > window:
                ax.plot(t_ext[window - 1:], np.convolve(d_ext, kernel, "valid"), lw=1.0,
                        color="tab:blue", ls="--", label="external d, 20 ms mean")
        # The y range follows the steady part: the start-up transient is 100x larger.
        steady = run.t >= min(TRANSIENT_S, 0.5 * float(run.t[-1]))
        shown.append(d_true[steady[: d_true.size]])
        if observer:
            shown.append(run.disturbance_estimate[steady])
        ax.legend(loc="best" if observer else "lower right", fontsize=7)
    values = np.concatenate(shown)
    values = values[np.isfinite(values)]
    if values.size:  # robust shared range: spikes of the finite difference do not squash it
        low, high = np.percentile(values, [0.5, 99.5])
        pad = 0.2 * max(high - low, 0.05)
        axes[0].set_ylim(low - pad, high + pad)
    return fig


def position_figure(runs: list[Run]):
    """x - x0 along the plane."""
    fig, axes = _columns(runs, "Position along the plane x - x0", "x - x0 [m]")
    for ax, run in zip(axes, runs, strict=True):
        ax.plot(run.t, run.x - run.x[0], lw=1.2, color="tab:brown")
        ax.axhline(0.0, color="k", lw=0.6)
    return fig


def control_zoom_figure(runs: list[Run], zoom_start: float | None, zoom_width: float):
    """``zoom_width`` seconds of the command sample by sample (from ``zoom_start``, default the
    middle of each run), the y axis pinned to the torque limits (shared): a smooth and a
    bang-bang command look different."""
    fig, axes = _columns(runs, f"Control input, {zoom_width:g} s zoom (axis: the torque limits)",
                         "torque [N m]")
    y_low, y_high = control_range(runs, pin_to_limits=True)
    axes[0].set_ylim(y_low, y_high)
    for ax, run in zip(axes, runs, strict=True):
        start = _zoom_start(run, zoom_start, zoom_width)
        window = (run.t >= start) & (run.t <= start + zoom_width)
        ax.step(run.t[window], run.torque[window], where="post", lw=1.0, label="u (command)")
        ax.plot(run.t[window], run.torque_unsaturated[window], ".", ms=3, color="tab:gray",
                label="law output")
        _limit_lines(ax, run, y_low, y_high, 0.8)
        ax.set_xlim(start, start + zoom_width)
        ax.legend(loc="best", fontsize=7)
    return fig


def _zoom_start(run: Run, requested: float | None, width: float) -> float:
    first, last = float(run.t[0]), float(run.t[-1])
    start = (first + 0.5 * (last - first)) if requested is None else requested
    return max(first, min(start, last - width))


def build_parser() -> argparse.ArgumentParser:
    parser = _ArgumentParser(prog="pdsr_plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("bags", nargs="+", help="rosbag2 directories or .mcap files")
    parser.add_argument("--labels", nargs="+", default=None, help="one label per bag")
    parser.add_argument("--out", default=None,
                        help="output directory (created); required except with --animate")
    parser.add_argument("--limits", nargs=2, type=float, default=None, metavar=("LOW", "HIGH"),
                        help="torque limits [N m]; default: from the bag's recorded "
                        "parameters, else -1 1.5")
    parser.add_argument("--zoom", type=float, default=None, metavar="START",
                        help="start of the control zoom [s] (default: middle of the run)")
    parser.add_argument(
        "--metrics", default=None, metavar="PATH",
        help="where to write metrics.json (default: OUT/metrics.json)",
    )
    parser.add_argument("--zoom-width", type=float, default=0.2, metavar="S")
    parser.add_argument("--strict", action="store_true",
                        help="refuse truncated or damaged bags and undecodable messages "
                        "instead of skipping them")
    parser.add_argument("--no-figures", action="store_true",
                        help="write metrics.json only, no figures (--out is still required)")
    parser.add_argument("--animate", action="store_true",
                        help="write robot.gif (and robot.mp4 with ffmpeg) of the first bag into "
                        "--out (default: the current folder) instead of the figures")
    parser.add_argument("--fps", type=float, default=None,
                        help="--animate: frames per second (default 15)")
    parser.add_argument("--animate-duration", type=float, default=None, metavar="S",
                        help="--animate: length of the animation [s] (default: the run's)")
    return parser


def main(args=None) -> int:
    args = list(args if args is not None else sys.argv[1:])
    if any(a == "--study" or a.startswith("--study=") for a in args):
        from pdsr_studies import study_plot

        return study_plot.main(args)
    parser = build_parser()
    options = parser.parse_args(args)
    if options.animate:
        from pdsr_studies import animation

        return animation.main_from_options(
            options.bags[0], Path(options.out or "."),
            animation.DEFAULT_FPS if options.fps is None else options.fps,
            options.animate_duration)
    if options.out is None:
        parser.error("the following arguments are required: --out")
    labels = options.labels or [default_label(bag) for bag in options.bags]
    if len(labels) != len(options.bags):
        print(f"pdsr_plot: error: {len(options.bags)} bags but {len(labels)} labels",
              file=sys.stderr)
        return 2
    if options.limits and not options.limits[0] < options.limits[1]:
        print("pdsr_plot: error: --limits LOW HIGH needs LOW < HIGH", file=sys.stderr)
        return 2
    if not (options.zoom_width > 0 and math.isfinite(options.zoom_width)):
        print("pdsr_plot: error: --zoom-width must be positive", file=sys.stderr)
        return 2
    try:
        runs = [load_run(bag, label, tuple(options.limits) if options.limits else None,
                         options.strict) for bag, label in zip(options.bags, labels, strict=True)]
        metrics = {run.label: run_metrics(run) for run in runs}
    except BagError as error:
        print(f"pdsr_plot: error: {error}", file=sys.stderr)
        return 1
    except ValueError as error:
        print(f"pdsr_plot: error: metrics: {error}", file=sys.stderr)
        return 1
    out = Path(options.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(f"pdsr_plot: error: cannot create {out}: {error.strerror}", file=sys.stderr)
        return 1
    from pdsr_studies.metrics import write_metrics

    for run in runs:
        summary = loop_delay_summary(run)
        if summary is not None:
            print(f"pdsr_plot: note: {summary}", file=sys.stderr)
    written = [] if options.no_figures else make_figures(runs, out, options.zoom,
                                                         options.zoom_width)
    metrics_path = Path(options.metrics) if options.metrics else out / "metrics.json"
    write_metrics(metrics_path, metrics[runs[0].label] if len(runs) == 1 else metrics)
    for path in written:
        print(path)
    print(metrics_path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
