"""``ros2 run PKG EXE [ARGS...]``: exec ``<prefix of PKG>/lib/PKG/EXE`` from the ament index."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from pdsr_cli.graph import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("package_name", help="Name of the ROS package")
    parser.add_argument("executable_name", help="Name of the executable")
    parser.add_argument("argv", nargs=argparse.REMAINDER,
                        help="Pass arbitrary arguments to the executable")


def executables(prefix: Path, package: str) -> list[str]:
    folder = prefix / "lib" / package
    if not folder.is_dir():
        return []
    return sorted(p.name for p in folder.iterdir() if p.is_file() and os.access(p, os.X_OK))


def run(args: argparse.Namespace) -> int:
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = Path(get_package_prefix(args.package_name))
    except (PackageNotFoundError, ValueError):
        raise CliError(f"Package '{args.package_name}' not found (AMENT_PREFIX_PATH; source "
                       "scripts/env.sh)") from None
    path = prefix / "lib" / args.package_name / args.executable_name
    if not (path.is_file() and os.access(path, os.X_OK)):
        known = executables(prefix, args.package_name)
        raise CliError(f"No executable found ('{args.executable_name}' in package "
                       f"'{args.package_name}'; it has: {', '.join(known) or 'none'})")
    os.execv(str(path), [str(path), *args.argv])
    return 0  # not reached
