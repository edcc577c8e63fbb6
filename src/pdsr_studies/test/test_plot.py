"""pdsr_plot on synthetic bags with known trajectories: figures, metrics.json, D reconstruction."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from matplotlib.image import imread
from pdsr_bag_testing import TS, N, executable, tool_env, unsaturated, write_run

METRIC_KEYS = [  # issue 4, exactly
    "settling_time_1e-2", "settling_time_1e-3", "rms_error_after_1s", "max_abs_error_after_2s",
    "mean_error_after_2s", "control_total_variation", "control_variation_rate_after_2s",
    "saturated_fraction", "u_min", "u_max", "final_position_offset", "duration",
]


def run_plot(*args: str):
    return subprocess.run([executable("pdsr_plot"), *args], env=tool_env(),
                          capture_output=True, text=True, timeout=90)


@pytest.mark.slow  # a pdsr_plot process (matplotlib)
def test_one_bag_figures_and_metrics(tmp_path):
    bag = tmp_path / "tsmc"
    write_run(bag)
    out = tmp_path / "plots"
    result = run_plot(str(bag), "--out", str(out))
    assert result.returncode == 0, result.stderr
    for name in ("output", "tracking_error", "control_input", "disturbance", "position",
                 "control_zoom"):
        image = imread(out / f"{name}.png")
        assert image.shape[0] > 200 and image.shape[1] > 400, name
        assert image[..., :3].std() > 0.05, name  # not blank
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics) == METRIC_KEYS
    t = np.arange(N) * TS
    u = unsaturated(t)
    assert metrics["u_min"] == -1.0 and metrics["u_max"] == 1.5
    assert abs(metrics["duration"] - (N - 1) * TS) < 1e-9
    assert abs(metrics["final_position_offset"] - 0.5 * (N - 1) * TS) < 1e-9
    assert metrics["saturated_fraction"] == np.mean((u < -1.0) | (u > 1.5))
    # e = 0.1 exp(-t/0.2) < 1e-2 from t > 0.2 ln 10 = 0.4605 s
    assert abs(metrics["settling_time_1e-2"] - 0.461) < 1.5e-3


def test_no_figures_writes_the_metrics_only(tmp_path, capsys):
    """--no-figures (run_scenario.sh passes it for runs whose figures nobody looks at): the
    same metrics.json (the hand-computed values of the test above), no figure."""
    from pdsr_studies import plot

    bag = tmp_path / "tsmc"
    write_run(bag)
    out = tmp_path / "plots"
    assert plot.main([str(bag), "--out", str(out), "--no-figures"]) == 0
    assert sorted(path.name for path in out.iterdir()) == ["metrics.json"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert list(metrics) == METRIC_KEYS
    u = unsaturated(np.arange(N) * TS)
    assert metrics["u_min"] == -1.0 and metrics["u_max"] == 1.5
    assert abs(metrics["duration"] - (N - 1) * TS) < 1e-9
    assert metrics["saturated_fraction"] == np.mean((u < -1.0) | (u > 1.5))
    assert abs(metrics["settling_time_1e-2"] - 0.461) < 1.5e-3
    assert capsys.readouterr().out.splitlines() == [str(out / "metrics.json")]


def test_reconstructed_disturbance(tmp_path):
    """theta_dot grows by 0.5 rad/s^2, f = 0.1, g = 2, v_r = 0, applied u = 0.05:
    compound D = 0.5 - 0.1 - 0 = 0.4, external d = 0.5 - 0.1 - 2 * 0.05 = 0.3."""
    from pdsr_studies.plot import load_run

    bag = tmp_path / "run"
    write_run(bag, skip_command_of=1000)
    run = load_run(str(bag), "x", None, strict=False)
    assert run.seq.size == N - 1 and 1000 not in run.seq
    _t, compound = run.disturbance_reconstructed("compound")
    _t, external = run.disturbance_reconstructed("external")
    assert compound.size == external.size == N - 3  # no difference across the missing seq 1000
    np.testing.assert_allclose(compound, 0.4, atol=1e-9)
    np.testing.assert_allclose(external, 0.3, atol=1e-9)
    assert run.limits == (-1.0, 1.5) and run.limits_source == "default"


def test_loop_delay_from_applied_state_seq(tmp_path):
    from pdsr_studies.plot import load_run, loop_delay_summary

    prompt, delayed = tmp_path / "prompt", tmp_path / "delayed"
    write_run(prompt)  # every command acts in the period after its state
    write_run(delayed, applied=lambda n: n - 3 if n >= 3 else -1)  # two periods late
    run = load_run(str(prompt), "prompt", None, strict=False)
    assert run.applied_state_seq.tolist() == [n - 1 for n in range(N)]
    assert run.loop_delay().tolist() == [0] * (N - 1)
    assert loop_delay_summary(run) is None
    run = load_run(str(delayed), "delayed", None, strict=False)
    # sample n reports [t_{n-1}, t_n], the command of n - 3: n - 1 - (n - 3) = 2 periods
    assert run.loop_delay().tolist() == [2] * (N - 3)
    assert loop_delay_summary(run) == (f"delayed: loop delay p50/max 2/2 periods, safe torque "
                                       f"in 2 of {N - 1} periods")


def test_a_bag_recorded_before_applied_state_seq_plots_and_measures_the_same(tmp_path):
    from pdsr_studies.plot import load_run, loop_delay_summary, run_metrics

    old, new = tmp_path / "old", tmp_path / "new"
    write_run(old, old_layout=True)
    write_run(new)
    old_run = load_run(str(old), "old", None, strict=False)
    assert old_run.applied_state_seq is None and old_run.loop_delay().size == 0
    assert loop_delay_summary(old_run) is None
    assert run_metrics(old_run) == run_metrics(load_run(str(new), "new", None, strict=False))


@pytest.mark.slow  # a pdsr_plot process (matplotlib)
def test_pdsr_plot_draws_a_bag_recorded_before_applied_state_seq(tmp_path):
    bag = tmp_path / "old"
    write_run(bag, old_layout=True)
    result = run_plot(str(bag), "--out", str(tmp_path / "plots"))
    assert result.returncode == 0, result.stderr
    assert list(json.loads((tmp_path / "plots" / "metrics.json").read_text())) == METRIC_KEYS
    for name in ("output", "control_input", "disturbance"):
        assert imread(tmp_path / "plots" / f"{name}.png")[..., :3].std() > 0.05, name


@pytest.mark.slow  # three pdsr_plot processes
def test_two_bags_side_by_side_with_recorded_limits(tmp_path):
    first, second = tmp_path / "a", tmp_path / "b.mcap"
    write_run(first)
    write_run(tmp_path / "b_dir", parameters={"actuator.torque_min": -0.5,
                                               "actuator.torque_max": 0.5})
    (tmp_path / "b_dir" / "b_dir.mcap").rename(second)  # a bare .mcap: no metadata.yaml
    write_run(tmp_path / "c", parameters={"actuator.torque_min": -0.5,
                                          "actuator.torque_max": 0.5})
    out = tmp_path / "cmp"
    result = run_plot(str(first), str(tmp_path / "c"), "--labels", "TSMC", "SMC",
                      "--out", str(out))
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"TSMC", "SMC"}
    u = unsaturated(np.arange(N) * TS)
    assert metrics["TSMC"]["saturated_fraction"] == np.mean((u < -1.0) | (u > 1.5))
    assert metrics["SMC"]["saturated_fraction"] == np.mean((u < -0.5) | (u > 0.5))
    wide = imread(out / "output.png")
    single = run_plot(str(second), "--out", str(tmp_path / "single"))
    assert single.returncode == 0, single.stderr
    narrow = imread(tmp_path / "single" / "output.png")
    assert wide.shape[1] > 1.3 * narrow.shape[1]  # two columns (one column is at least 8 in)
    # --limits overrides; a label count mismatch is a one-line error
    assert run_plot(str(first), "--labels", "A", "B", "--out", str(out)).returncode != 0


def test_run_title_and_default_label():
    from pdsr_studies.plot import default_label, run_title

    assert run_title("variable_slope", "tsmc") == "variable_slope: TSMC"
    assert run_title("TSMC", "tsmc") == "TSMC"  # already named
    assert run_title("variable_slope_smc", "smc") == "variable_slope_smc"
    assert default_label("runs/vs10/bag") == "vs10"  # run_scenario.sh's DIR/bag
    assert default_label("runs/vs10/bag/") == "vs10"
    assert default_label("recordings/rosbag2_x") == "rosbag2_x"
    assert default_label("x/run.mcap") == "run"


def test_envelope_by_hand():
    from pdsr_studies.plot import envelope

    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    y = np.array([1.0, -1.0, 5.0, 2.0, 0.0])
    mids, lows, highs, means = envelope(t, y, 2)
    # Bins [0, 2) and [2, 4] (the last edge belongs to the last bin): {1, -1} and {5, 2, 0}.
    assert mids.tolist() == [1.0, 3.0]
    assert lows.tolist() == [-1.0, 0.0] and highs.tolist() == [1.0, 5.0]
    assert means.tolist() == [0.0, 7.0 / 3.0]
    mids, *_ = envelope(np.array([0.0, 0.1, 3.9, 4.0]), np.zeros(4), 4)
    assert mids.tolist() == [0.5, 3.5]  # the two empty middle bins are left out


def test_control_range_pins_to_near_limits_only():
    from types import SimpleNamespace

    from pdsr_studies.plot import LIMIT_MARGIN, control_range

    run = SimpleNamespace(torque=np.array([-0.5, 1.0]), limits=(-1.0, 1.5))
    low, high = control_range([run], pin_to_limits=True)
    # limits span 2.5 N m: margins of 0.15 * 2.5 = 0.375 around [-1, 1.5]
    assert (low, high) == pytest.approx((-1.0 - LIMIT_MARGIN * 2.5, 1.5 + LIMIT_MARGIN * 2.5))
    far = SimpleNamespace(torque=np.array([-2.83, 13.5]), limits=(-1e6, 1e6))
    low, high = control_range([far], pin_to_limits=True)
    span = 13.5 + 2.83  # the data's own range: the 1e6 limits would flatten it
    assert (low, high) == pytest.approx((-2.83 - LIMIT_MARGIN * span, 13.5 + LIMIT_MARGIN * span))


# -- the figures' data choices (which curves, which axis range), not their pixels ---------------
def synthetic_run(label: str, controller: str, torque: np.ndarray, limits=(-1.0, 1.5),
                  ts: float = TS):
    """A Run with ``torque`` as command and law output, the rest simple known signals."""
    from pdsr_studies.plot import Run

    n = torque.size
    t = np.arange(n) * ts
    zeros = np.zeros(n)
    return Run(label=label, seq=np.arange(n), t=t, theta=0.2 + 0.01 * np.sin(t),
               theta_dot=0.01 * np.cos(t), x=0.1 * t, applied_torque=torque.copy(),
               reference=np.full(n, 0.2), equilibrium=np.full(n, 0.2), torque=torque.copy(),
               torque_unsaturated=torque.copy(),
               disturbance_estimate=zeros if controller == "smc" else np.full(n, 0.3),
               drift=zeros, input_gain=np.ones(n), virtual_control=zeros,
               controller=controller, limits=limits, limits_source="bag parameters",
               truncated=False)


def labels_of(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]


def bang_bang(n: int) -> np.ndarray:
    return np.where(np.arange(n) % 2 == 0, -1.0, 1.5)  # the TSMC between its limits


def test_disturbance_figure_draws_no_observer_for_the_smc():
    import matplotlib.pyplot as plt
    from pdsr_studies.plot import disturbance_figure

    smooth = 0.7 + 0.3 * np.sin(np.arange(N) * TS)
    tsmc = synthetic_run("variable_slope", "tsmc", bang_bang(N))
    smc = synthetic_run("variable_slope_smc", "smc", smooth)
    smc.disturbance_estimate = np.full(N, -5.0)  # a field without meaning for the SMC
    fig = disturbance_figure([tsmc, smc])
    left, right = fig.axes[0], fig.axes[1]
    assert "D_hat (observer)" in labels_of(left) and "D_hat, 20 ms mean" in labels_of(left)
    assert not any(label.startswith("D_hat") for label in labels_of(right))
    assert "D reconstructed" in labels_of(right)  # the disturbance itself is still shown
    assert any("no disturbance observer" in text.get_text() for text in right.texts)
    # The shared y range comes from the steady (t >= 0.5 s) values drawn: the TSMC's D_hat = 0.3
    # and the reconstructions D = d(theta_dot)/dt = -0.01 sin t (drift and v_r are 0), whose
    # minimum is -0.01 at t = pi/2; not the SMC's -5. Range [-0.01, 0.3] (0.5 and 99.5
    # percentiles), padded by 20 % of its span 0.31: 0.062 each side.
    assert left.get_ylim() == pytest.approx((-0.01 - 0.062, 0.3 + 0.062), abs=1e-3)
    plt.close(fig)


def test_no_saturation_axis_is_clipped_to_the_data():
    """Limits at +-1e6 N m and a command of -2.83..13.5 N m: both control figures span the
    command (with LIMIT_MARGIN of its span each side) and draw no limit line."""
    import matplotlib.pyplot as plt
    from pdsr_studies.plot import LIMIT_MARGIN, control_input_figure, control_zoom_figure

    torque = np.linspace(-2.83, 13.5, N)
    run = synthetic_run("variable_slope_no_saturation", "tsmc", torque, limits=(-1e6, 1e6))
    span = 13.5 + 2.83
    expected = (-2.83 - LIMIT_MARGIN * span, 13.5 + LIMIT_MARGIN * span)
    for fig in (control_input_figure([run]), control_zoom_figure([run], None, 0.2)):
        ax = fig.axes[0]
        assert ax.get_ylim() == pytest.approx(expected)
        assert "_limit" not in labels_of(ax)
        assert any("outside the axis" in text.get_text() for text in ax.texts)
        plt.close(fig)


@pytest.mark.parametrize("torque", [
    0.7 + 0.01 * np.sin(np.arange(N) * TS),  # a smooth SMC command, span 0.01 N m
    np.full(N, 0.7),  # constant
])
def test_zoom_of_a_smooth_run_is_pinned_to_the_limits(torque):
    """A per-run zoom of a smooth command is drawn on the [-1, 1.5] N m limits (+ the margin:
    0.15 * 2.5 = 0.375 N m), as the TSMC's is, so the two do not look alike."""
    import matplotlib.pyplot as plt
    from pdsr_studies.plot import control_zoom_figure

    for run in (synthetic_run("variable_slope_smc", "smc", torque),
                synthetic_run("variable_slope", "tsmc", bang_bang(N))):
        fig = control_zoom_figure([run], None, 0.2)
        ax = fig.axes[0]
        assert ax.get_ylim() == pytest.approx((-1.375, 1.875))
        assert labels_of(ax).count("_limit") == 2  # both limit lines inside
        assert ax.get_xlim() == pytest.approx((1.4995, 1.6995))  # middle of 0..2.999 s, 0.2 s
        plt.close(fig)


