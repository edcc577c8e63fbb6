#!/usr/bin/env bash
# Every scenario of config/scenarios/ through the real node graph (scripts/run_scenario.sh),
# then one markdown table of their metrics: the material of docs/paper-reproduction.md.
#
#   scripts/reproduce_paper.sh [--duration S] [--out DIR]     (default: 80 s, runs/paper)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$ROOT/runs/paper"
duration=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        --duration) duration=(--duration "${2:?--duration needs a value}"); shift 2 ;;
        --out) out="${2:?--out needs a value}"; shift 2 ;;
        *) echo "reproduce_paper: unknown argument '$1'" >&2; exit 2 ;;
    esac
done
scenarios=(constant_slope variable_slope variable_slope_no_saturation variable_slope_smc
           variable_slope_position_hold variable_slope_model_mismatch)
for name in "${scenarios[@]}"; do
    bash "$ROOT/scripts/run_scenario.sh" "$name" "${duration[@]}" --out "$out/$name"
done
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
python3 - "$out" "${scenarios[@]}" > "$out/metrics_table.md" <<'PYEOF'
import json
import sys
from pathlib import Path

out, names = Path(sys.argv[1]), sys.argv[2:]
metrics = {name: json.loads((out / name / "metrics.json").read_text()) for name in names}
print("| metric | " + " | ".join(names) + " |")
print("| --- |" + " --- |" * len(names))
for key in metrics[names[0]]:
    cells = ["null" if metrics[n][key] is None else f"{metrics[n][key]:.4g}" for n in names]
    print(f"| {key} | " + " | ".join(cells) + " |")
PYEOF
cat "$out/metrics_table.md"
echo "[reproduce] figures: $out/<scenario>/plots/"
