#!/usr/bin/env bash
# Start the graph's nodes, each with its parameter file from config/, logging to a run folder.
# Ctrl-C or SIGTERM stops every node within 5 s (SIGINT, then SIGKILL after 4 s).
#
# usage: scripts/start.sh [--run-dir DIR] [--nodes sim,wbic,...] [--domain-id N]
#                         [--no-record] [--open-network] [--param NODE:NAME:=VALUE]...
#   nodes: recorder sim planner mpc wbic phase_manager (default: all of them); pd_stand
#          (a minimal joint-PD controller for tests, instead of wbic)
#   --domain-id: default $ROS_DOMAIN_ID, else the first free id in 1..100 (one graph per id)
#   --open-network: discover nodes on other hosts (default: localhost only)
#   HUMANOID_CPU_PLACEMENT=0: no CPU pinning of the nodes (see 'CPU placement' below)
#   HUMANOID_PLAN_CACHE=DIR: the planner's plan cache ('' = none; default build/plan_cache)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"

run_dir=""
nodes="recorder,sim,planner,mpc,wbic,phase_manager"
record=1
domain_id="${ROS_DOMAIN_ID:-}"
declare -a extra_params=()
need_value() { [ $# -ge 2 ] && [ "${2#--}" = "$2" ] || {
    echo "start.sh: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
    case "$1" in
        --run-dir) need_value "$@"; run_dir="$2"; shift 2 ;;
        --nodes) need_value "$@"; nodes="$2"; shift 2 ;;
        --domain-id) need_value "$@"; domain_id="$2"; shift 2 ;;
        --no-record) record=0; shift ;;
        --open-network) export ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET; shift ;;
        --param) need_value "$@"; extra_params+=("$2"); shift 2 ;;
        -h|--help) sed -n 2,12p "$0" | sed "s/^# \{0,1\}//"; exit 0 ;;
        *) echo "start.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[ "$record" = 1 ] || nodes="$(echo "$nodes" | tr ',' '\n' | grep -vx recorder | paste -sd, -)"

# One graph per domain id: a lock file held (via an open descriptor) while this script lives.
lock_dir="${TMPDIR:-/tmp}/humanoid_ros_domains"
mkdir -p "$lock_dir"
take_domain() {
    exec 9>"$lock_dir/domain_$1.lock"
    flock -n 9
}
if [ -n "$domain_id" ]; then
    if ! [[ "$domain_id" =~ ^[0-9]+$ ]] || [ "$domain_id" -gt 232 ]; then
        echo "start.sh: ROS domain id must be 0..232, not '$domain_id'" >&2; exit 2
    fi
    if ! take_domain "$domain_id"; then
        echo "start.sh: a graph is already running on ROS domain id $domain_id; stop it or" \
             "pick another id (--domain-id)" >&2
        exit 3
    fi
else
    for id in $(seq 1 100); do
        if take_domain "$id"; then domain_id="$id"; break; fi
    done
    [ -n "$domain_id" ] || { echo "start.sh: no free ROS domain id in 1..100" >&2; exit 3; }
fi
export ROS_DOMAIN_ID="$domain_id"

run_dir="${run_dir:-$root/runs/$(date +%Y%m%d_%H%M%S)_$$}"
mkdir -p "$run_dir/logs"
run_dir="$(cd "$run_dir" && pwd)"
# The nodes run in the run folder: what a process writes into its working directory (MuJoCo's
# MUJOCO_LOG.TXT when the simulation goes unstable) lands there, never in the checkout.
cd "$run_dir"
export ROS_LOG_DIR="$run_dir/logs/ros"
echo "$ROS_DOMAIN_ID" > "$run_dir/domain_id"
echo $$ > "$run_dir/start.pid"

module_of() {
    case "$1" in
        sim) echo "humanoid_sim.sim_node sim.yaml" ;;
        planner) echo "humanoid_planner.planner_node planner.yaml" ;;
        mpc) echo "humanoid_mpc.mpc_node mpc.yaml" ;;
        wbic) echo "humanoid_wbic.wbic_node wbic.yaml" ;;
        phase_manager) echo "humanoid_executive.phase_manager_node phase_manager.yaml" ;;
        recorder) echo "humanoid_recording.recorder_node recording.yaml" ;;
        pd_stand) echo "humanoid_sim.pd_stand_node pd_stand.yaml" ;;
        *) return 1 ;;
    esac
}

