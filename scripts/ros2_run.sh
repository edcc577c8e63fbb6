#!/usr/bin/env bash
# Start a package's executable exactly as `ros2 run PKG EXE [ARGS...]` does (there is no ros2
# CLI in the PyPI wheels): look up PKG's prefix in the ament index, then exec
# <prefix>/lib/PKG/EXE with the remaining arguments (including any --ros-args ...).
# Needs the environment of scripts/env.sh.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: scripts/ros2_run.sh PKG EXE [ARGS...]" >&2
    exit 2
fi
pkg="$1"; exe="$2"; shift 2
prefix="$(python3 -c 'import sys
from ament_index_python.packages import PackageNotFoundError, get_package_prefix
try:
    print(get_package_prefix(sys.argv[1]))
except PackageNotFoundError:
    sys.exit(1)' "$pkg")" || { echo "ros2_run: package '$pkg' not found in the ament index (AMENT_PREFIX_PATH); source scripts/env.sh" >&2; exit 1; }
path="$prefix/lib/$pkg/$exe"
if [[ ! -x "$path" ]]; then
    echo "ros2_run: no executable '$exe' in package '$pkg' (looked for $path)" >&2
    exit 1
fi
exec "$path" "$@"
