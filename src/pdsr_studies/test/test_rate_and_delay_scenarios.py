"""The scenarios of a robot behind a radio link, through pdsr_offline's closed loop (full model,
paper disturbance, saturation): 50 Hz with the sample-consistent surface, 3 periods of loop
delay at 250 Hz, and the wireless link (50 Hz, delay, jitter, loss) over 20 seeds. Each holds
where the law without its option loses the slope (docs/paper-reproduction.md, "Rate and
delay")."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pdsr_sim.config_files import load_parameter_files
from pdsr_studies.offline import parameter_files, resolve_scenario, run

CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"
LOST_RAD = 1e-3
"""A late error above this counts as losing the slope (the paper's 'within 1e-3 rad')."""


def scenario(name: str, **overrides) -> dict:
    parameters = load_parameter_files(
        parameter_files(CONFIG_DIR, resolve_scenario(name, CONFIG_DIR), []))
    parameters.update(overrides)
    return parameters


def late_errors(series: dict, after: float = 1.0) -> np.ndarray:
    t = np.asarray(series["t"])
    return np.abs(np.asarray(series["error"])[t >= after])


def test_50_hz_holds_with_the_sampled_surface_and_not_without():
    held = late_errors(run(scenario("variable_slope_50hz", horizon=6.0)))
    assert held.max() < 5e-5
    lost = late_errors(run(scenario("variable_slope_50hz", horizon=6.0,
                                    **{"implicit.sampled_surface": False})))
    assert lost.max() > LOST_RAD


@pytest.mark.slow
def test_three_periods_of_delay_at_250_hz_hold_when_compensated():
    series = run(scenario("variable_slope_250hz_delay", horizon=4.0))
    assert late_errors(series).max() < 2e-5
    uncompensated = run(scenario("variable_slope_250hz_delay", horizon=4.0,
                                 **{"delay_compensation.periods": 0}))
    assert late_errors(uncompensated).max() > LOST_RAD


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(20))
def test_the_wireless_link_holds_for_every_seed(seed):
    series = run(scenario("variable_slope_wireless", horizon=8.0, **{"link.seed": seed}))
    errors = late_errors(series)
    assert np.sqrt(np.mean(errors**2)) < 3e-4 and errors.max() < LOST_RAD, seed
    assert series["watchdog_trips"] == [0]
