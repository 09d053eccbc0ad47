#!/usr/bin/env bash
# ./run.sh [--namespace NAME] [--viz] [SCENARIO]      (./run.sh --help)
#
# The paper's experiment through the node graph: the ocean, plant and controller
# nodes (and a recorder) started one by one, as `ros2 run` would, for the
# adaptive-robust run and the baseline; each run recorded to
# bags/<scenario>/<mode>; then Figures 3-8 drawn from the bags alone into
# figures/<scenario>/ and the summary table printed. SCENARIO is a shipped name
# (config/<name>.yaml) or a parameters file; default: paper_case. A scenario that
# names an arm (arm_description, e.g. three_link) runs that arm and the n-link law
# through the same graph; its figures are Fig. 3 and a grid of every estimate.
# Beside the figures, figures/<scenario>/animation.gif shows the adaptive_robust run's
# arm moving in the water (uwarm animate, from its bag alone). --viz also starts the viz
# node with each run: /viz/markers, the arm's 3D scene for RViz and Foxglove (frame
# world), recorded in the bag too (docs/see_it.md).
#
# --namespace NAME runs the graph under /NAME (every node with -r __ns:=/NAME: its
# topics are /NAME/joint_states, /NAME/clock, ...), beside other graphs on the same
# ROS domain; its bags go to bags/<scenario>/NAME/<mode> (and bags/<scenario>.new/NAME/
# <mode> ... below alike), its figures to figures/<scenario>/NAME/.
#
# The scenario is checked first (python -m uw_arm_sim.experiment.preflight): an
# unknown name, a bad parameter or arm file is one line and exit status 2, before
# any node starts. UWARM_MODES="adaptive_robust baseline true_model" runs those modes
# instead of the two (adaptive and, for a described arm, true_model: the same law on
# the arm's actual parameters, the floor).
#
# A re-run never costs a good bag: each run records into bags/<scenario>.new/<mode>
# and only a run that completed replaces bags/<scenario>/<mode> (the old one is kept
# as bags/<scenario>.previous/<mode>). A run that diverged or stopped early keeps its
# bag as bags/<scenario>.failed/<mode>, says which run stopped, at which step and why,
# and makes the exit status 1. So does a run whose bag is incomplete (a topic short of
# what was published, a message the middleware reported lost: the recorder's verdict),
# naming the topics and counts; its table says "incomplete" for its errors. The figures
# and table of such an attempt (which mark the step) go to figures/<scenario>.failed/, leaving figures/<scenario>/ as it was
# (figures that replace it keep the old ones as figures/<scenario>.previous/). An
# interrupted run's bag is kept as bags/<scenario>.interrupted/<mode>.
#
# Each node runs in a process group of its own (setsid), so a `ros2 run` wrapper and
# its node are signalled together, as a terminal's Ctrl-C does. Ctrl-C, SIGINT or
# SIGTERM to this script stops the run: every node's group is sent SIGINT and waited
# for, so the recorder drains and closes its bag (it passes `pymcap-cli doctor`), no
# node or wrapper is left behind and no further run starts; the exit status is 130
# (SIGINT) or 143 (SIGTERM). A second signal while stopping cuts the recorder's drain
# short; a third kills the nodes (their bag is then left for `uwarm repair`). Started
# with SIGINT ignored (a background job of a script), it starts itself again with
# SIGINT and SIGTERM at their defaults first, so it can still be stopped. Only
# SIGKILL of this script itself leaves the nodes running: stop them by their group.
set -euo pipefail

usage() {
    sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'
}

# bash cannot trap a signal that was ignored when it started: start again with them reset.
reset_signals=()  # how to start a program with SIGINT and SIGTERM at their defaults
if env --default-signal=INT true 2>/dev/null; then reset_signals=(env --default-signal=INT,TERM); fi
if [ -z "${_UWARM_RUN_SH_SIGNALS:-}" ] && [ ${#reset_signals[@]} -gt 0 ]; then
    exec "${reset_signals[@]}" _UWARM_RUN_SH_SIGNALS=1 bash "$0" "$@"
fi
unset _UWARM_RUN_SH_SIGNALS

namespace=""
viz=0
while [ $# -gt 0 ]; do
    case "$1" in
        -h | --help) usage; exit 0 ;;
        --namespace) [ $# -ge 2 ] || { echo "run.sh: --namespace needs a NAME" >&2; exit 2; }
                     namespace=$2; shift 2 ;;
        --namespace=*) namespace=${1#--namespace=}; shift ;;
        --viz) viz=1; shift ;;
        -*) echo "run.sh: unknown option $1 (./run.sh --help)" >&2; exit 2 ;;
        *) break ;;
    esac
