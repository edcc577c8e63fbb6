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
