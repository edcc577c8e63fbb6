"""Fault injection on the real node graph: killed nodes, rogue commands, parallel runs, a cut link.

Every process runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of its own
test (claimed through pdsr_common.testing) and is stopped by its PID in a ``finally`` even when
the test fails. The measured numbers are printed (``pytest -s``) and are the ones quoted in
docs/reliability.md.

The recorder-killed fault is src/pdsr_bag/test/test_recorder.py::
test_sigkill_keeps_what_was_flushed (not repeated here).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import re
import shutil
import signal
import subprocess
import time
import warnings
from pathlib import Path

import pytest
from dds_profile import dds_environment
from fault_observer import Observer
from graph_and_offline import run_offline
from pdsr_common.testing import RosProcess, node_command, ros_environment, wait_until
from pdsr_driver.config import CommandRules
from pdsr_driver.driver_node import DIAGNOSTICS_PERIOD_S
from pdsr_sim.config_files import base_config_files, load_parameter_files
from pdsr_sim.simulator import PlantConfig, PlantSimulator
from pdsr_sim.slope_profiles import SlopeSample
from pdsr_studies.offline import parameter_files, resolve_scenario
from pdsr_studies.offline import run as offline_run
from repo_paths import CONFIG_DIR, REPO_ROOT

RATE_HZ = 1000.0
PERIOD_S = 1.0 / RATE_HZ
COMMAND_TIMEOUT_S = 0.1  # config/plant.yaml
SAFE_TORQUE = 0.0  # config/plant.yaml
START_TIMEOUT_S = 30.0
EVENT_TIMEOUT_S = 30.0
"""Generous wait for an awaited report or state on a loaded machine; nothing here asserts how
soon it comes (a starved node or observer may take seconds; the latencies are printed)."""
SCENARIO = "constant_slope"


def ros_args(*overrides: str, scenario: str = SCENARIO) -> list[str]:
    """--params-file layering of run_scenario.sh plus ``-p`` overrides."""
    args: list[str] = []
    for path in base_config_files(CONFIG_DIR):
        args += ["--params-file", str(path)]
    args += ["--params-file", str(CONFIG_DIR / "scenarios" / f"{scenario}.yaml")]
    for override in overrides:
        args += ["-p", override]
    return args


REALTIME = ("mode:=realtime", "horizon:=600.0")


class NodeGroup:
    """Nodes of one test on its own domain, started through the harness (stopped by PID at
    teardown, also when the test fails)."""

    def __init__(self, start, domain_id: int, directory: Path) -> None:
        self._start = start
        self.domain_id = domain_id
        self.directory = directory

    def start(self, name: str, package: str, executable: str, *args: str,
              prefix: tuple[str, ...] = ()) -> RosProcess:
        return self._start(name, node_command(package, executable, *args), prefix=prefix)


@pytest.fixture
def processes(ros_processes, ros_domain, tmp_path) -> NodeGroup:
    return NodeGroup(ros_processes, ros_domain, tmp_path)


def kill(process: RosProcess) -> None:
    process.process.send_signal(signal.SIGKILL)
    process.process.wait(timeout=10)


def latest(observer: Observer, name: str, since: float, timeout: float, predicate=None):
    """The first /diagnostics status of ``name`` after ``since`` that satisfies ``predicate``."""
    found = []

    def check() -> bool:
        found[:] = [d for d in observer.diagnostics_of(name, since)
                    if predicate is None or predicate(d)]
        return bool(found)

    assert wait_until(check, timeout), (name, observer.diagnostics_of(name)[-3:])
    return found[0]


def steady_trip(observer: Observer, since: float, timeout: float):
    """Two successive /diagnostics reports of the plant received after ``since`` with the
    watchdog active in both and the same trip count, the second at a later seq: the plant
    applied no command from the first one's seq on (a release and a new trip in between would
    have counted a trip). Judged by the plant's own counters and seq, not by when a lagging
    observer read a state: a transient trip before a kill, read late, is not the kill's."""
    found = []

    def check() -> bool:
        active = [d for d in observer.diagnostics_of("plant", since)
                  if d.values["watchdog_active"] == "True"]
        for first, second in itertools.pairwise(active):
            if first.values["watchdog_trips"] == second.values["watchdog_trips"] and \
                    int(second.values["seq"]) > int(first.values["seq"]):
                found[:] = [first, second]
                return True
        return False

    assert wait_until(check, timeout), observer.diagnostics_of("plant")[-3:]
    return found[0], found[1]