declare -a pids=()
declare -a names=()
stopping=0
stop_all() {
    [ "$stopping" = 1 ] && return
    stopping=1
    echo "start.sh: stopping ${names[*]}"
    # The recorder goes last, so that it records the others' last words.
    for i in "${!pids[@]}"; do
        [ "${names[$i]}" = recorder ] || kill -INT "${pids[$i]}" 2>/dev/null || true
    done
    # Up to 2 s for the nodes, then up to 2.5 s for the recorder to close its bag: 5 s in all.
    for _ in $(seq 1 20); do
        alive=0
        for i in "${!pids[@]}"; do
            [ "${names[$i]}" = recorder ] && continue
            kill -0 "${pids[$i]}" 2>/dev/null && alive=1
        done
        [ "$alive" = 0 ] && break
        sleep 0.1
    done
    for i in "${!pids[@]}"; do
        [ "${names[$i]}" = recorder ] && kill -INT "${pids[$i]}" 2>/dev/null || true
    done
    for _ in $(seq 1 25); do
        alive=0
        for pid in "${pids[@]}"; do kill -0 "$pid" 2>/dev/null && alive=1; done
        [ "$alive" = 0 ] && break
        sleep 0.1
    done
    for pid in "${pids[@]}"; do kill -KILL "$pid" 2>/dev/null || true; done
    wait 2>/dev/null || true
    echo "start.sh: stopped"
}
trap 'stop_all; exit 0' INT TERM
trap 'stop_all' EXIT

# CPU placement (HUMANOID_CPU_PLACEMENT=0 turns it off): the lock-step pair (the sim and its
# controller) alternate, one of them running at a time, so they share the last CPU; the nodes
# outside the lock-step (recorder, planner, MPC, phase manager), which wake on every state too,
# get the others, and no longer preempt the pair in the middle of a tick. On this 2-core
# machine (vertical jump in the graph, recording on): RTF 0.20 -> 0.27, plan
# 7.3 -> 6.2 s.
ncpu="$(nproc 2>/dev/null || echo 1)"
placement="${HUMANOID_CPU_PLACEMENT:-1}"
if [ "$placement" != 0 ] && [ "$ncpu" -ge 2 ] && command -v taskset > /dev/null; then
    lockstep_cpus="$((ncpu - 1))"
    other_cpus="0-$((ncpu - 2))"
else
    placement=0
fi
launcher() {
    [ "$placement" = 0 ] && return 0
    case "$1" in
        sim|wbic|pd_stand) echo "taskset -c $lockstep_cpus" ;;
        *) echo "taskset -c $other_cpus" ;;
    esac
}

for name in ${nodes//,/ }; do
    spec="$(module_of "$name")" || { echo "start.sh: unknown node '$name'" >&2; exit 2; }
    module="${spec% *}"
    params="$root/config/${spec#* }"
    [ -f "$params" ] || { echo "start.sh: missing parameter file $params" >&2; exit 2; }
    if ! python3 -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('$module') is None)"; then
        echo "start.sh: node '$name' ($module) is not installed" >&2; exit 2
    fi
    declare -a node_args=(--ros-args -r "__node:=${name}_node" --params-file "$params")
    # Sim time unless the node's parameter file says otherwise (the sim owns the clock, the
    # recorder logs receive time like rosbag2, the planner needs no clock): one place to say it.
    grep -q '^ *use_sim_time:' "$params" || node_args+=(-p use_sim_time:=true)
    if [ "$name" = recorder ]; then node_args+=(-p "output:=$run_dir/bag"); fi
    # Plans kept between runs of this clone (config/planner.yaml, plan_cache_dir); set
    # HUMANOID_PLAN_CACHE to another folder, or to '' to plan every run from scratch.
    plan_cache="${HUMANOID_PLAN_CACHE-$root/build/plan_cache}"
    if [ "$name" = planner ] && [ -n "$plan_cache" ]; then
        node_args+=(-p "plan_cache_dir:=$plan_cache")
    fi
    for p in "${extra_params[@]+"${extra_params[@]}"}"; do
        [ "${p%%:*}" = "$name" ] && node_args+=(-p "${p#*:}")
    done
    # (taskset execs python3: $! is the node's pid.)
    $(launcher "$name") python3 -m "$module" "${node_args[@]}" > "$run_dir/logs/$name.log" 2>&1 &
    pids+=($!)
    names+=("$name")
    where=""
    [ "$placement" = 0 ] || where=", CPUs $(launcher "$name" | cut -d' ' -f3)"
    echo "start.sh: $name (pid $!) on ROS domain $ROS_DOMAIN_ID$where, log $run_dir/logs/$name.log"
done
echo "start.sh: graph running in $run_dir; Ctrl-C to stop"

# Stay in the foreground; report a node that dies (the others go to their safe states).
declare -A reported=()
while true; do
    for i in "${!pids[@]}"; do
        if [ -z "${reported[$i]:-}" ] && ! kill -0 "${pids[$i]}" 2>/dev/null; then
            reported[$i]=1
            echo "start.sh: node ${names[$i]} exited; see $run_dir/logs/${names[$i]}.log" >&2
        fi
    done
    sleep 0.2 &
    wait $! || true
done
