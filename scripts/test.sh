#!/usr/bin/env bash
# The project's test command: set-up if needed, then ruff and pytest over src/*/test and test/.
#   scripts/test.sh [PYTEST ARGS...]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
source scripts/env.sh
echo "[test] ruff check"
ruff check src test scripts benchmarks
echo "[test] pytest"
exec python -m pytest src test "$@"
