#!/usr/bin/env python3
"""The DDS environment of every pdsr process: this machine only, or one named network.

    python3 scripts/dds_profile.py exports [--network IFACE[,PEER...]] [--dir DIR]

prints the shell ``export`` lines that scripts/env.sh evaluates. Without ``--network`` they load
``config/fastdds_local.xml`` (shared memory and UDP on the loopback interface only) and clear
``ROS_STATIC_PEERS``. With ``--network IFACE[,PEER...]`` (the ``PDSR_NETWORK`` switch) they load
a copy of that profile whose UDP allowlist also holds IFACE, written to
``DIR/fastdds_network_IFACE.xml``, and set ``ROS_STATIC_PEERS`` to the PEERs (addresses or host
names of the other computers).

Tests and benchmarks import :func:`dds_environment`; standard library only, no ROS.
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from pathlib import Path

LOCAL_PROFILE = Path(__file__).resolve().parent.parent / "config" / "fastdds_local.xml"
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""Fast DDS 2.x (the PyPI wheels) reads the first, Fast DDS 3.x the second."""
LOOPBACK_ENTRY = '<interface name="lo"/>'
INTERFACE_NAME = re.compile(r"[A-Za-z0-9_.:@-]{1,15}")
"""Linux interface names: at most 15 characters (IFNAMSIZ - 1), no '/' or white space."""
PEER_NAME = re.compile(r"[A-Za-z0-9_.:-]{1,253}")


def parse_network(spec: str) -> tuple[str, tuple[str, ...]]:
    """``IFACE[,PEER...]`` -> (interface, peers); ValueError naming the bad part."""
    interface, *peers = spec.split(",")
    if not INTERFACE_NAME.fullmatch(interface) or interface in (".", ".."):
        raise ValueError(f"PDSR_NETWORK: '{interface}' is not a network interface name "
                         f"(expected IFACE[,PEER...], e.g. eth0,192.168.1.20)")
    if interface == "lo":
        raise ValueError("PDSR_NETWORK: 'lo' is open already; name the interface to the other "
                         "computer")
    for peer in peers:
        if not PEER_NAME.fullmatch(peer):
            raise ValueError(f"PDSR_NETWORK: peer '{peer}' is not an address or host name")
    return interface, tuple(peers)


def network_profile_xml(interface: str) -> str:
    """The local profile with ``interface`` added to the UDP allowlist (loopback stays open)."""
    text = LOCAL_PROFILE.read_text()
    if text.count(LOOPBACK_ENTRY) != 1:
        raise RuntimeError(f"{LOCAL_PROFILE}: expected one '{LOOPBACK_ENTRY}' allowlist entry")
    indent = re.search(r"\n([ \t]*)" + re.escape(LOOPBACK_ENTRY), text).group(1)
    text = text.replace(LOOPBACK_ENTRY,
                        f'{LOOPBACK_ENTRY}\n{indent}<interface name="{interface}"/>')
    declaration, rest = text.split("\n", 1)
    return (f"{declaration}\n<!-- Written by scripts/dds_profile.py for PDSR_NETWORK: "
            f"{LOCAL_PROFILE.name} with interface {interface} opened too. -->\n{rest}")


def dds_environment(network: str | None = None, directory: Path | None = None) -> dict[str, str]:
    """The environment variables that restrict a process's DDS traffic.

    ``network=None``: this machine only. ``network="IFACE[,PEER...]"``: also IFACE, discovering
    the PEERs; the profile is written into ``directory`` (required then).
    """
    if network is None:
        profile, peers = LOCAL_PROFILE, ()
    else:
        interface, peers = parse_network(network)
        if directory is None:
            raise ValueError("dds_environment: a network profile needs a directory to go in")
        directory.mkdir(parents=True, exist_ok=True)
        profile = directory / f"fastdds_network_{interface}.xml"
        profile.write_text(network_profile_xml(interface))
    env = dict.fromkeys(PROFILE_VARIABLES, str(profile))
    env["ROS_STATIC_PEERS"] = ";".join(peers)
    return env


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dds_profile.py", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    exports = sub.add_parser("exports", help="print the export lines of scripts/env.sh")
    exports.add_argument("--network", metavar="IFACE[,PEER...]",
                         help="also open this interface and discover these peers")
    exports.add_argument("--dir", type=Path, help="where the network profile is written")
    args = parser.parse_args(argv)
    try:
        if args.network is not None:
            interface = parse_network(args.network)[0]
            if not (Path("/sys/class/net") / interface).exists():
                raise ValueError(f"PDSR_NETWORK: no network interface '{interface}' on this "
                                 f"machine (see `ip link`)")
        env = dds_environment(args.network, args.dir)
    except (ValueError, OSError) as error:
        print(f"dds_profile: {error}", file=sys.stderr)
        return 2
    for name, value in env.items():
        print(f"export {name}={shlex.quote(value)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