done
# a ROS namespace: names of letters, digits and _ (none starting with a digit), / between
ros_ns='^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$'
if [ -n "$namespace" ] && ! [[ "$namespace" =~ $ros_ns ]]; then
    echo "run.sh: --namespace $namespace: not a ROS namespace (names of letters, digits" \
        "and _, / between them, no leading /)" >&2
    exit 2
fi
if [ $# -gt 1 ]; then
    echo "run.sh: one SCENARIO at most, got $#: $* (./run.sh --help)" >&2
    exit 2
fi

cd "$(dirname "$0")"
# shellcheck source=scripts/setup_venv.sh
source scripts/setup_venv.sh

scenario_arg=${1:-paper_case}
read -r -a modes <<< "${UWARM_MODES:-adaptive_robust baseline}"
params=$(python -P -m uw_arm_sim.experiment.preflight "$scenario_arg" "${modes[@]}") || exit 2
scenario=$(basename "$params" .yaml)
# numba compiles the kernels the scenario's nodes call, in the installed package they run
# (-P; cached: ~0.5 s after the first time), so that no node's first step waits for the
# compiler while its peers time out
python -P -c "import sys; from uw_arm_sim.experiment.arm_scenario import arm_name_of; \
from uw_arm_sim.model import kernels, paper_kernels; \
kernels.warm_up() if arm_name_of(sys.argv[1]) else paper_kernels.warm_up()" "$params" \
    || { echo "[run] compiling the kernels failed" >&2; exit 1; }
sub=""         # the namespace's level in bags/
ns_args=()     # the ROS arguments that put a node under the namespace
if [ -n "$namespace" ]; then sub="$namespace/"; ns_args=(-r "__ns:=/$namespace"); fi

# Prefer the real ros2cli when it is there and finds this package.
if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix uw_arm >/dev/null 2>&1; then
    launch=(ros2 run uw_arm)
    echo "[run] starting nodes with: ros2 run uw_arm <executable>" >&2
else
    launch=()
    echo "[run] no ros2 on PATH: starting nodes from $VENV/lib/uw_arm/" >&2
fi

pids=()
start() {  # start EXECUTABLE ARGS...: one node in a session (process group) of its own
    local exe=$1
    shift
    local cmd=("$VENV/lib/uw_arm/$exe")
    if [ ${#launch[@]} -gt 0 ]; then cmd=("${launch[@]}" "$exe"); fi
    # A background job of a script starts with SIGINT ignored: reset it, as a terminal has it.
    setsid "${reset_signals[@]}" "${cmd[@]}" "$@" &
    started=$!
    pids+=("$started")
}
signal_groups() {  # signal_groups SIG PID...: SIG to each node's process group
    local sig=$1 pid
    shift
    for pid in "$@"; do kill "-$sig" -- "-$pid" 2>/dev/null || true; done
}
wait_for() {  # wait_for PID: its exit status, however often a trapped signal cuts wait short
    local rc
    while :; do
        rc=0
        wait "$1" || rc=$?
        kill -0 "$1" 2>/dev/null || break
    done
    # A `ros2 run` wrapper may end before its node: wait for the whole group, then kill it.
    local deadline=$((SECONDS + 40))
    while kill -0 -- "-$1" 2>/dev/null; do
        if [ "$SECONDS" -ge "$deadline" ]; then
            echo "[run] process group $1 still running: killing it" >&2
            kill -KILL -- "-$1" 2>/dev/null || true
            break
        fi
        sleep 0.1
    done
    return "$rc"
}
stop() {  # stop PID...: Ctrl-C each node's group, wait for it; returns the worst exit status
    local rc=0 pid
    signal_groups INT "$@"
    for pid in "$@"; do wait_for "$pid" || rc=$?; done
    return "$rc"
}
mode=""
tailer=""
interrupts=0
on_signal() {  # on_signal INT|TERM: stop every node of the run, then exit 128 + signal
    interrupts=$((interrupts + 1))
    if [ "$interrupts" -gt 1 ]; then  # again, while the first call below still waits
        if [ "$interrupts" -ge 3 ]; then
            echo "[run] $1 again: killing the nodes" >&2
            signal_groups KILL "${pids[@]}"
        else
            echo "[run] $1 again: passing it on (the recorder cuts its drain short)" >&2
            signal_groups INT "${pids[@]}"
        fi
        return
    fi
    echo "[run] $1: stopping every node (waits for the recorder to close its bag)" >&2
    if [ ${#pids[@]} -gt 0 ]; then stop "${pids[@]}" || true; fi
    if [ -n "$tailer" ]; then kill "$tailer" 2>/dev/null || true; fi
    echo "[run] every node stopped; no further run starts" >&2
    if [ -n "$mode" ] && [ -d "bags/$scenario.new/$sub$mode" ]; then
        keep "bags/$scenario.new/$sub$mode" "bags/$scenario.interrupted/$sub$mode"
        echo "[run] the interrupted run's bag: bags/$scenario.interrupted/$sub$mode;" \
            "$(previous_note "bags/$scenario/$sub$mode")" >&2
    fi
    if [ "$1" = TERM ]; then exit 143; fi
    exit 130
}
keep() {  # keep SRC DST: move the bag directory SRC to DST, replacing what was there
    rm -rf "$2"
    mkdir -p "$(dirname "$2")"
    mv "$1" "$2"
    rmdir -p "$(dirname "$1")" 2>/dev/null || true  # bags/<scenario>.new[/NAME]
}
previous_note() {  # previous_note DIR: what is at DIR, for the messages above
    if [ -e "$1" ]; then echo "$1 (an earlier run's) is left as it was"; else echo "no $1"; fi
}
trap 'on_signal INT' INT
trap 'on_signal TERM' TERM

logs=$(mktemp -d "${TMPDIR:-/tmp}/uw_arm_run.XXXXXX")
trap 'rm -rf "$logs"' EXIT
failed=0
stopped=()   # LABEL=WHY for uwarm plot --stopped
plot_bags=()
for mode in "${modes[@]}"; do
    bag_dir="bags/$scenario/$sub$mode"
    new="bags/$scenario.new/$sub$mode"
    echo "[run] $scenario / $mode -> $bag_dir (recording into $new)" >&2
    rm -rf "$new"
    pids=()
    # The run's settings in each node's own section of a copy of the scenario, named by
    # the node's full name (/NAME/plant): rcl's -p names no namespace.
    run_params=$(python -P -m uw_arm_sim.experiment.preflight --write "$params" "$namespace" \
        "$logs/$mode.yaml" controller:mode:="$mode" ocean:min_subscriptions:=2 \
        controller:min_subscriptions:=2 plant:min_subscriptions:=2) || exit 2
    viz_pid=""
    if [ "$viz" -eq 1 ]; then  # first: it takes longest to start, and no peer waits for it
        start viz --ros-args "${ns_args[@]}" -p use_sim_time:=true
        viz_pid=$started
    fi
    # the recorder has no scenario file: -p without a node's name reaches its one node
    start recorder --ros-args "${ns_args[@]}" -p bag_path:="$new" -p overwrite:=true
    recorder=$started
    start ocean --ros-args "${ns_args[@]}" --params-file "$run_params"
    ocean=$started
    start controller --ros-args "${ns_args[@]}" --params-file "$run_params"
    controller=$started
    peers=("$controller" "$ocean" ${viz_pid:+"$viz_pid"})
    # The plant's log is kept to say why a run stopped; tail shows it as it comes.
    plant_log="$logs/$mode.plant.log"
    : > "$plant_log"
    start plant --ros-args "${ns_args[@]}" --params-file "$run_params" > "$plant_log" 2>&1
    plant=$started
    tail -n +1 -f --pid="$plant" "$plant_log" >&2 &
    tailer=$!

    plant_rc=0
    wait_for "$plant" || plant_rc=$?
    peers_rc=0
    stop "${peers[@]}" || peers_rc=$?
    recorder_rc=0
    stop "$recorder" || recorder_rc=$?
    wait "$tailer" 2>/dev/null || true
    tailer=""
    # Every node ended well: is the bag whole? (the recorder's verdict, python -m
    # uw_arm_sim.bag.integrity: a topic short of what was published, a message lost)
    bag_why=""
    if [ "$plant_rc" -eq 0 ] && [ "$peers_rc" -eq 0 ] && [ "$recorder_rc" -eq 0 ]; then
        bag_why=$(python -P -m uw_arm_sim.bag.integrity "$new" 2>&1) || true
    fi
    if [ "$plant_rc" -eq 0 ] && [ "$peers_rc" -eq 0 ] && [ "$recorder_rc" -eq 0 ] \
            && [ -z "$bag_why" ]; then
        kept=""
        if [ -e "$bag_dir" ]; then
            keep "$bag_dir" "bags/$scenario.previous/$sub$mode"
            kept=" (the previous one kept as bags/$scenario.previous/$sub$mode)"
        fi
        keep "$new" "$bag_dir"
        echo "[run] $mode: completed; bag $bag_dir$kept" >&2
        plot_bags+=("$bag_dir")
    elif [ -n "$bag_why" ]; then
        failed=1
        failed_bag="bags/$scenario.failed/$sub$mode"
        if [ -d "$new" ]; then keep "$new" "$failed_bag"; fi
        echo "[run] FAILED: $scenario / $mode: its bag is $bag_why" >&2
        echo "[run] its bag: $failed_bag; $(previous_note "$bag_dir")" >&2
        plot_bags+=("$failed_bag")
    else
        failed=1
        # The plant's own words: "diverged in the step from k to k+1: ...", "stopped at ..."
        why=$(grep -E '\[(ERROR|FATAL)\]' "$plant_log" | tail -n 1 | sed -E 's/^.*\]: //') || true
        if [ -z "$why" ]; then
            why="a node failed (plant exit status $plant_rc, controller/ocean $peers_rc," \
            why="$why recorder $recorder_rc)"
        else
            why="$why (plant exit status $plant_rc)"
        fi
        failed_bag="bags/$scenario.failed/$sub$mode"
        if [ -d "$new" ]; then keep "$new" "$failed_bag"; fi
        echo "[run] FAILED: $scenario / $mode stopped: $why" >&2
        echo "[run] its bag: $failed_bag; $(previous_note "$bag_dir")" >&2
        stopped+=(--stopped "$mode=$why")
        plot_bags+=("$failed_bag")
    fi
done
mode=""

figures="figures/$scenario${namespace:+/$namespace}"
if [ "$failed" -eq 0 ]; then out="$figures.new"; else out="$figures.failed"; fi
rm -rf "$out"
plot_rc=0
# plot's lines name the files it wrote in $out; said once they are where they stay
allow=()  # a failed attempt's bags are plotted as they are (marked, their lost steps shaded)
if [ "$failed" -eq 1 ]; then allow=(--allow-damaged); fi
uwarm plot "${plot_bags[@]}" --label "${modes[@]}" "${stopped[@]}" "${allow[@]}" \
    --out "$out" > "$logs/plot.out" || plot_rc=$?
if [ "$plot_rc" -ne 0 ]; then
    cat "$logs/plot.out"
    echo "[run] uwarm plot failed (exit status $plot_rc); $(previous_note "$figures")" >&2
    exit 1
fi
if [ "$failed" -eq 0 ]; then
    # the animation of the first run (adaptive_robust), beside its figures
    echo "[run] drawing the ${modes[0]} run's animation (uwarm animate)" >&2
    if ! uwarm animate "bags/$scenario/$sub${modes[0]}" --label "${modes[0]}" \
            --out "$out/animation.gif" >> "$logs/plot.out"; then
        cat "$logs/plot.out"
        echo "[run] uwarm animate failed; $(previous_note "$figures")" >&2
        exit 1
    fi
    kept=""
    if [ -e "$figures" ]; then
        keep "$figures" "$figures.previous"
        kept=" (the previous ones kept as $figures.previous/)"
    fi
    keep "$out" "$figures"
    sed "s|$out/|$figures/|g" "$logs/plot.out"
    echo "[run] figures in $figures/$kept" >&2
else
    cat "$logs/plot.out"
    echo "[run] FAILED: a run stopped early or its bag is incomplete (above); its figures" \
        "are in $out/; $(previous_note "$figures")" >&2
fi
exit "$failed"
