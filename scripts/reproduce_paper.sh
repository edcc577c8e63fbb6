#!/usr/bin/env bash
# Every scenario of config/scenarios/ through the real node graph (scripts/run_scenario.sh),
# then one markdown table of their metrics: the material of docs/paper-reproduction.md.
#
#   scripts/reproduce_paper.sh [--duration S] [--out DIR] [--domain ID] [-h|--help]
#
# Default: the paper's 80 s per scenario, runs/paper (roughly 10-15 minutes of lockstep graph runs on
# 2 cores). Options in any order (`--opt VALUE` or `--opt=VALUE`). The ROS domain is --domain,
# else an exported ROS_DOMAIN_ID, else one of each run's own.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '5,9p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "reproduce_paper: $*" >&2; exit 2; }
exported_domain="${ROS_DOMAIN_ID:-}"   # before env.sh, which sets a default
out="$ROOT/runs/paper"
duration=() domain=()
while [[ $# -gt 0 ]]; do
    arg="$1"; shift
    if [[ "$arg" == --*=* ]]; then set -- "${arg#*=}" "$@"; arg="${arg%%=*}"; fi
    case "$arg" in
        -h|--help) usage; exit 0 ;;
        --duration|--out|--domain)
            [[ $# -ge 1 && "$1" != --* ]] || die "$arg needs a value"
            case "$arg" in
                --duration) duration=(--duration "$1") ;;
                --domain) domain=(--domain "$1") ;;
                --out) out="$1" ;;
            esac
            shift ;;
        *) die "unknown argument '$arg' (see --help)" ;;
    esac
done
[[ ${#domain[@]} -gt 0 || -z "$exported_domain" ]] || domain=(--domain "$exported_domain")
scenarios=(constant_slope variable_slope variable_slope_no_saturation variable_slope_smc
           variable_slope_position_hold variable_slope_model_mismatch)
# A run that completed degraded (run_scenario.sh exit 3: a realtime run whose health gate
# failed) does not stop the others; the script then exits 3 too. Any other failure stops it.
degraded=()
run_scenario() {
    local code=0
    bash "$ROOT/scripts/run_scenario.sh" "$@" || code=$?
    if [[ $code == 3 ]]; then degraded+=("$1"); elif [[ $code != 0 ]]; then exit "$code"; fi
}
for name in "${scenarios[@]}"; do
    run_scenario "$name" "${duration[@]}" "${domain[@]}" --out "$out/$name"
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
for key in [k for k, v in metrics[names[0]].items() if not isinstance(v, dict)]:
    cells = ["null" if metrics[n][key] is None else f"{metrics[n][key]:.4g}" for n in names]
    print(f"| {key} | " + " | ".join(cells) + " |")
PYEOF
cat "$out/metrics_table.md"
echo "[reproduce] figures: $out/<scenario>/plots/"
if [[ ${#degraded[@]} -gt 0 ]]; then
    echo "[reproduce] completed, degraded (exit 3): ${degraded[*]}; see the realtime summaries above" >&2
    exit 3
fi