# -- controller killed during a realtime run ----------------------------------------------------
SLOW_SLOPE = "control_rate_hz:=50.0"
"""The constant slope needs no 1 kHz stream (the realtime plant holds the latest sample): the
scheduler runs at 50 Hz so that the 2 cores serve the plant, the controller and the observer."""


@pytest.mark.realtime
def test_controller_sigkill_safe_torque_reported_and_recovered(processes):
    group = processes
    with Observer(group.domain_id, commands=False) as observer:
        group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args(*REALTIME, SLOW_SLOPE))
        first = group.start("tsmc_a", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args(*REALTIME, "min_subscribers:=2"))
        assert wait_until(lambda: len(observer.states) > 2000, START_TIMEOUT_S), plant.output()
        # Normal control before the fault: the controller's torque (never exactly the safe
        # 0.0). Waited for, not judged from the last states: a starved controller can leave
        # the plant under the watchdog for a while (how much is controlled: printed below).
        assert wait_until(lambda: any(applied != SAFE_TORQUE
                                      for _, _, applied in observer.states[-500:]),
                          START_TIMEOUT_S), observer.diagnostics_of("plant")[-2:]
        recent = observer.states[-500:]
        controlled = sum(applied != SAFE_TORQUE for _, _, applied in recent) / len(recent)
        # The lock must name its commander before the kill: the restarted controller takes
        # over by that name (rule 4 of docs/driver-contract.md, "One commander"); the name
        # comes from graph discovery, which a loaded machine can delay past the lock.
        before = latest(observer, "plant", time.monotonic(), EVENT_TIMEOUT_S,
                        lambda d: d.values["commander"] == "/tsmc_node")
        trips_before = int(before.values["watchdog_trips"])

        kill(first)
        killed_at = time.monotonic()
        report = latest(observer, "plant", killed_at, EVENT_TIMEOUT_S,
                        lambda d: d.values["watchdog_active"] == "True"
                        and int(d.values["watchdog_trips"]) > trips_before)
        internal = float(report.values["last_trip_command_age_s"])
        # The observer hears /diagnostics and /plant_state on separate readers: the report of
        # the trip can come before the first safe-torque state it has (a loaded machine).
        def safe_since_kill() -> list[float]:
            return [w for w, _, applied in list(observer.states)
                    if w > killed_at and applied == SAFE_TORQUE]

        assert wait_until(lambda: bool(safe_since_kill()), EVENT_TIMEOUT_S), (
            "no safe-torque plant_state after the watchdog trip", report.values)
        first_safe = safe_since_kill()[0]
        external = first_safe - killed_at
        print(f"\ncontroller SIGKILL: {trips_before} watchdog trips in the "
              f"{len(observer.states) / RATE_HZ:.1f} s before (one at start-up unless the first "
              f"command beat the first period; {100 * controlled:.0f} % of the 500 states "
              f"before controlled); newest command "
              f"{internal * 1e3:.1f} ms old at the trip (plant's clock); first safe-torque state "
              f"seen {external * 1e3:.1f} ms after the SIGKILL (observer); ideal "
              f"{(COMMAND_TIMEOUT_S + PERIOD_S) * 1e3:.0f} ms")
        # Never before the timeout (the plant's own clock). How soon after it depends on the
        # machine's load; it is printed above, and the deadline logic is unit-tested with a
        # fake clock.
        assert internal >= COMMAND_TIMEOUT_S
        assert report.level == 2 and "watchdog" in report.message  # ERROR
        # Still publishing plant_state under the watchdog, all with the safe torque: every
        # state from a steady trip on (judged by seq, not by receipt: a lagging observer may
        # still be reading states of before the kill, or nothing yet).
        trip_seq = int(steady_trip(observer, killed_at, EVENT_TIMEOUT_S)[0].values["seq"])

        def held_states() -> list[tuple[float, int, float]]:
            return [s for s in list(observer.states) if s[1] > trip_seq]

        assert wait_until(lambda: len(held_states()) >= 100, EVENT_TIMEOUT_S), \
            "no plant_state while the watchdog holds the safe torque"
        held = held_states()
        assert all(applied == SAFE_TORQUE for _, _, applied in held)

        restarted = time.monotonic()
        second = group.start("tsmc_b", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        assert wait_until(lambda: observer.states[-1][2] != SAFE_TORQUE, START_TIMEOUT_S), (
            "no control after the restart", observer.diagnostics_of("plant")[-2:],
            observer.diagnostics_of("tsmc")[-2:], plant.output(), second.output())
        resumed_at = next(w for w, _, a in observer.states if w > restarted and a != SAFE_TORQUE)

        def after_resumed() -> list[float]:
            return [a for w, _, a in list(observer.states) if w > resumed_at + 0.5]

        # A second of states after the takeover (waited for, a lagging observer is slow).
        assert wait_until(lambda: len(after_resumed()) >= 1000 and any(
            a != SAFE_TORQUE for a in after_resumed()), EVENT_TIMEOUT_S), len(after_resumed())
        after = after_resumed()
        controlled_after = sum(a != SAFE_TORQUE for a in after) / len(after)
        # A report whose whole period follows the takeover (a report covers the last
        # DIAGNOSTICS_PERIOD_S: one straddling it counts the new controller's commands from
        # before the lock moved to it as foreign) that has the watchdog released: waited for,
        # since a starved new controller can trip it again for a while.
        released = latest(observer, "plant", resumed_at + DIAGNOSTICS_PERIOD_S + 0.1,
                          EVENT_TIMEOUT_S, lambda d: d.values["watchdog_active"] == "False"
                          and d.level != 2)
        uncontrolled = sum(1 for w, _, a in observer.states
                           if killed_at < w < resumed_at and a == SAFE_TORQUE)
        print(f"controller restart: control again {resumed_at - restarted:.2f} s after the "
              f"start; {uncontrolled} states ({uncontrolled * PERIOD_S:.2f} s) under the safe "
              f"torque; afterwards {100 * controlled_after:.1f} % of states controlled; plant "
              f"diagnostics level {released.level} ('{released.message}')")
        rates = [(round(d.wall - killed_at, 1), d.values["rate_last_period_hz"],
                  d.values["late_commands_last_period"]) for d in observer.diagnostics_of("plant")]
        print(f"plant (t after kill [s], steps/s, late/s): {rates}")
        assert controlled_after > 0.0  # control is back (waited for above; the share: printed)
        assert released.values["watchdog_active"] == "False" and released.level != 2, released


# -- plant killed ---------------------------------------------------------------------------------
@pytest.mark.realtime
def test_plant_killed_controller_stops_commanding_and_reports(processes):
    group = processes
    with Observer(group.domain_id, states=False) as observer:
        group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args(*REALTIME, SLOW_SLOPE))
        group.start("tsmc", "pdsr_control", "tsmc_node", *ros_args(*REALTIME))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args(*REALTIME, "min_subscribers:=1"))
        assert wait_until(lambda: len(observer.commands) > 1000, START_TIMEOUT_S), plant.output()
        running = latest(observer, "controller", time.monotonic(), EVENT_TIMEOUT_S)

        kill(plant)
        killed_at = time.monotonic()
        report = latest(observer, "controller", killed_at, EVENT_TIMEOUT_S,
                        lambda d: "no state for" in d.message)
        time.sleep(1.0)
        before = [c for c in observer.commands if c[0] <= killed_at]
        after = [c for c in observer.commands if c[0] > killed_at]
        print(f"\nplant SIGKILL: {len(before)} commands before, {len(after)} after the kill "
              f"(answers to states already in flight); controller diagnostics level "
              f"{running.level} ('{running.message}') -> {report.level}: '{report.message}'")
        # After the kill the controller may only drain the states already queued for it (on a
        # loaded machine these answers can come late, so receipt times split them from the
        # others only roughly; the split above is printed, not asserted): each answers a newer
        # state than the one before, never a state the controller did not get (its own
        # counts), and it then stays silent.
        answered = [seq for _, seq, _ in before + after]
        assert all(b > a for a, b in itertools.pairwise(answered))
        assert max(answered) <= int(report.values["last_seq"])
        assert int(report.values["commands"]) <= int(report.values["states"])
        assert report.level == 1  # WARN
        assert float(report.values["seconds_since_last_state"]) > 0.5
        commands_after = int(report.values["commands"])
        later = latest(observer, "controller", report.wall + 0.5, EVENT_TIMEOUT_S)
        assert int(later.values["commands"]) == commands_after  # silent, and says so
        assert "no state for" in later.message