def test_full_horizon_control_is_a_band_and_bin_mean():
    """3000 bang-bang samples: no line through every sample, a min/max band per time bin
    (3000 // MIN_SAMPLES_PER_BIN = 150 bins) whose edges are the limits, its mean 0.25 N m."""
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from pdsr_studies.plot import MIN_SAMPLES_PER_BIN, control_input_figure

    run = synthetic_run("variable_slope", "tsmc", bang_bang(N))
    fig = control_input_figure([run])
    ax = fig.axes[0]
    assert max(len(line.get_xdata()) for line in ax.get_lines()) <= N // MIN_SAMPLES_PER_BIN
    mean = next(line for line in ax.get_lines() if line.get_label() == "u, bin mean")
    np.testing.assert_allclose(mean.get_ydata(), 0.25, atol=1e-12)  # (-1 + 1.5) / 2
    bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
    command = next(c for c in bands if c.get_label() == "u (command), min-max")
    y = command.get_paths()[0].vertices[:, 1]
    assert y.min() == pytest.approx(-1.0) and y.max() == pytest.approx(1.5)
    plt.close(fig)


def test_column_titles_name_scenario_and_controller():
    import matplotlib.pyplot as plt

    from pdsr_studies import plot

    runs = [synthetic_run("variable_slope", "tsmc", bang_bang(N)),
            synthetic_run("constant_slope", "smc", np.full(N, 0.7))]

    for name, builder in (("output", plot.output_figure), ("position", plot.position_figure),
                          ("control_input", plot.control_input_figure)):
        fig = builder(runs)
        titles = [ax.get_title() for ax in fig.axes[:2]]
        assert titles == ["variable_slope: TSMC", "constant_slope: SMC"], name
        plt.close(fig)


