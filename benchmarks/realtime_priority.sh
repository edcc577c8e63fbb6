#!/usr/bin/env bash
# Realtime runs with and without SCHED_FIFO under busy loops: the late share, the watchdog trips
# after the first command, the round trip p99 and run_scenario.sh's exit code (3: degraded),
# with the load (`uptime`) at the end of each run. docs/performance.md, "Realtime priority".
#
#   benchmarks/realtime_priority.sh [--scenario NAME] [--duration S] [--busy N]
#                                   [--priorities "50 0"] [--composed] [--watch [--watch-qos Q]
#                                   [--watch-record-priority N]] [--repeat N]
#                                   [--cpu-latency-us US] [--out DIR]
#
# Default: variable_slope_implicit_250hz, 20 s, 2 busy loops `( while :; do :; done ) &`
# (started and stopped by PID), priorities 50 then 0, separate processes, runs/rt_priority.
# --watch: `ros2 topic echo /plant_state`, `ros2 topic hz /plant_state` and `ros2 bag record -a`
# run beside each run (started before it, stopped by PID after it); --watch-qos: echo's and hz's
# --qos-reliability (auto, reliable, best_effort; default auto); --watch-record-priority N: the
# watcher's `ros2 bag record -a --rt-priority N` (default 0: normal). --repeat N: N runs of each
# priority (directories ...-run1 ... -runN; default 1, no suffix). --cpu-latency-us US: passed
# to run_scenario.sh (realtime.cpu_latency_us; default: none passed, no request). Each run also
# reports the share of CPU time the hypervisor took from this machine during it (steal,
# /proc/stat).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '6,20p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "realtime_priority: $*" >&2; exit 2; }
scenario=variable_slope_implicit_250hz duration=20 busy=2 priorities="50 0" layout=() watch=0 watch_qos=auto repeat=1 record_priority=0
latency_args=()
out="$ROOT/runs/rt_priority"
while [[ $# -gt 0 ]]; do
    arg="$1"; shift
    if [[ "$arg" == --*=* ]]; then set -- "${arg#*=}" "$@"; arg="${arg%%=*}"; fi
    case "$arg" in
        -h|--help) usage; exit 0 ;;
        --composed) layout=(--composed) ;;
        --watch) watch=1 ;;
        --scenario|--duration|--busy|--priorities|--out|--watch-qos|--repeat|--watch-record-priority|--cpu-latency-us)
            [[ $# -ge 1 ]] || die "$arg needs a value"
            case "$arg" in
                --scenario) scenario="$1" ;; --duration) duration="$1" ;;
                --busy) busy="$1" ;; --priorities) priorities="$1" ;; --out) out="$1" ;;
                --watch-qos) watch_qos="$1" ;; --repeat) repeat="$1" ;;
                --watch-record-priority) record_priority="$1" ;;
                --cpu-latency-us) latency_args=(--cpu-latency-us "$1") ;;
            esac
            shift ;;
        *) die "unknown argument '$arg' (see --help)" ;;
    esac
done
[[ "$busy" =~ ^[0-9]+$ ]] || die "--busy must be a number of loops, got '$busy'"
[[ "$repeat" =~ ^[1-9][0-9]*$ ]] || die "--repeat must be a number of runs >= 1, got '$repeat'"
[[ "$record_priority" =~ ^[0-9]+$ ]] || die "--watch-record-priority must be 0..99, got '$record_priority'"

# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 10 + $$ % 90 ))}" ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
busy_pids=() watcher_pids=()
# The aggregate cpu line of /proc/stat: user nice system idle iowait irq softirq steal [ticks].
cpu_ticks() { awk '$1 == "cpu" { print $2 + $3 + $4 + $5 + $6 + $7 + $8 + $9, $9; exit }' /proc/stat; }
steal_share() {  # "TOTAL0 STEAL0" "TOTAL1 STEAL1" -> steal in % of all CPU time between them
    awk -v a="$1" -v b="$2" 'BEGIN { split(a, x, " "); split(b, y, " ");
        t = y[1] - x[1]; printf "%.0f %%", (t > 0 ? 100 * (y[2] - x[2]) / t : 0) }'
}
stop_watchers() {
    local pid tries
    for pid in "${watcher_pids[@]}"; do kill -INT "$pid" 2>/dev/null || true; done
    for (( tries = 0; tries < 100; tries++ )); do
        local alive=0
        for pid in "${watcher_pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [[ $alive == 0 ]] && break
        sleep 0.1
    done
    for pid in "${watcher_pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
    watcher_pids=()
}
stop_all() {
    local pid
    stop_watchers
    for pid in "${busy_pids[@]}"; do kill "$pid" 2>/dev/null || true; done
}
trap stop_all EXIT
trap 'exit 130' INT
trap 'exit 143' TERM   # so that the EXIT trap stops the busy loops on a signal too
for (( i = 0; i < busy; i++ )); do
    ( while :; do :; done ) &
    busy_pids+=($!)