# -- rogue commands -------------------------------------------------------------------------------
BAD_COMMANDS = (math.nan, math.inf, -math.inf, 1e300, -1e300, 2e6)
"""Non-finite, and beyond plant.max_command_magnitude (1e6 N m): rejected, never applied."""
PLAUSIBLE_BUT_SATURATED = 5.0
"""Finite, within the plausibility bound but beyond actuator.torque_max 1.5: saturated."""
VALID = 0.5


@pytest.mark.realtime
def test_rogue_nan_inf_and_absurd_commands_are_counted_never_applied(processes):
    group = processes
    with Observer(group.domain_id, name="rogue", commands=False) as rogue:
        group.start("slope", "pdsr_sim", "slope_scheduler_node",
                    *ros_args("mode:=realtime", "horizon:=600.0", "control_rate_hz:=200.0"))
        plant = group.start("plant", "pdsr_sim", "plant_node",
                            *ros_args("mode:=realtime", "horizon:=600.0",
                                      "control_rate_hz:=200.0"))
        assert wait_until(lambda: rogue.rogue.get_subscription_count() > 0
                          and len(rogue.states) > 20, START_TIMEOUT_S), plant.output()
        def send(value: float) -> None:
            # Answer the newest state seen: a command answering an older state than
            # plant.max_command_age periods is stale (safe torque) whatever its value.
            rogue.publish_command(value, state_seq=rogue.states[-1][1])
            time.sleep(0.005)

        def send_until_applied(value: float, applied: float) -> None:
            """Keep sending ``value`` until a state shows ``applied`` (a lagging observer's
            newest state can be too old, a starved plant can trip its watchdog meanwhile)."""
            def sent_and_seen() -> bool:
                send(value)
                return any(a == applied for _, _, a in rogue.states[-20:])
            assert wait_until(sent_and_seen, EVENT_TIMEOUT_S, interval=0.0), (
                value, rogue.diagnostics_of("plant")[-1:])

        # A stream at about the plant's rate (the watchdog wants a command every 0.1 s).
        send_until_applied(VALID, VALID)
        sequence = [VALID] * 100
        for value in BAD_COMMANDS:
            sequence += [value] * 10 + [VALID] * 10  # each bad kind held for ~10 periods
        sent_bad = sum(not abs(v) <= 1e6 for v in sequence)
        for value in sequence:
            send(value)
        send_until_applied(PLAUSIBLE_BUT_SATURATED, 1.5)
        # The report that counts every rejected command (the plant may still be reading them
        # when the next report goes out).
        report = latest(rogue, "plant", 0.0, EVENT_TIMEOUT_S,
                        lambda d: int(d.values["rejected_commands"]) >= sent_bad
                        and int(d.values["saturated_commands"]) > 0)
        applied = [a for _, _, a in rogue.states]
        print(f"\nrogue: {sent_bad} bad commands sent, plant counted "
              f"{report.values['rejected_commands']} rejected, "
              f"{report.values['saturated_commands']} saturated ticks; applied torques "
              f"{sorted(set(applied))} over {len(applied)} states")
        assert int(report.values["rejected_commands"]) == sent_bad
        assert all(math.isfinite(a) and -1.0 <= a <= 1.5 for a in applied)
        # VALID and the saturated 1.5 were seen applied by send_until_applied; the states
        # kept since (a bounded list, filled with the safe torque once the test stopped
        # sending) hold nothing else.
        assert set(applied) <= {SAFE_TORQUE, VALID, 1.5}
        assert "rejected" in plant.output()


