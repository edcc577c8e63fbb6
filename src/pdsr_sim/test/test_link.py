"""The plant's link model (pdsr_sim.link) on hand-computed cases and brute-force oracles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pdsr_driver.core import CommandWatchdog
from pdsr_sim.link import CommandLink, DelayLine, LinkConfig
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeSample

RATE = 250.0
PERIOD = 1.0 / RATE
SLOPE = SlopeSample(0.0, 0.3, 0.0, 0.0)
STEPS = 40
NO_WATCHDOG = CommandWatchdog(command_timeout=1e9, max_command_age=10**9)


def commands(steps: int = STEPS) -> list[float]:
    """A command per state that tells the states apart (within the actuator limits)."""
    return [0.5 * math.sin(0.7 * k) for k in range(steps)]


def plant(**link: float) -> PlantSimulator:
    values = {"control_rate_hz": RATE, "horizon": 1.0, "plant.substeps": 4,
              **{f"link.{name}": value for name, value in link.items()}}
    return PlantSimulator(PlantConfig.from_parameters(values), backend="python")


def run(sim: PlantSimulator, torques: list[float]) -> list[tuple[int, float, tuple]]:
    """(applied_state_seq, applied_torque, state) of samples 1..len(torques)."""
    samples = []
    for torque in torques:
        sim.step(torque, SLOPE)
        sample = sim.sample(SLOPE)
        samples.append((sample.applied_state_seq, sample.applied_torque, sim.state))
    return samples


def test_off_by_default_and_every_command_acts_in_its_own_period():
    sim = plant()
    assert sim.link is None
    assert sim.sample(SLOPE).applied_state_seq == -1  # sample 0: nothing applied yet
    samples = run(sim, commands())
    assert [seq for seq, _, _ in samples] == list(range(STEPS))
    assert [torque for _, torque, _ in samples] == commands()


def test_a_delay_of_two_periods_applies_the_command_of_n_over_n_plus_2():
    torques = commands()
    delayed = run(plant(command_delay=2 * PERIOD), torques)
    # Sample n+1 reports the period [t_n, t_{n+1}]: the command of n - 2, the safe torque (0)
    # before the first command arrives.
    assert [seq for seq, _, _ in delayed] == [-1, -1, *range(STEPS - 2)]
    assert [torque for _, torque, _ in delayed] == [0.0, 0.0, *torques[:-2]]
    # The physics: exactly a plant without a link given the shifted torques.
    shifted = run(plant(), [0.0, 0.0, *torques[:-2]])
    assert [state for _, _, state in delayed] == [state for _, _, state in shifted]


def test_state_and_command_delays_add_up():
    split = run(plant(command_delay=PERIOD, state_delay=PERIOD), commands())
    whole = run(plant(command_delay=2 * PERIOD), commands())
    assert split == whole


def test_a_delay_just_short_of_a_period_boundary_waits_for_the_next_step():
    # 1.5 periods: the command of k arrives between t_{k+1} and t_{k+2}, acts from t_{k+2}.
    samples = run(plant(command_delay=1.5 * PERIOD), commands())
    assert [seq for seq, _, _ in samples] == [-1, -1, *range(STEPS - 2)]


def lost_by_definition(seed: int, loss: float, count: int) -> list[bool]:
    """The documented draws: two uniforms per command (loss, jitter), lost if below ``loss``."""
    draws = np.random.default_rng(seed).random((count, 2))
    return [bool(u < loss) for u in draws[:, 0]]


def test_lost_commands_never_act_and_the_last_one_is_held():
    seed, loss = 4, 0.3
    samples = run(plant(loss=loss, seed=seed), commands())
    lost = lost_by_definition(seed, loss, STEPS)
    assert 5 <= sum(lost) <= 20  # the case tests something
    applied = [seq for seq, _, _ in samples]
    assert not any(lost[seq] for seq in applied if seq >= 0)
    # Over [t_n, t_{n+1}] the newest command that got through: n itself, or the last before.
    expected, newest = [], -1
    for n in range(STEPS):
        if not lost[n]:
            newest = n
        expected.append(newest)
    assert applied == expected


def test_jitter_applies_the_newest_arrived_command_and_stays_in_its_bounds():
    seed, delay, jitter = 11, 0.006, 0.01
    samples = run(plant(command_delay=delay, jitter=jitter, seed=seed), commands())
    draws = np.random.default_rng(seed).random((STEPS, 2))[:, 1]
    arrival_ns = [round(k * 1e9 / RATE) + round((delay + jitter * u) * 1e9)
                  for k, u in enumerate(draws)]
    for n, (seq, _, _) in enumerate(samples):
        t_n = round(n * 1e9 / RATE)
        arrived = [k for k in range(STEPS) if arrival_ns[k] <= t_n]
        assert seq == (max(arrived) if arrived else -1), n
        if seq >= 0:  # bounds: at least the delay, at most delay + jitter + one period
            assert delay <= (n - seq) * PERIOD + 1e-12
            assert (n - seq) * PERIOD <= delay + jitter + PERIOD + 1e-12
    assert len({n - seq for n, (seq, _, _) in enumerate(samples) if seq >= 0}) > 1


def test_same_seed_same_run_other_seed_other_run():
    link = {"command_delay": 0.004, "jitter": 0.008, "loss": 0.1}
    first = run(plant(**link, seed=3), commands())
    assert run(plant(**link, seed=3), commands()) == first
    assert [s for s, _, _ in run(plant(**link, seed=5), commands())] != [s for s, _, _ in first]


def test_reset_restarts_the_link_and_its_draws():
    sim = plant(command_delay=0.004, jitter=0.008, loss=0.2, seed=1)
    first = run(sim, commands())
    sim.reset()
    assert run(sim, commands()) == first


class FixedDraws:
    def __init__(self, draws: list[tuple[bool, float]]) -> None:
        self._draws = iter(draws)

    def draw(self) -> tuple[bool, float]:
        return next(self._draws)


def test_an_overtaken_command_never_acts():
    link = CommandLink(LinkConfig(jitter=0.01), RATE, NO_WATCHDOG)
    link._draws = FixedDraws([(False, 0.012), (False, 0.004)])  # 0 arrives at 12 ms, 1 at 8
    link.send(0, 0.1)
    link.send(1, 0.2)
    assert [link.select(n) for n in range(5)] == [None, None, (0.2, 1), (0.2, 1), (0.2, 1)]
    assert link.overtaken_commands == 1


def test_the_held_command_goes_stale_by_age_and_by_time():
    by_age = CommandLink(LinkConfig(loss=0.5), RATE, CommandWatchdog(1e9, max_command_age=3))
    by_age._draws = FixedDraws([(False, 0.0)])
    by_age.send(0, 0.7)
    assert [by_age.select(n) for n in range(6)] == [(0.7, 0)] * 4 + [None, None]
    assert by_age.watchdog_trips == 1 and by_age.safe_steps == 2
    # command_timeout 10 ms at 250 Hz: held at t_0, 8 ms old at t_2, 12 ms at t_3.
    by_time = CommandLink(LinkConfig(loss=0.5), RATE, CommandWatchdog(0.01, 10**6))
    by_time._draws = FixedDraws([(False, 0.0)])
    by_time.send(0, 0.7)
    assert [by_time.select(n) for n in range(4)] == [(0.7, 0)] * 3 + [None]


def test_an_implausible_command_acts_as_the_safe_torque_and_reports_none():
    sim = plant(command_delay=PERIOD)
    samples = run(sim, [0.2, math.nan, 0.3, 0.4])
    assert [(seq, torque) for seq, torque, _ in samples] == [(-1, 0.0), (0, 0.2), (-1, 0.0),
                                                             (2, 0.3)]
    assert sim.rejected_commands == 1


@pytest.mark.parametrize(("name", "value"), [
    ("command_delay", -0.001), ("state_delay", -1e-9), ("jitter", -0.5), ("loss", -0.01),
    ("loss", 1.0), ("loss", 1.5), ("seed", -1), ("command_delay", math.inf)])
def test_bad_link_parameters_are_refused_naming_them(name, value):
    with pytest.raises(ValueError, match=rf"^parameter 'link\.{name}'") as error:
        PlantConfig.from_parameters({f"link.{name}": value})
    assert "\n" not in str(error.value)


def test_the_seed_alone_does_not_switch_the_link_on():
    assert plant(seed=7).link is None
    assert LinkConfig(loss=0.99).enabled


def test_delay_line_holds_each_message_for_its_delay_and_drops_lost_and_overtaken():
    line = DelayLine(LinkConfig(command_delay=0.01, jitter=0.005))
    line._draws = FixedDraws([(False, 0.014), (False, 0.010), (True, 0.0), (False, 0.010)])
    line.receive(5, "a", 0.000)  # due at 14 ms
    line.receive(6, "b", 0.001)  # due at 11 ms: overtakes a
    line.receive(7, "c", 0.002)  # lost
    line.receive(8, "d", 0.003)  # due at 13 ms
    assert line.due(0.0109) == []
    assert line.due(0.011) == ["b"]
    assert line.due(0.0135) == ["d"]
    assert line.due(1.0) == []  # a arrives after d: overtaken
    assert (line.lost_messages, line.overtaken_messages, line.in_flight) == (1, 1, 0)


def test_the_designed_delay_is_the_whole_periods_a_command_acts_later():
    # 8 ms at 250 Hz: a command delayed by exactly 2 periods plus its transport acts from the
    # third tick after its state; 0 without a delay; jitter widens it
    assert LinkConfig(command_delay=0.008).designed_delay_periods(250.0) == 3
    assert LinkConfig().designed_delay_periods(250.0) == 0
    assert LinkConfig(command_delay=0.020, jitter=0.004).designed_delay_periods(50.0) == 2
    assert LinkConfig(state_delay=0.001, command_delay=0.002).designed_delay_periods(1000.0) == 4
