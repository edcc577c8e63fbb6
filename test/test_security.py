"""Security: an intruder on "another host" cannot join the graph unless the switch asks for it.

"Another host" is a network namespace joined to this one by a veth pair, 10.201.0.1 (here) <->
10.201.0.2 (the intruder), with a /dev/shm of its own (a tmpfs mounted in its mount namespace):
a real other computer shares no shared memory with us. The intruder (intruder_node.py) runs
Fast DDS's built-in transports, as anyone's rclpy would, with ``ROS_STATIC_PEERS=10.201.0.1``:
it knows our address and our domain. The plant runs here in realtime with the environment every
pdsr process gets (config/fastdds_local.xml), then with the cross-host switch
``PDSR_NETWORK=<our veth end>,10.201.0.2``.

The domains come from the test harness. Every process is stopped by its PID and the namespace and
the link are deleted in ``finally``, also when a test fails. Needs root (``ip netns add``);
skipped with the reason otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dds_profile import dds_environment
from fault_observer import Observer
from pdsr_common.testing import RosProcess, node_command, wait_until
from pdsr_sim.config_files import base_config_files
from repo_paths import CONFIG_DIR
from test_faults import latest

HERE_ADDRESS = "10.201.0.1"
INTRUDER_ADDRESS = "10.201.0.2"
PREFIX = "/30"
INTRUDER_TORQUE = 0.777
"""[N m] plausible (inside the actuator limits [-1, 1.5] of the scenario), never the controller's
exact output and not the safe torque 0.0."""
TORQUE_MATCH = 1e-12
START_TIMEOUT_S = 30.0
CONNECT_TIMEOUT_S = 30.0
"""Generous: across the link, discovery and the first sample take about a second (measured)."""
EXPOSURE_S = 10.0
"""How long the intruder tries on the restricted graph; with the switch it connects in about a
second, so ten seconds of nothing is not a slow link."""
PARTICIPANTS = 32
"""maxInitialPeersRange of config/fastdds_local.xml: participant ids whose ports are checked."""
SCENARIO = "constant_slope"
REALTIME = ("mode:=realtime", "horizon:=600.0")
SLOW_SLOPE = "control_rate_hz:=50.0"  # the constant slope needs no 1 kHz stream (test_faults)
FIRST_COMMAND = "first torque command received"
CONTROLLER = "/tsmc_node"
INTRUDER = "/intruder"
INTRUDER_NODE = Path(__file__).resolve().parent / "intruder_node.py"


def ros_args(*overrides: str) -> list[str]:
    """--params-file layering of run_scenario.sh plus ``-p`` overrides."""
    args: list[str] = []
    for path in (*base_config_files(CONFIG_DIR), CONFIG_DIR / "scenarios" / f"{SCENARIO}.yaml"):
        args += ["--params-file", str(path)]
    for override in overrides:
        args += ["-p", override]
    return args


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@pytest.fixture
def other_host():
    """A network namespace with a veth link to this one, 10.201.0.1/30 here (the other test
    of two namespaces, test_faults.py, uses 10.200.0.0/30), and a check that a private
    /dev/shm can be mounted in it. Link and namespace are deleted at teardown."""
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root")
    if shutil.which("ip") is None:
        pytest.skip("iproute2 'ip' is not installed")
    tag = f"{os.getpid() % 100000}"
    ns, here, there = f"pdsr_i_{tag}", f"pdsrh{tag}", f"pdsri{tag}"
    added = subprocess.run(["ip", "netns", "add", ns], capture_output=True, text=True)
    if added.returncode != 0:
        pytest.skip(f"cannot create a network namespace: {added.stderr.strip()}")
    try:
        _ip("link", "add", here, "type", "veth", "peer", "name", there)
        _ip("link", "set", there, "netns", ns)
        _ip("addr", "add", HERE_ADDRESS + PREFIX, "dev", here)
        _ip("link", "set", here, "up")
        _ip("-n", ns, "addr", "add", INTRUDER_ADDRESS + PREFIX, "dev", there)
        _ip("-n", ns, "link", "set", "lo", "up")
        _ip("-n", ns, "link", "set", there, "up")
        if shutil.which("ping"):
            ping = subprocess.run(["ip", "netns", "exec", ns, "ping", "-c", "1", "-W", "5",
                                   HERE_ADDRESS], capture_output=True, text=True)
            assert ping.returncode == 0, f"the veth link carries nothing: {ping.stdout}"
        shm = subprocess.run(["ip", "netns", "exec", ns, "sh", "-c", PRIVATE_SHM + " true"],
                             capture_output=True, text=True)
        if shm.returncode != 0:
            pytest.skip(f"cannot mount a private /dev/shm for the other host: {shm.stderr}")
        yield {"ns": ns, "here": here}
    finally:
        subprocess.run(["ip", "link", "del", here], capture_output=True, timeout=10)
        subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


PRIVATE_SHM = "mount -t tmpfs pdsr_other_host_shm /dev/shm &&"
"""``ip netns exec`` runs the command in a mount namespace of its own: this tmpfs hides the
machine's /dev/shm from the intruder only."""