@pytest.mark.parametrize("command", [*BAD_COMMANDS, 1e6 * (1 + 1e-12)])
def test_simulator_rejects_implausible_commands_in_lockstep(command):
    """The lockstep path (and pdsr_offline) go through PlantSimulator.actuate."""
    sim = PlantSimulator(PlantConfig(commands=CommandRules(safe_torque=-0.25)))
    slope = SlopeSample(0.0, 0.3, 0.0, 0.0)
    assert sim.step(command, slope) == -0.25
    assert sim.rejected_commands == 1 and sim.saturated_commands == 0
    assert sim.step(PLAUSIBLE_BUT_SATURATED, slope) == 1.5
    assert sim.rejected_commands == 1 and sim.saturated_commands == 1


# -- parameters -----------------------------------------------------------------------------------
@pytest.mark.parametrize("package,executable,override,expected", [
    ("pdsr_sim", "plant_node", "plant.max_command_magnitude:=1.0", "plant.max_command_magnitude"),
    ("pdsr_sim", "plant_node", "plant.safe_torque:=3.0", "plant.safe_torque"),
    ("pdsr_sim", "plant_node", "plant.command_timeout:=-0.1", "plant.command_timeout"),
    ("pdsr_control", "tsmc_node", "tsmc.gamma:=-1.0", "tsmc.gamma"),
    ("pdsr_sim", "slope_scheduler_node", "control_rate_hz:=0.0", "control_rate_hz"),
    ("pdsr_bag", "bag_recorder", "bag.flush_period:=5.0", "bag.flush_period"),
])
def test_bad_parameter_at_start_exits_2_naming_it_and_its_range(
        tmp_path, ros_domain, package, executable, override, expected):
    command = node_command(package, executable, *ros_args(override),
                           "-p", f"bag.path:={tmp_path / 'bag'}")
    result = subprocess.run(command, env=ros_environment(ros_domain), capture_output=True,
                            text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output  # one exit code for a refused parameter, every node
    assert expected in output and ("range" in output or "allowed" in output), output
    assert "Traceback" not in output, output


@pytest.mark.parametrize("package,executable,override,expected", [
    ("pdsr_sim", "plant_node", "plant.substep:=4", "'plant.substep' (closest known: "
                                                   "'plant.substeps')"),
    ("pdsr_control", "tsmc_node", "tsmc.gama:=1.0", "'tsmc.gama' (closest known: 'tsmc.gamma')"),
    ("pdsr_sim", "slope_scheduler_node", "profile.amplitud:=0.1",
     "'profile.amplitud' (closest known: 'profile.amplitude')"),
    ("pdsr_bag", "bag_recorder", "bag.flush_periods:=0.5",
     "'bag.flush_periods' (closest known: 'bag.flush_period')"),
])
def test_a_key_no_component_declares_stops_every_node_naming_the_closest(
        tmp_path, ros_domain, package, executable, override, expected):
    """Config files are shared, so a key of another node is fine (the layered files hold the
    keys of every node); a key that no component declares is a typo."""
    command = node_command(package, executable, *ros_args(override),
                           "-p", f"bag.path:={tmp_path / 'bag'}")
    result = subprocess.run(command, env=ros_environment(ros_domain), capture_output=True,
                            text=True, timeout=60,
                            stdin=subprocess.DEVNULL)
    output = result.stdout + result.stderr
    assert result.returncode == 2, output
    fatal = [line for line in output.splitlines() if "FATAL" in line]
    assert len(fatal) == 1 and expected in fatal[0], output
    assert "Traceback" not in output, output


def test_run_time_changes_of_read_only_parameters_are_refused(tmp_path, processes):
    """plant, slope scheduler and recorder parameters are fixed for a run (read-only); the
    controller's run-time validation is src/pdsr_control/test/test_tsmc_node.py."""
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, SetParameters

    group = processes
    group.start("plant", "pdsr_sim", "plant_node", *ros_args("min_subscribers:=5"))
    group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args())
    group.start("recorder", "pdsr_bag", "bag_recorder",
                *ros_args(f"bag.path:={tmp_path / 'bag'}", "bag.topics:=/nothing"))
    cases = {"plant_node": ("plant.safe_torque", 0.0),
             "slope_scheduler_node": ("profile.offset", 0.39269908169872414),
             "bag_recorder": ("bag.flush_period", 0.5)}
    with Observer(group.domain_id, name="parameter_client", states=False,
                  commands=False) as client:
        node = client.node
        for name, (parameter, old) in cases.items():
            setter = node.create_client(SetParameters, f"/{name}/set_parameters")
            getter = node.create_client(GetParameters, f"/{name}/get_parameters")
            assert setter.wait_for_service(timeout_sec=START_TIMEOUT_S), name
            assert getter.wait_for_service(timeout_sec=START_TIMEOUT_S), name
            request = SetParameters.Request(parameters=[Parameter(
                name=parameter, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                                     double_value=0.25))])
            result = call_service(setter, request, name).results[0]
            assert not result.successful, (name, result)
            values = call_service(getter, GetParameters.Request(names=[parameter]), name).values
            assert values[0].double_value == old, name
            print(f"\n{name}: {parameter} := 0.25 refused ('{result.reason}'), {old} kept")


