#!/usr/bin/env bash
# Soak: N consecutive `scripts/run_scenario.sh variable_slope --duration S --mode realtime` runs
# (default 20 x 2 s); each must exit 0 and leave its six figures and metrics.json.
#   bash benchmarks/soak_run_scenario.sh [--runs N] [--duration S] [--composed] [-h|--help]
# Prints one line per run and a summary; writes results/soak_run_scenario.json. Domain: an
# exported ROS_DOMAIN_ID, else 58. Outputs in a temporary folder, removed at the end.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "soak: $*" >&2; exit 2; }
runs=20 duration=2 layout=()
while [[ $# -gt 0 ]]; do
    case "$1" in
        -h|--help) usage; exit 0 ;;
        --runs) [[ "${2:-}" =~ ^[0-9]+$ ]] || die "--runs needs a number"; runs="$2"; shift 2 ;;
        --duration) [[ -n "${2:-}" ]] || die "--duration needs a value"; duration="$2"; shift 2 ;;
        --composed) layout=(--composed); shift ;;
        *) die "unknown argument '$1' (see --help)" ;;
    esac
done
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-58}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
figures=(output tracking_error control_input disturbance position control_zoom)
passed=0 warned=0 started=$SECONDS
for (( i = 1; i <= runs; i++ )); do
    out="$work/run$i" code=0
    bash "$ROOT/scripts/run_scenario.sh" variable_slope --duration "$duration" --mode realtime \
        "${layout[@]}" --out "$out" > "$work/run$i.log" 2>&1 || code=$?
    missing=0
    for f in "${figures[@]}"; do [[ -s "$out/plots/$f.png" ]] || missing=$((missing + 1)); done
    [[ -s "$out/metrics.json" ]] || missing=$((missing + 1))
    warning=""
    grep -q "warning:" "$work/run$i.log" && { warned=$((warned + 1)); warning=" (warnings: $(grep -c 'warning:' "$work/run$i.log"))"; }
    if [[ $code == 0 && $missing == 0 ]]; then passed=$((passed + 1)); fi
    echo "[soak] run $i/$runs: exit $code, missing outputs $missing$warning"
    [[ $code == 0 ]] || tail -n 5 "$work/run$i.log" | sed 's/^/    /'
done
load="$(cut -d' ' -f1-3 /proc/loadavg)"
echo "[soak] $passed of $runs runs exited 0 with every figure; $warned had warnings; $(( SECONDS - started )) s; load $load"
mkdir -p "$ROOT/results"
printf '{"runs": %d, "passed": %d, "with_warnings": %d, "duration_s": %s, "wall_s": %d, "loadavg": "%s", "composed": %s}\n' \
    "$runs" "$passed" "$warned" "$duration" "$(( SECONDS - started ))" "$load" \
    "$([[ ${#layout[@]} -gt 0 ]] && echo true || echo false)" > "$ROOT/results/soak_run_scenario.json"
[[ $passed == "$runs" ]]