def test_tracking_error_scale_follows_the_late_part_and_its_log_panel_shows_it():
    """e = 0.5 exp(-10 t) + 1e-3 sin(2 pi t) over 10 s: from 1 s on, e stays within +-1e-3 rad
    (+ 2e-6 of the decay at the sine's peak), so the axis is +-1e-3 with 15 % of the 2e-3 span
    added (+-1.3e-3 rad), not the 0.5 rad start; the log panel draws t >= 1 s only, and every
    late sample lies inside its range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pdsr_studies.plot import tracking_error_figure

    run = synthetic_run("decay", "tsmc", np.zeros(5001), ts=0.002)
    late_error = 0.5 * np.exp(-10 * run.t) + 1e-3 * np.sin(2 * np.pi * run.t)
    run.theta = run.reference + late_error
    fig = tracking_error_figure([run])
    try:
        main, log_panel = fig.axes[0], fig.axes[1]
        low, high = main.get_ylim()
        assert low == pytest.approx(-1.3e-3, rel=0.01) and high == pytest.approx(1.3e-3, rel=0.01)
        assert "|e| up to 0.5 rad" in " ".join(text.get_text() for text in main.texts)
        (line,) = log_panel.get_lines()
        t_drawn, e_drawn = line.get_data()
        assert t_drawn[0] >= 1.0 and t_drawn[-1] == run.t[-1]
        log_low, log_high = log_panel.get_ylim()
        assert log_low <= np.min(e_drawn) and np.max(e_drawn) <= log_high
        assert main.get_xlim() == log_panel.get_xlim()
    finally:
        plt.close(fig)