def call_service(client, request, name: str, attempts: int = 3, wait_s: float = 10.0):
    """The response to ``request``, sending it again if none came within ``wait_s``.

    ``wait_for_service`` can return before the server has matched the client's response
    reader; a request answered then is lost (seen on a loaded machine). Both requests here are
    idempotent (a refused set, a get), so sending again is safe.
    """
    for _ in range(attempts):
        future = client.call_async(request)
        if wait_until(future.done, wait_s):
            return future.result()
    raise AssertionError(f"{name}: no response to {type(request).__name__} in {attempts} tries")


# -- two runs at once ------------------------------------------------------------------------------
def _same(x, y) -> bool:
    if isinstance(x, float) and isinstance(y, float):
        return (math.isnan(x) and math.isnan(y)) or math.isclose(x, y, rel_tol=1e-9,
                                                                  abs_tol=1e-12)
    return x == y


def _metrics_close(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)


def test_two_scenario_runs_in_different_domains_do_not_interfere(tmp_path, ros_domains):
    from pdsr_bag.bag_io import read_messages

    duration = 2.0
    scenarios = ("constant_slope", "variable_slope")  # different slopes: cross-talk would show
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    runs = []
    try:
        for scenario in scenarios:
            domain = ros_domains()
            out = tmp_path / scenario
            log = open(tmp_path / f"{scenario}.log", "w")
            runs.append((scenario, out, log, subprocess.Popen(
                ["bash", str(REPO_ROOT / "scripts" / "run_scenario.sh"), scenario,
                 "--duration", str(duration), "--domain", str(domain), "--out", str(out),
                 "--no-figures"],  # bags and metrics are compared
                env=dict(env, ROS_DOMAIN_ID=str(domain)), stdout=log, stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL, start_new_session=True)))
        for scenario, _out, log, process in runs:
            code = process.wait(timeout=240)
            log.flush()
            assert code == 0, (tmp_path / f"{scenario}.log").read_text()[-3000:]
    finally:
        for _scenario, _out, log, process in runs:
            if process.poll() is None:  # the script stops the nodes it started, by PID
                process.send_signal(signal.SIGTERM)
                try:
                    process.wait(timeout=30)
                except subprocess.TimeoutExpired:  # last resort: the session this test created
                    os.killpg(process.pid, signal.SIGKILL)
                    process.wait()
            log.close()
    steps = round(duration * RATE_HZ)
    for scenario, out, _log, _process in runs:
        states = sorted((msg.seq, msg) for *_, msg in read_messages(out / "bag", ["/plant_state"]))
        seqs = [seq for seq, _ in states]
        assert seqs == list(range(steps + 1)), (scenario, len(seqs), seqs[:3], seqs[-3:])
        # Its own samples: the plant trajectory equals the in-process run of its scenario
        # (pdsr_offline's core), sample by sample.
        config_dir = CONFIG_DIR
        parameters = load_parameter_files(parameter_files(
            config_dir, resolve_scenario(scenario, config_dir), []))
        parameters["horizon"] = duration
        series = offline_run(parameters)
        worst = max(max(abs(msg.theta - series["theta"][seq]), abs(msg.x - series["x"][seq]),
                        abs(msg.alpha - series["alpha"][seq])) for seq, msg in states)
        assert worst <= 1e-12, (scenario, worst)
        commands = {msg.state_seq for *_, msg in read_messages(out / "bag", ["/torque_command"])}
        graph = json.loads((out / "metrics.json").read_text())
        offline_out = tmp_path / f"offline_{scenario}"
        run_offline("--scenario", scenario, "--duration", str(duration), "--out",
                    str(offline_out))
        alone = json.loads((offline_out / "metrics.json").read_text())
        missing = steps + 1 - len(commands)
        print(f"\n{scenario}: {len(seqs)} states seq 0..{steps} each once, trajectory = "
              f"offline (max deviation {worst:.1e}); bag lacks {missing} torque_commands; "
              f"metrics {'equal' if _metrics_close(graph, alone) else 'differ'} "
              f"(pdsr_offline)")
        if missing == 0:
            assert _metrics_close(graph, alone), (scenario, graph, alone)
        else:  # the recorder subscribed to /torque_command after the plant had started
            assert commands == set(range(min(commands), steps + 1)), scenario
            warnings.warn(f"{scenario}: recorder start-up race, the first {missing} "
                          "torque_commands are not in the bag (docs/reliability.md)",
                          stacklevel=1)
    constant = {round(msg.alpha, 12) for *_, msg in read_messages(
        runs[0][1] / "bag", ["/plant_state"])}
    assert len(constant) == 1  # no sample of the variable-slope run leaked in


