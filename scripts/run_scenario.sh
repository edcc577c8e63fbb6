#!/usr/bin/env bash
# Run one of the paper's scenarios through the real node graph: plant_node, slope_scheduler_node,
# tsmc_node and bag_recorder as separate ROS 2 processes over DDS (or, with --composed, as nodes of
# one pdsr_bringup container process, still over DDS), recorded to an MCAP bag, then plotted and
# measured with pdsr_plot.
#
#   scripts/run_scenario.sh NAME|PATH [--duration S] [--mode lockstep|realtime]
#                           [--controller NAME] [--out DIR] [--domain ID] [--composed]
#                           [--rt-priority N] [--cpu-latency-us US] [--max-late PCT]
#                           [--no-figures] [-h|--help]
#
# NAME is a file of config/scenarios/ (without .yaml) or a path to a scenario file; options go
# before or after it, as `--opt VALUE` or `--opt=VALUE`. The ROS domain is --domain, else an
# exported ROS_DOMAIN_ID, else one of the run's own (10 + PID % 90); the script prints how to
# listen to the run from another terminal. --rt-priority N: the realtime.priority of the run's
# nodes (SCHED_FIFO where permitted, 0: normal scheduling; docs/reliability.md).
# --cpu-latency-us US: their realtime.cpu_latency_us (hold the CPUs' wake-up latency at most US
# while they run, where permitted; -1: no request, the default).
# A realtime run ends with the plant's timing summary (late share, watchdog trips after the
# first command, round trips, skipped periods; also in metrics.json) and exits 3, "completed,
# degraded", when more than --max-late % (default 2) of its steps were late, the watchdog
# tripped after the first command or periods were skipped, or when the bag lacks states the
# plant published (named with their number); bag, figures and metrics are written all the same. Exit 1: a run that failed; 2: bad arguments.
# Output: DIR/bag/, DIR/plots/*.png, DIR/metrics.json, DIR/logs/*.log, DIR/parameters.yaml.
# --no-figures: metrics.json without the figures (pdsr_plot --no-figures; DIR/plots/ stays empty).
# Each node is resolved through the ament index as `ros2 run` does (scripts/ros2_run.sh) and
# gets the same --params-file layering as pdsr_offline (docs/architecture.md). After the plant's
# horizon every node gets SIGINT; one that has not stopped 6 s later (it first waits up to 3.5 s
# for the recorder to acknowledge its last samples; the recorder: 10 s, it closes the bag) gets
# SIGTERM, then SIGKILL. A node killed after a finished run is reported and
# the run still closes (the bag of a recorder killed or crashed is reindexed), plots and
# measures its bag.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
usage() { sed -n '7,10p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "run_scenario: $*" >&2; exit 2; }
exported_domain="${ROS_DOMAIN_ID:-}"   # before env.sh, which sets a default

scenario="" duration="" mode="" controller="" out="" domain="" composed=0 rt_priority="" max_late=""
cpu_latency=""
figures=1
while [[ $# -gt 0 ]]; do
    arg="$1"; shift
    value=""
    if [[ "$arg" == --*=* ]]; then value="${arg#*=}"; arg="${arg%%=*}"; set -- "$value" "$@"; fi
    case "$arg" in
        -h|--help) usage; exit 0 ;;
        --composed) composed=1 ;;
        --no-figures) figures=0 ;;
        --duration|--mode|--controller|--out|--domain|--rt-priority|--max-late|--cpu-latency-us)
            [[ $# -ge 1 && ( -n "$value" || "$1" != --* ) ]] || die "$arg needs a value"
            value="$1"; shift
            case "$arg" in
                --duration) duration="$value" ;; --mode) mode="$value" ;;
                --controller) controller="$value" ;; --out) out="$value" ;;
                --domain) domain="$value" ;; --rt-priority) rt_priority="$value" ;;
                --max-late) max_late="$value" ;; --cpu-latency-us) cpu_latency="$value" ;;
            esac ;;
        -*) die "unknown argument '$arg' (see --help)" ;;
        *) [[ -z "$scenario" ]] || die "one scenario only, got '$scenario' and '$arg'"
           scenario="$arg" ;;
    esac
