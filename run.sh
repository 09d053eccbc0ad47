#!/usr/bin/env bash
# ./run.sh [SCENARIO]
#
# The paper's experiment through the node graph: the ocean, plant and controller
# nodes (and a recorder) started one by one, as `ros2 run` would, for the
# adaptive-robust run and the baseline; each run recorded to
# bags/<scenario>/<mode>; then Figures 3-8 drawn from the bags alone into
# figures/<scenario>/ and the summary table printed. SCENARIO is a shipped name
# (config/<name>.yaml) or a parameters file; default: paper_case. A scenario that
# names an arm (arm_description, e.g. three_link) runs that arm and the n-link law
# through the same graph; its figures are Fig. 3 and a grid of every estimate.
# Exits non-zero if any node failed.
#
# Ctrl-C or SIGTERM stops the run: every node is sent SIGINT and waited for, so the
# recorder drains and closes its bag (it passes `pymcap-cli doctor`) and no node is
# left behind; the exit status is then 130 (SIGINT) or 143 (SIGTERM). A second
# Ctrl-C while stopping cuts the recorder's drain short; a third kills the nodes
# (their bag is then left for `uwarm repair`). Only SIGKILL of this script itself
# leaves the nodes running: then stop them by their process group.
set -euo pipefail
cd "$(dirname "$0")"
# shellcheck source=scripts/setup_venv.sh
source scripts/setup_venv.sh

scenario_arg=${1:-paper_case}
params=$(python -c 'import sys; from uw_arm_sim.experiment.scenario import scenario_path
print(scenario_path(sys.argv[1]).resolve())' "$scenario_arg")
scenario=$(basename "$params" .yaml)
modes=(adaptive_robust baseline)

# Prefer the real ros2cli when it is there and finds this package.
if command -v ros2 >/dev/null 2>&1 && ros2 pkg prefix uw_arm >/dev/null 2>&1; then
    launch=(ros2 run uw_arm)
    echo "[run] starting nodes with: ros2 run uw_arm <executable>" >&2
else
    launch=()
    echo "[run] no ros2 on PATH: starting nodes from $VENV/lib/uw_arm/" >&2
fi

pids=()
start() {  # start EXECUTABLE ARGS...: one node in the background; its pid in $started
    local exe=$1
    shift
    if [ ${#launch[@]} -gt 0 ]; then
        "${launch[@]}" "$exe" "$@" &
    else
        "$VENV/lib/uw_arm/$exe" "$@" &
    fi
    started=$!
    pids+=("$started")
}
wait_for() {  # wait_for PID: its exit status, however often a trapped signal cuts wait short
    local rc
    while :; do
        rc=0
        wait "$1" || rc=$?
        kill -0 "$1" 2>/dev/null || return "$rc"
    done
}
stop() {  # stop PID...: Ctrl-C each, wait for it; returns the worst exit status
    local rc=0 pid
    for pid in "$@"; do kill -INT "$pid" 2>/dev/null || true; done
    for pid in "$@"; do wait_for "$pid" || rc=$?; done
    return "$rc"
}
interrupts=0
on_signal() {  # on_signal INT|TERM: stop every node of the run, then exit 128 + signal
    interrupts=$((interrupts + 1))
    if [ "$interrupts" -gt 1 ]; then  # again, while the first call below still waits
        if [ "$interrupts" -ge 3 ]; then
            echo "[run] $1 again: killing the nodes" >&2
            kill -KILL "${pids[@]}" 2>/dev/null || true
        else
            echo "[run] $1 again: passing it on (the recorder cuts its drain short)" >&2
            kill -INT "${pids[@]}" 2>/dev/null || true
        fi
        return
    fi
    echo "[run] $1: stopping every node (waits for the recorder to close its bag)" >&2
    stop "${pids[@]}" || true
    echo "[run] every node stopped" >&2
    if [ "$1" = TERM ]; then exit 143; fi
    exit 130
}
trap 'on_signal INT' INT
trap 'on_signal TERM' TERM

failed=0
for mode in "${modes[@]}"; do
    bag="bags/$scenario/$mode"
    echo "[run] $scenario / $mode -> $bag" >&2
    pids=()
    start recorder --ros-args -p recorder:bag_path:="$bag" -p recorder:overwrite:=true
    recorder=$started
    start ocean --ros-args --params-file "$params"
    ocean=$started
    start controller --ros-args --params-file "$params" -p controller:mode:="$mode"
    controller=$started
    start plant --ros-args --params-file "$params" -p plant:min_subscriptions:=2
    plant=$started

    plant_rc=0
    wait_for "$plant" || plant_rc=$?
    peers_rc=0
    stop "$controller" "$ocean" || peers_rc=$?
    recorder_rc=0
    stop "$recorder" || recorder_rc=$?
    if [ "$plant_rc" -ne 0 ] || [ "$peers_rc" -ne 0 ] || [ "$recorder_rc" -ne 0 ]; then
        echo "[run] $mode: a node failed (plant $plant_rc, peers $peers_rc," \
            "recorder $recorder_rc)" >&2
        failed=1
    fi
done
trap - INT TERM

bags=()
for mode in "${modes[@]}"; do bags+=("bags/$scenario/$mode"); done
uwarm plot "${bags[@]}" --label "${modes[@]}" --out "figures/$scenario"
exit "$failed"
