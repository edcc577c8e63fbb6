"""pdsr_plot --study: percentile lines of a hand-made study, the PNGs and the refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pdsr_studies import plot, study_plot


def _study(tmp_path, sweep=True):
    rows = []
    for point, k in enumerate((1.0, 2.0, 3.0)):
        for j in range(5):  # metric m = 10 k + j: median 10 k + 2, p25 10 k + 1, p75 10 k + 3
            metrics = {"m": 10 * k + j, "never": None, "duration": 1.0}
            row = {"run": 5 * point + j, "parameters": {"tsmc.k": k}, "metrics": metrics}
            if sweep:
                row["sweep"] = {"tsmc.k": k}
            rows.append(row)
    document = {"per_run": rows, "sweep": [{"name": "tsmc.k", "start": 1.0, "stop": 3.0,
                                            "count": 3}] if sweep else []}
    path = tmp_path / "batch.json"
    path.write_text(json.dumps(document))
    return path


def test_percentile_lines_by_hand():
    x = [1.0] * 5 + [3.0] * 4 + [2.0]
    y = [0, 1, 2, 3, 4, 10, 20, None, 30, 7]
    xs, lines, missing = study_plot.percentile_lines(x, y)
    assert xs.tolist() == [1.0, 2.0, 3.0]
    assert lines[50].tolist() == [2.0, 7.0, 20.0]  # medians of {0..4}, {7}, {10, 20, 30}
    assert lines[25][0] == 1.0 and lines[75][0] == 3.0  # numpy's linear percentiles of 0..4
    assert lines[5][2] == pytest.approx(10 + 0.1 * 10)  # 5 % of the way from 10 to 30
    assert missing == 1


def test_study_figures_are_written(tmp_path, capsys):
    path = _study(tmp_path)
    assert plot.main(["--study", str(path), "--out", str(tmp_path / "out")]) == 0
    written = capsys.readouterr().out.split()
    assert [p.rsplit("/", 1)[-1] for p in written] == ["study_m.png", "study_never.png"]
    for p in written:
        assert open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    # Monte Carlo only: histograms
    mc = tmp_path / "mc"
    mc.mkdir()
    assert plot.main(["--study", str(_study(mc, sweep=False)), "--out", str(mc / "out"),
                      "--metric", "m"]) == 0
    assert (mc / "out" / "study_m.png").stat().st_size > 0


def test_study_refusals(tmp_path, capsys):
    path = _study(tmp_path)
    assert plot.main(["--study", str(path), "--out", str(tmp_path), "--metric", "x"]) == 2
    assert "unknown metric 'x'" in capsys.readouterr().err
    assert plot.main(["--study", str(path), "--out", str(tmp_path), "--parameter", "k"]) == 2
    assert "was not swept" in capsys.readouterr().err
    assert plot.main(["--study", str(tmp_path / "none.json"), "--out", str(tmp_path)]) == 2
    assert "cannot read" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text(json.dumps({"x": 1}))
    assert plot.main(["--study", str(tmp_path / "bad.json"), "--out", str(tmp_path)]) == 2
    assert "is not a batch.json" in capsys.readouterr().err


def test_a_point_without_values_has_no_percentile():
    assert np.isnan(study_plot.percentile_lines([1.0], [None])[1][50][0])


def _drawn(monkeypatch, document, tmp_path):
    """The axes of the figures make_study_figures draws (captured before they close)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig: (axes.append(fig.axes[0]), close(fig)))
    study_plot.make_study_figures(document, tmp_path / "out", None, ["m", "settling_time_1e-2"])
    return axes


def test_legend_counts_the_runs_of_one_point_and_axes_have_units(tmp_path, monkeypatch):
    document = json.loads(_study(tmp_path).read_text())  # 3 values of tsmc.k x 5 runs
    for row in document["per_run"]:
        row["metrics"]["settling_time_1e-2"] = 0.5
    axes = _drawn(monkeypatch, document, tmp_path)
    legend = axes[0].get_legend().get_title().get_text()
    assert "each point 5 runs" in legend and "15" not in legend
    assert axes[1].get_ylabel() == "settling_time_1e-2 [s]"
    assert axes[1].get_xlabel() == "tsmc.k [1/s]"  # the unit the parameter schema gives


def test_runs_per_point_and_units_by_hand():
    assert study_plot.runs_per_point([1.0] * 16 + [2.0] * 16) == "16"
    assert study_plot.runs_per_point([1.0] * 15 + [2.0] * 16) == "15-16"
    assert study_plot.metric_label("saturated_fraction") == "saturated_fraction (share of samples)"
    assert study_plot.metric_label("u_max") == "u_max [N m]"
    assert study_plot.metric_label("not_a_metric") == "not_a_metric"


def test_every_metric_has_a_unit():
    from pdsr_studies.metrics import METRIC_KEYS

    assert sorted(study_plot.METRIC_UNITS) == sorted(METRIC_KEYS)