done
[[ -n "$scenario" ]] || { usage >&2; exit 2; }

if [[ -f "$scenario" ]]; then
    scenario_file="$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")"
    name="$(basename "$scenario" .yaml)"
elif [[ -f "$ROOT/config/scenarios/$scenario.yaml" ]]; then
    scenario_file="$ROOT/config/scenarios/$scenario.yaml"
    name="$scenario"
else
    die "no scenario '$scenario' (known: $(cd "$ROOT/config/scenarios" && ls -- *.yaml | sed 's/\.yaml$//' | tr '\n' ' '))"
fi
[[ -z "$duration" || "$duration" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--duration must be a positive number of seconds, got '$duration'"
[[ -z "$mode" || "$mode" == lockstep || "$mode" == realtime ]] || die "--mode must be lockstep or realtime, got '$mode'"
[[ -z "$controller" || "$controller" =~ ^[A-Za-z_][A-Za-z0-9_]*$ ]] || die "--controller must be a controller name (tsmc, smc or a plug-in), got '$controller'"
[[ -z "$domain" || ( "$domain" =~ ^[0-9]+$ && "$domain" -le 232 ) ]] || die "--domain must be 0..232, got '$domain'"
[[ -z "$max_late" || "$max_late" =~ ^[0-9]+([.][0-9]+)?$ ]] || die "--max-late must be a percentage >= 0, got '$max_late'"
[[ -z "$rt_priority" || ( "$rt_priority" =~ ^[0-9]+$ && "$rt_priority" -le 99 ) ]] || die "--rt-priority must be 0..99 (0: normal scheduling), got '$rt_priority'"
[[ -z "$cpu_latency" || "$cpu_latency" == -1 || ( "$cpu_latency" =~ ^[0-9]{1,9}$ ) ]] || die "--cpu-latency-us must be a number of microseconds >= 0, or -1 (no request), got '$cpu_latency'"
if [[ -z "$domain" && -n "$exported_domain" ]]; then
    [[ "$exported_domain" =~ ^[0-9]+$ && "$exported_domain" -le 232 ]] \
        || die "exported ROS_DOMAIN_ID must be 0..232, got '$exported_domain'"
    domain="$exported_domain"
fi
out="${out:-$ROOT/runs/$name${controller:+-$controller}}"
[[ ! -e "$out/bag" ]] || die "$out/bag exists already; choose another --out or remove it"

bash "$ROOT/scripts/setup.sh" >/dev/null
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
if [[ -n "$controller" ]]; then  # the registered laws (docs/controllers.md)
    registered="$(python3 -c 'from pdsr_control.plugins import controller_names; print(" ".join(controller_names()))')"
    [[ " $registered " == *" $controller "* ]] || die "--controller must be a registered controller (${registered// /, }), got '$controller'"
fi
# The exported or given domain, else one of the run's own so that parallel runs don't hear each
# other.
export ROS_DOMAIN_ID="${domain:-$(( 10 + $$ % 90 ))}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

mkdir -p "$out/logs" "$out/plots"
out="$(cd "$out" && pwd)"
summary="$out/realtime_summary.json"   # the plant writes it at the end of a realtime run
rm -f "$summary"
overrides="$out/overrides.yaml"
{
    echo "# Command-line overrides of scripts/run_scenario.sh (last in the layering)."
    echo "/**:"
    echo "  ros__parameters:"
    [[ -n "$duration" ]] && echo "    horizon: $duration"
    [[ -n "$mode" ]] && echo "    mode: $mode"
    [[ -n "$controller" ]] && echo "    controller: $controller"
    [[ -n "$rt_priority" ]] && echo "    realtime.priority: $((10#$rt_priority))"
    if [[ -n "$cpu_latency" ]]; then
        [[ "$cpu_latency" != -1 ]] && cpu_latency=$((10#$cpu_latency))
        echo "    realtime.cpu_latency_us: $cpu_latency"
    fi
    echo "    bag.path: $out/bag"
} > "$overrides"
# The base files in layering order: config/layers.txt (the one list), then the scenario and the
# command-line overrides.
param_files=()
while read -r layer; do
    layer="${layer%%#*}"; layer="${layer//[[:space:]]/}"
    [[ -z "$layer" ]] && continue
    [[ -f "$ROOT/config/$layer" ]] || die "config/layers.txt lists $layer, which does not exist"
    param_files+=("$ROOT/config/$layer")
done < "$ROOT/config/layers.txt"
param_files+=("$scenario_file" "$overrides")
# Checked before anything starts, with the loader pdsr_offline uses (pdsr_common.config_files):
# a YAML error (file and line), an unknown key or a refused value (e.g. a string for a number)
# is one line and exit 2; an empty file is a warning.
python3 -m pdsr_common.config_files "${param_files[@]}" || exit 2
ros_params=()
for file in "${param_files[@]}"; do ros_params+=(--params-file "$file"); done
printf '%s\n' "${param_files[@]}" > "$out/parameter_files.txt"

declare -A pids=()
STOP_GRACE_S=6          # a node has this long after SIGINT (then SIGTERM), then SIGKILL: the
                        # flush of its last samples (node_main.FLUSH_TIMEOUT_S) and teardown
RECORDER_GRACE_S=10     # the recorder closes the bag (summary, metadata) after SIGINT
declare -A stop_signal=()   # the last signal stop_all had to send to each node
stop_all() {
    # Stop the named processes this script started, by PID: SIGINT, then SIGTERM, then SIGKILL,
    # each after GRACE seconds (first argument) without exit.
    local grace="$1"; shift
    local name pid sig tries
    for sig in INT TERM KILL; do
        for name in "$@"; do
            pid="${pids[$name]:-}"
            if [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null; then
                kill -"$sig" "$pid" 2>/dev/null && stop_signal[$name]=$sig || true
            fi
        done
        for (( tries = 0; tries < grace * 10; tries++ )); do
            local alive=0
            for name in "$@"; do
                pid="${pids[$name]:-}"
                [[ -n "$pid" ]] && kill -0 "$pid" 2>/dev/null && alive=1
            done
            [[ $alive == 0 ]] && return 0
            sleep 0.1
        done
    done
}
cleanup() {
    if [[ ${#pids[@]} -gt 0 ]]; then stop_all "$STOP_GRACE_S" "${!pids[@]}"; fi
}
trap cleanup EXIT
trap 'echo "run_scenario: interrupted" >&2; exit 130' INT TERM

start() {
    local name="$1" pkg="$2" exe="$3"; shift 3
    "$ROOT/scripts/ros2_run.sh" "$pkg" "$exe" --ros-args "${ros_params[@]}" "$@" \
        > "$out/logs/$name.log" 2>&1 &
    pids[$name]=$!
}
check_alive() {
    local name
    for name in "$@"; do
        if ! kill -0 "${pids[$name]}" 2>/dev/null; then
            local code=0
            wait "${pids[$name]}" || code=$?
            unset "pids[$name]"
            echo "run_scenario: node '$name' died (exit $code); last lines of $out/logs/$name.log:" >&2
            tail -n 15 "$out/logs/$name.log" >&2
            exit 1
        fi
    done
}

listen_hint() {
    # Beside a realtime run a watcher listens best-effort: a reliable one that lags makes the
    # plant serve it (docs/reliability.md, "Watching a realtime run").
    local qos=""
    [[ "$mode" == realtime ]] && qos=" --qos-reliability best_effort"
    echo "[run] listen from another terminal: source scripts/env.sh; export ROS_DOMAIN_ID=$ROS_DOMAIN_ID; ros2 topic echo /plant_state$qos"
}
wait_for_plant() {
    # Show the plant's progress lines (from LOG) while process NAME runs; then its exit code.
    local name="$1" log="$2" progress started=$SECONDS
    while kill -0 "${pids[$name]}" 2>/dev/null; do
        [[ $# -gt 2 ]] && check_alive "${@:3}"
        progress="$(grep -o 't = [0-9.]* s.*' "$log" 2>/dev/null | tail -n 1 || true)"
        printf '\r[run] %4d s wall  %s' "$(( SECONDS - started ))" "$progress"
        sleep 1
    done
    echo
    plant_code=0
    wait "${pids[$name]}" || plant_code=$?
    unset "pids[$name]"
    if [[ $plant_code != 0 ]]; then
        echo "run_scenario: node '$name' failed (exit $plant_code); last lines of $log:" >&2
        tail -n 15 "$log" >&2
        exit 1
    fi
}

run_composed() {
    # One process: the container constructs every node before it serves any, so the recorder
    # (constructed last) subscribes to all topics before the plant's first step. The
    # node-specific parameters of the separate layout's -p go in /NODE: keys.
    local composed_params="$out/composed.yaml"
    printf '%s\n' "# Node-specific parameters of the composed run (scripts/run_scenario.sh)." \
        "/plant_node:" "  ros__parameters:" "    min_subscribers: 2" \
        "    plant.summary_path: $summary" \
        "/bag_recorder:" "  ros__parameters:" "    use_sim_time: true" > "$composed_params"
    echo "[run] scenario $name (composed, domain $ROS_DOMAIN_ID) -> $out"
    listen_hint
    "$ROOT/scripts/ros2_run.sh" pdsr_bringup container tsmc_node slope_scheduler_node plant_node \
        bag_recorder --ros-args "${ros_params[@]}" --params-file "$composed_params" \
        > "$out/logs/container.log" 2>&1 &
    pids[container]=$!
    wait_for_plant container "$out/logs/container.log"
}

run_separate() {
echo "[run] scenario $name (domain $ROS_DOMAIN_ID) -> $out"
listen_hint
start bag_recorder pdsr_bag bag_recorder -p use_sim_time:=true
start tsmc_node pdsr_control tsmc_node
start slope_scheduler_node pdsr_sim slope_scheduler_node
# Start the plant only once the recorder records the streams of the other nodes and their
# writers have matched it (each logs "publisher TOPIC matched ..."; pdsr_common.publisher_matches),
# or the bag would miss their first samples. Before the plant starts, the recorder is their only
# subscriber in this graph.
RECORDER_READY_TIMEOUT_S=30
for (( waited = 0; ; waited++ )); do
    check_alive bag_recorder tsmc_node slope_scheduler_node
    ready=1
    for topic in /torque_command /controller_state /slope_state; do
        grep -q "recording $topic " "$out/logs/bag_recorder.log" 2>/dev/null || ready=0
    done
    for topic in /torque_command /controller_state; do
        grep -q "publisher $topic matched" "$out/logs/tsmc_node.log" 2>/dev/null || ready=0
    done
    grep -q "publisher /slope_state matched" "$out/logs/slope_scheduler_node.log" 2>/dev/null || ready=0
    [[ $ready == 1 ]] && break
    if (( waited >= RECORDER_READY_TIMEOUT_S * 10 )); then
        echo "run_scenario: node 'bag_recorder' did not subscribe to, and match, the graph's topics within ${RECORDER_READY_TIMEOUT_S} s (see $out/logs/)" >&2
        exit 1
    fi
    sleep 0.1
done
# The plant waits for the controller and the recorder on plant_state before its first step.
start plant_node pdsr_sim plant_node -p min_subscribers:=2 -p "plant.summary_path:=$summary"

wait_for_plant plant_node "$out/logs/plant_node.log" bag_recorder tsmc_node slope_scheduler_node
check_alive bag_recorder tsmc_node slope_scheduler_node
# The run is complete: from here on a node that will not stop is reported, not fatal.
stop_all "$STOP_GRACE_S" tsmc_node slope_scheduler_node
stop_all "$RECORDER_GRACE_S" bag_recorder
for node in tsmc_node slope_scheduler_node bag_recorder; do
    code=0; wait "${pids[$node]}" || code=$?; unset "pids[$node]"
    [[ $node == bag_recorder ]] && recorder_code=$code
    sig="${stop_signal[$node]:-INT}"
    if [[ $sig != INT ]]; then
        warnings+=("node '$node' did not stop on SIGINT and was stopped with SIG$sig (exit $code) after the plant had finished; see $out/logs/$node.log")
    elif [[ $code != 0 ]]; then
        warnings+=("node '$node' exited $code at shutdown after the plant had finished; see $out/logs/$node.log")
    fi
done
}

warnings=()
recorder_code=0   # the separate recorder's exit code (the container's recorder closes in-process)
if [[ $composed == 1 ]]; then run_composed; else run_separate; fi
for warning in "${warnings[@]}"; do echo "run_scenario: warning: $warning" >&2; done
if [[ "${stop_signal[bag_recorder]:-INT}" == KILL || $recorder_code != 0 ]]; then
    # The recorder did not close the bag (killed, or it crashed): rebuild the summary and the
    # metadata from what it flushed. The repaired file goes beside the recorded one
    # ($out/bag/bag.reindexed.mcap) and metadata.yaml names it, so $out/bag reads it below.
    echo "[run] the recorder did not close its bag (exit $recorder_code): reindexing it" >&2
    bag_reindex "$out/bag"
fi
echo "[run] bag closed: $out/bag"

plot_options=()
[[ $figures == 1 ]] || plot_options+=(--no-figures)
pdsr_plot "$out/bag" --labels "$name" --out "$out/plots" --metrics "$out/metrics.json" \
    ${plot_options[@]+"${plot_options[@]}"}
# The health gate of a realtime run (docs/reliability.md, "Health gate"): prints the plant's
# summary, adds it to metrics.json, exit 3 when degraded.
gate=0
if [[ -f "$summary" ]]; then
    python3 -m pdsr_driver.run_summary "$summary" --metrics "$out/metrics.json" \
        ${max_late:+--max-late "$max_late"} || gate=$?
    if [[ $gate != 0 && $gate != 3 ]]; then
        echo "run_scenario: the plant's realtime summary $summary could not be read" >&2; exit 1
    fi
    # Every state the plant published must be in the bag: a starved recorder loses samples
    # silently (docs/reliability.md, "Recorder losses").
    recording=0
    python3 -m pdsr_bag.stream_check "$out/bag" --summary "$summary" --topic /plant_state \
        --metrics "$out/metrics.json" || recording=$?
    if [[ $recording != 0 && $recording != 3 ]]; then
        echo "run_scenario: could not count the recorded states of $out/bag" >&2; exit 1
    fi
    if [[ $recording == 3 ]]; then gate=3; fi
fi
python3 - "$out/metrics.json" <<'PYEOF'
import json, sys
metrics = json.load(open(sys.argv[1]))
flat = {}
for key, value in metrics.items():
    if isinstance(value, dict):
        flat.update({f"{key}.{inner}": item for inner, item in value.items()})
    else:
        flat[key] = value
width = max(map(len, flat))
for key, value in flat.items():
    print(f"  {key:<{width}}  {value if not isinstance(value, float) else f'{value:.6g}'}")
PYEOF
if [[ $figures == 1 ]]; then echo "[run] figures: $out/plots"; else echo "[run] figures: none (--no-figures)"; fi
if [[ ${#warnings[@]} -gt 0 ]]; then
    echo "[run] done, with ${#warnings[@]} warning(s) above: the bag, figures and metrics are complete"
fi
if [[ $gate == 3 ]]; then
    echo "[run] completed, degraded (exit 3): the bag, figures and metrics are written; see the realtime and recording summaries above" >&2
    exit 3
fi