done
echo "[rt_priority] $busy busy loop(s): PIDs ${busy_pids[*]:-none}; $(nproc) cores"
mkdir -p "$out"
for priority in $priorities; do
for (( run = 1; run <= repeat; run++ )); do
    suffix=""; [[ $watch == 1 ]] && suffix="-watch-$watch_qos"
    [[ $repeat -gt 1 ]] && suffix="$suffix-run$run"
    run_out="$out/${scenario}${layout:+-composed}-prio$priority$suffix"
    rm -rf "$run_out" "$run_out-watch_bag"
    if [[ $watch == 1 ]]; then
        # echo and hz need the topic's type: they start with the plant's first state.
        started="starting at t = 0"
        ( until grep -qs "$started" "$run_out/logs/plant_node.log" "$run_out/logs/container.log"
          do sleep 0.2; done; exec ros2 topic echo /plant_state --qos-reliability "$watch_qos" ) > "$run_out-echo.log" 2>&1 &
        watcher_pids+=($!)
        ( until grep -qs "$started" "$run_out/logs/plant_node.log" "$run_out/logs/container.log"
          do sleep 0.2; done; exec ros2 topic hz /plant_state --qos-reliability "$watch_qos" ) > "$run_out-hz.log" 2>&1 &
        watcher_pids+=($!)
        ros2 bag record -a --rt-priority "$record_priority" -o "$run_out-watch_bag" > "$run_out-record.log" 2>&1 & watcher_pids+=($!)
    fi
    load_start="$(uptime | sed 's/.*load average: //')" ticks_start="$(cpu_ticks)"
    code=0
    bash "$ROOT/scripts/run_scenario.sh" "$scenario" --mode realtime --duration "$duration" \
        --rt-priority "$priority" "${layout[@]}" "${latency_args[@]}" --out "$run_out" > "$run_out.log" 2>&1 || code=$?
    load="$(uptime | sed 's/.*load average: //')" steal="$(steal_share "$ticks_start" "$(cpu_ticks)")"
    [[ $watch == 1 ]] && stop_watchers
    line="$(grep -h '^\[run\] realtime:' "$run_out.log" || echo "no summary (see $run_out.log)")"
    rms="$(python3 -c "import json,sys; print(json.load(open(sys.argv[1])).get('rms_error_after_1s'))" "$run_out/metrics.json" 2>/dev/null || echo "?")"
    echo "[rt_priority] priority $priority: exit $code, load $load_start at the start, $load at the end, steal $steal, rms_error_after_1s $rms"
    # The nodes' one scheduling line each (pdsr_common.realtime_scheduling): what was granted.
    grep -ho 'SCHED_FIFO [0-9]*, memory [a-z]*\|could not get SCHED_FIFO [0-9]*\|CPU wake-up latency held at <= [0-9]* us\|could not hold the CPU wake-up latency' "$run_out"/logs/*.log 2>/dev/null \
        | sort | uniq -c | sed 's/^ */    scheduling: /' || echo "    scheduling: no request logged (normal priority)"
    echo "    ${line#\[run\] realtime: }"
    grep -h '^\[run\] recording:' "$run_out.log" | sed 's/^\[run\] /    /' || true
    if [[ $watch == 1 ]]; then  # the watcher's own bag, counted the same way
        python3 -m pdsr_bag.stream_check "$run_out-watch_bag" --summary "$run_out/realtime_summary.json" 2>/dev/null \
            | sed 's/^\[run\] recording: /    ros2 bag record: /' || true
        grep -ho 'SCHED_FIFO [0-9]*, memory [a-z]*\|could not get SCHED_FIFO [0-9]*' "$run_out-record.log" \
            | sed 's/^/    ros2 bag record scheduling: /' || true
    fi
done
done
