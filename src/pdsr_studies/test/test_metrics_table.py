"""The metrics table pdsr_offline prints: by hand, and from a real offline run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pdsr_studies.metrics_table import format_metrics_table

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"


def test_table_by_hand():
    table = format_metrics_table({"settling_time_1e-2": 1.25, "saturated_fraction": 0.0,
                                  "settling_time_1e-3": None, "u_max": 1.5000004})
    assert table.split("\n") == [
        "metric              value  unit",
        "settling_time_1e-2   1.25  s",
        "saturated_fraction      0",
        "settling_time_1e-3      -  s",
        "u_max                 1.5  N m",
    ]


def test_pdsr_offline_prints_the_metrics_it_writes(tmp_path, capsys):
    pytest.importorskip("pdsr_control.controllers")
    from pdsr_studies.offline import main

    assert main(["--duration", "0.5", "--config-dir", str(CONFIG_DIR), "--out",
                 str(tmp_path)]) == 0
    written = json.loads((tmp_path / "metrics.json").read_text())
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split()[1] for line in lines[1:len(written) + 1]}
    assert lines[0].split() == ["metric", "value", "unit"]
    assert list(rows) == list(written)
    for key, value in written.items():
        assert rows[key] == ("-" if value is None else f"{value:.6g}"), key
    assert float(rows["duration"]) == 0.5