# -- two network namespaces joined by a veth pair --------------------------------------------------
NETNS_A_ADDRESS = "10.200.0.1"
NETNS_B_ADDRESS = "10.200.0.2"
PREFIX = "/30"


def dds_switch(network: str, directory: Path) -> list[str]:
    """``NAME=VALUE`` arguments of ``env`` for the DDS environment of PDSR_NETWORK=network."""
    return [f"{name}={value}" for name, value in dds_environment(network, directory).items()]


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@pytest.fixture
def veth_namespaces():
    """Two fresh network namespaces (plant side A, controller side B) joined by a veth pair,
    10.200.0.1/30 <-> 10.200.0.2/30, no other interface but lo, no default route, no bridge:
    nothing can leave the two namespaces. Deleted at teardown, also on failure."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("iproute2 'ip' is not installed")
    tag = f"{os.getpid() % 100000}"
    ns_a, ns_b = f"pdsr_a_{tag}", f"pdsr_b_{tag}"
    veth_a, veth_b = f"pdsra{tag}", f"pdsrb{tag}"  # <= 15 characters
    created = []
    try:
        for ns in (ns_a, ns_b):
            _ip("netns", "add", ns)
            created.append(ns)
        _ip("link", "add", veth_a, "type", "veth", "peer", "name", veth_b)
        _ip("link", "set", veth_a, "netns", ns_a)
        _ip("link", "set", veth_b, "netns", ns_b)
        for ns, dev, address in ((ns_a, veth_a, NETNS_A_ADDRESS), (ns_b, veth_b, NETNS_B_ADDRESS)):
            _ip("-n", ns, "addr", "add", address + PREFIX, "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
        yield {"a": ns_a, "b": ns_b, "veth_a": veth_a, "veth_b": veth_b}
    finally:
        for ns in created:
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


WATCHDOG_TRIP = re.compile(
    r"no valid torque command within .* \(newest ([\d.]+|inf) s old\): ([^;]*);")
"""A trip line of the plant's log: the newest command's age [s] and the reason."""
STALE_BY_STATE_AGE = "answers a state"
"""In a trip's reason: the newest command arrived in time but answers a state older than
plant.max_command_age periods (a loop that lagged before the cut), not the timeout."""
RELEASED = "torque commands are back: watchdog released"
FIRST_COMMAND = "first torque command received"


@pytest.mark.realtime
def test_loop_across_a_veth_link_and_cutting_it_trips_the_watchdog(veth_namespaces, processes):
    ns = veth_namespaces
    routes = subprocess.run(["ip", "-n", ns["a"], "route", "show"], capture_output=True,
                            text=True, check=True).stdout
    assert "default" not in routes and routes.strip().startswith("10.200.0.0/30"), routes
    group = processes
    # Each side opens its veth end with the cross-host switch (PDSR_NETWORK=IFACE,PEER of
    # scripts/env.sh); the default profile would keep DDS on each namespace's loopback.
    in_a = ("ip", "netns", "exec", ns["a"], "env", *dds_switch(
        f"{ns['veth_a']},{NETNS_B_ADDRESS}", group.directory / "dds_a"))
    in_b = ("ip", "netns", "exec", ns["b"], "env", *dds_switch(
        f"{ns['veth_b']},{NETNS_A_ADDRESS}", group.directory / "dds_b"))
    # Side A: the plant and the slope (host-local to each other); side B: the controller.
    group.start("slope", "pdsr_sim", "slope_scheduler_node", *ros_args(*REALTIME), prefix=in_a)
    tsmc = group.start("tsmc", "pdsr_control", "tsmc_node", *ros_args(*REALTIME), prefix=in_b)
    plant = group.start("plant", "pdsr_sim", "plant_node",
                        *ros_args(*REALTIME, "min_subscribers:=1"), prefix=in_a)
    # The plant starts only once the controller in B subscribes (discovery across the link),
    # and B's commands reach it. A start-up trip before the first command, or a trip in one of
    # the VM's stalls, is possible, so the test only needs the watchdog released before the cut
    # and counts the trips after it.
    assert wait_until(lambda: FIRST_COMMAND in plant.output(), START_TIMEOUT_S), \
        plant.output() + tsmc.output()

    def trips_and_releases() -> tuple[int, int]:
        log = plant.output()
        return len(WATCHDOG_TRIP.findall(log)), log.count(RELEASED)

    time.sleep(2.0)  # the loop keeps running across the link
    assert wait_until(lambda: len(set(trips_and_releases())) == 1, 5.0), plant.output()
    trips_before, released_before = trips_and_releases()
    cut_at = time.monotonic()
    _ip("-n", ns["a"], "link", "set", ns["veth_a"], "down")
    assert wait_until(lambda: trips_and_releases()[0] > trips_before, 5.0), plant.output()
    detected = time.monotonic() - cut_at
    age_text, reason = WATCHDOG_TRIP.findall(plant.output())[trips_before]
    age = float(age_text)
    _ip("-n", ns["a"], "link", "set", ns["veth_a"], "up")
    restored_at = time.monotonic()
    recovered = wait_until(lambda: trips_and_releases()[1] > released_before, 20.0)
    print(f"\nveth: loop across 10.200.0.1 <-> 10.200.0.2; link cut -> watchdog after "
          f"{detected * 1e3:.0f} ms (newest command {age * 1e3:.1f} ms old at the trip); link "
          f"up again -> "
          f"{'released after %.2f s' % (time.monotonic() - restored_at) if recovered else 'no'}")
    if STALE_BY_STATE_AGE not in reason:  # a timeout trip: never before the timeout
        assert age >= COMMAND_TIMEOUT_S, reason  # how soon after: printed
    assert recovered, plant.output()[-2000:]