class Group:
    """Started processes, stopped by PID (reverse order) by ``stop_all``."""

    def __init__(self, directory: Path, domain_id: int) -> None:
        self.directory = directory
        self.domain_id = domain_id
        self.started: list[RosProcess] = []

    def start(self, name: str, command: list[str]) -> RosProcess:
        process = RosProcess(command, self.domain_id, self.directory / f"{name}.log")
        self.started.append(process)
        return process

    def stop_all(self) -> None:
        for process in reversed(self.started):
            process.stop()


@pytest.fixture
def groups(tmp_path):
    created: list[Group] = []

    def make(domain_id: int) -> Group:
        group = Group(tmp_path, domain_id)
        created.append(group)
        return group

    try:
        yield make
    finally:
        for group in created:
            group.stop_all()


def start_plant(group: Group, prefix: tuple[str, ...] = ()) -> RosProcess:
    """The slope scheduler and the realtime plant, here, with ``prefix`` before each command."""
    group.start("slope", [*prefix, *node_command("pdsr_sim", "slope_scheduler_node",
                                                 *ros_args(*REALTIME, SLOW_SLOPE))])
    return group.start("plant", [*prefix, *node_command("pdsr_sim", "plant_node",
                                                        *ros_args(*REALTIME))])


def start_intruder(group: Group, ns: str) -> RosProcess:
    """intruder_node.py on the other host: built-in transports, our address as static peer."""
    return group.start("intruder", [
        "ip", "netns", "exec", ns, "sh", "-c", PRIVATE_SHM + ' exec "$@"', "sh",
        "env", "-u", "FASTRTPS_DEFAULT_PROFILES_FILE", "-u", "FASTDDS_DEFAULT_PROFILES_FILE",
        "ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET", f"ROS_STATIC_PEERS={HERE_ADDRESS}",
        sys.executable, str(INTRUDER_NODE), repr(INTRUDER_TORQUE)])


def intruder_summary(intruder: RosProcess) -> tuple[int, int]:
    """Stop the intruder by PID; (plant states it received, commands it sent)."""
    intruder.stop()
    summary = [line for line in intruder.log_path.read_text().splitlines()
               if line.startswith("intruder: states=")]
    assert summary, intruder.log_path.read_text()
    states, commands = (int(part.split("=")[1]) for part in summary[-1].split()[1:])
    return states, commands


def intruder_torques(observer: Observer, since: float) -> int:
    """plant_state samples since ``since`` whose applied torque is the intruder's."""
    return sum(1 for wall, _, applied in list(observer.states)
               if wall >= since and abs(applied - INTRUDER_TORQUE) < TORQUE_MATCH)


