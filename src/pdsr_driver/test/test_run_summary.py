"""The health gate of a realtime run: its decision, the summary file and the command line."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import pytest
from pdsr_driver.run_summary import (
    EXIT_DEGRADED,
    EXIT_ERROR,
    EXIT_HEALTHY,
    RunSummary,
    degraded_reasons,
    main,
    read_summary,
    summary_line,
    write_summary,
)

HEALTHY = RunSummary(steps=7500, control_rate_hz=250.0, achieved_rate_hz=250.0,
                     late_commands=3, watchdog_trips=1, watchdog_trips_after_first_command=0,
                     skipped_periods=0, answered=7500, round_trip_p50_ms=0.9,
                     round_trip_p99_ms=1.3, round_trip_max_ms=4.0)


def test_a_healthy_run_passes_although_the_watchdog_tripped_before_the_first_command():
    assert HEALTHY.late_percent == pytest.approx(0.04)  # 3 of 7500
    assert degraded_reasons(HEALTHY) == []


def test_late_share_above_the_bound_is_degraded_and_exactly_at_it_is_not():
    at_bound = replace(HEALTHY, late_commands=150)  # 150 / 7500 = 2 % exactly
    assert degraded_reasons(at_bound, 2.0) == []
    above = replace(HEALTHY, late_commands=151)
    (reason,) = degraded_reasons(above, 2.0)
    assert reason.startswith("late 2.01 % of the steps (151 of 7500) > 2 %")
    assert degraded_reasons(above, 5.0) == []


def test_a_trip_after_the_first_command_or_a_skipped_period_is_degraded():
    tripped = replace(HEALTHY, watchdog_trips=2, watchdog_trips_after_first_command=1)
    assert degraded_reasons(tripped) == ["1 watchdog trip(s) after the first command"]
    skipped = replace(HEALTHY, skipped_periods=12)
    assert degraded_reasons(skipped) == ["12 skipped period(s)"]
    both = replace(tripped, skipped_periods=1, late_commands=7500)
    assert len(degraded_reasons(both)) == 3


def test_the_file_round_trips_with_nan_as_null(tmp_path):
    none_answered = replace(HEALTHY, answered=0, round_trip_p50_ms=math.nan,
                            round_trip_p99_ms=math.nan, round_trip_max_ms=math.nan)
    path = tmp_path / "summary.json"
    write_summary(none_answered, path)
    data = json.loads(path.read_text())  # strict JSON: no NaN token
    assert data["round_trip_p99_ms"] is None and data["late_percent"] == pytest.approx(0.04)
    back = read_summary(path)
    assert math.isnan(back.round_trip_p99_ms)
    assert replace(back, round_trip_p50_ms=0.0, round_trip_p99_ms=0.0, round_trip_max_ms=0.0) \
        == replace(none_answered, round_trip_p50_ms=0.0, round_trip_p99_ms=0.0,
                   round_trip_max_ms=0.0)


@pytest.mark.parametrize("text, named", [
    ("", "summary.json"), ("[1, 2]", "not a JSON object"), ('{"steps": 1}', "control_rate_hz"),
])
def test_a_bad_file_is_one_line_naming_it(tmp_path, text, named):
    path = tmp_path / "summary.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=named) as info:
        read_summary(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_a_negative_count_is_refused(tmp_path):
    path = tmp_path / "summary.json"
    write_summary(HEALTHY, path)
    data = json.loads(path.read_text())
    data["skipped_periods"] = -1
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="skipped_periods"):
        read_summary(path)


def test_the_command_line_exits_3_when_degraded_and_adds_the_summary_to_metrics(tmp_path,
                                                                               capsys):
    summary, metrics = tmp_path / "summary.json", tmp_path / "metrics.json"
    metrics.write_text(json.dumps({"rms_theta_error": 3e-8}))
    write_summary(replace(HEALTHY, late_commands=300), summary)  # 4 %
    assert main([str(summary), "--metrics", str(metrics)]) == EXIT_DEGRADED == 3
    out, err = capsys.readouterr()
    assert "late 4.00 % (300 of 7500 steps)" in out
    assert "completed, degraded: late 4.00 %" in err
    written = json.loads(metrics.read_text())
    assert written["rms_theta_error"] == 3e-8  # pdsr_plot's metrics kept
    assert written["realtime"]["degraded"] is True
    assert written["realtime"]["late_commands"] == 300
    assert main([str(summary), "--max-late", "5"]) == EXIT_HEALTHY
    assert main([str(tmp_path / "missing.json")]) == EXIT_ERROR


def test_the_line_names_every_figure_of_the_gate():
    line = summary_line(HEALTHY)
    for text in ("late 0.04 %", "watchdog trips after the first command: 0",
                 "p50/p99/max 0.900/1.300/4.000 ms", "skipped periods: 0"):
        assert text in line


def test_the_published_count_round_trips_and_an_older_summary_reads_without_it(tmp_path):
    path = tmp_path / "summary.json"
    write_summary(replace(HEALTHY, states_published=7501), path)
    assert json.loads(path.read_text())["states_published"] == 7501
    assert read_summary(path).states_published == 7501
    older = json.loads(path.read_text())
    del older["states_published"]  # a summary written before the count existed
    path.write_text(json.dumps(older))
    assert read_summary(path).states_published == 0