def rtps_ports(domain_id: int) -> set[int]:
    """The well-known RTPS ports of a domain (DDSI-RTPS 2.2, 9.6.1.1, Fast DDS's defaults
    PB=7400, DG=250, PG=2, d0=0, d1=10, d2=1, d3=11): discovery multicast, and per participant
    id the discovery and user unicast ports."""
    base = 7400 + 250 * domain_id
    ports = {base}
    for participant in range(PARTICIPANTS):
        ports |= {base + 10 + 2 * participant, base + 11 + 2 * participant}
    return ports


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of the UDP sockets of process ``pid`` (``ss -ulpn``)."""
    out = subprocess.run(["ss", "-H", "-u", "-a", "-n", "-p"], capture_output=True, text=True,
                         check=True).stdout
    sockets = []
    for line in out.splitlines():
        if f"pid={pid}," in line:
            address, _, port = line.split()[3].rpartition(":")
            sockets.append((address, int(port)))
    return sockets


def test_intruder_on_another_host_receives_nothing_and_commands_nothing(other_host, groups,
                                                                        ros_domain):
    group = groups(ros_domain)
    with Observer(ros_domain, commands=False) as observer:
        plant = start_plant(group)
        assert wait_until(lambda: len(observer.states) > 100, START_TIMEOUT_S), plant.output()
        # Every RTPS port of the domain the plant listens on is bound to the loopback address.
        sockets = udp_sockets(plant.pid)
        listening = [(address, port) for address, port in sockets
                     if port in rtps_ports(ros_domain)]
        print(f"\nplant's UDP sockets (ss): {sorted(sockets)}")
        assert listening, sockets
        assert all(address == "127.0.0.1" for address, _ in listening), listening

        intruder = start_intruder(group, other_host["ns"])
        assert wait_until(lambda: "intruder: spinning" in intruder.output(), START_TIMEOUT_S), \
            intruder.output()
        exposed_at = time.monotonic()
        time.sleep(EXPOSURE_S)
        states, commands = intruder_summary(intruder)
        applied = intruder_torques(observer, exposed_at)
        watched = sum(1 for wall, *_ in list(observer.states) if wall >= exposed_at)
        print(f"intruder for {EXPOSURE_S:.0f} s on the restricted graph: received {states} "
              f"plant states, sent {commands} commands; plant states with its torque: "
              f"{applied} of {watched}")
    assert commands > 0  # it did try
    assert states == 0, intruder.log_path.read_text()
    assert FIRST_COMMAND not in plant.output(), plant.output()
    assert watched > 0 and applied == 0


def test_network_switch_opens_the_named_interface_to_the_other_host(other_host, groups,
                                                                    ros_domain):
    group = groups(ros_domain)
    switch = dds_environment(f"{other_host['here']},{INTRUDER_ADDRESS}", group.directory / "dds")
    with Observer(ros_domain, commands=False) as observer:
        plant = start_plant(group, ("env", *(f"{name}={value}" for name, value in
                                             switch.items())))
        assert wait_until(lambda: len(observer.states) > 100, START_TIMEOUT_S), plant.output()
        sockets = udp_sockets(plant.pid)
        listening = {address for address, port in sockets if port in rtps_ports(ros_domain)}
        assert listening == {"127.0.0.1", HERE_ADDRESS}, sockets

        intruder = start_intruder(group, other_host["ns"])
        started = time.monotonic()
        # The link works: the intruder hears the plant ...
        assert wait_until(lambda: "first plant_state received" in intruder.output(),
                          CONNECT_TIMEOUT_S), intruder.output()
        connected = time.monotonic() - started
        # ... and with no controller here, the plant obeys it (the door the one-commander rule
        # keeps shut while a real controller holds control).
        assert wait_until(lambda: FIRST_COMMAND in plant.output(), CONNECT_TIMEOUT_S), \
            plant.output()
        assert wait_until(lambda: intruder_torques(observer, started) > 0, CONNECT_TIMEOUT_S)
        states, commands = intruder_summary(intruder)
        print(f"\nwith PDSR_NETWORK={other_host['here']},{INTRUDER_ADDRESS}: intruder received "
              f"plant_state {connected:.1f} s after its start; {states} states, {commands} "
              f"commands sent, {intruder_torques(observer, started)} plant states with its torque")
    assert states > 0


def test_with_the_switch_the_intruder_is_rejected_while_the_controller_holds_control(
        other_host, groups, ros_domain):
    group = groups(ros_domain)
    switch = dds_environment(f"{other_host['here']},{INTRUDER_ADDRESS}", group.directory / "dds")
    prefix = ("env", *(f"{name}={value}" for name, value in switch.items()))
    with Observer(ros_domain, commands=False) as observer:
        group.start("tsmc", [*prefix, *node_command("pdsr_control", "tsmc_node",
                                                    *ros_args(*REALTIME))])
        group.start("slope", [*prefix, *node_command("pdsr_sim", "slope_scheduler_node",
                                                     *ros_args(*REALTIME, SLOW_SLOPE))])
        plant = group.start("plant", [*prefix, *node_command(
            "pdsr_sim", "plant_node", *ros_args(*REALTIME, "min_subscribers:=2"))])
        latest(observer, "plant", 0.0, START_TIMEOUT_S,
               lambda d: d.values.get("commander") == CONTROLLER)

        intruder = start_intruder(group, other_host["ns"])
        started = time.monotonic()
        # Connected (it hears the plant across the link) and commanding ...
        assert wait_until(lambda: "first plant_state received" in intruder.output(),
                          CONNECT_TIMEOUT_S), intruder.output()
        # ... rejected, counted and named, while the controller keeps the lock.
        report = latest(observer, "plant", started, CONNECT_TIMEOUT_S,
                        lambda d: INTRUDER in d.values.get("foreign_nodes", ""))
        assert report.level == 2 and INTRUDER in report.message, report  # ERROR
        assert report.values["commander"] == CONTROLLER
        # The foreign count grows (waited for: a starved intruder may send nothing for a
        # report or two).
        later = latest(observer, "plant", report.wall + 1.5, START_TIMEOUT_S,
                       lambda d: int(d.values["foreign_commands"])
                       > int(report.values["foreign_commands"]))
        states, commands = intruder_summary(intruder)
        applied = intruder_torques(observer, started)
        print(f"\nwith PDSR_NETWORK and a controller holding control: the intruder received "
              f"{states} states, sent {commands} commands; {later.values['foreign_commands']} "
              f"foreign commands counted, {applied} plant states with its torque")
    assert int(later.values["foreign_commands"]) > int(report.values["foreign_commands"]) > 0
    assert later.values["commander"] == CONTROLLER
    assert f"second commander {INTRUDER} rejected" in plant.output(), plant.output()
    assert states > 0 and applied == 0
