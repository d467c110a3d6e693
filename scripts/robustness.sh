#!/usr/bin/env bash
# Robustness campaign: N seeded trials per motion with the sim perturbed (link masses +-5 %,
# ground friction 0.6-1.0, joint position noise, contact-timing jitter) and the planner and
# controllers not told. A thin wrapper of scripts/campaign.py (--grid default: each motion at
# its default parameters, seeds 1..N), which runs the trials as Ray tasks (local, or on a
# cluster with --address) and prints its table (OUT/campaign.txt, OUT/campaign.json); then the
# benchmark table (scripts/benchmark_table.py: per motion the success rate, wall time of a run,
# plan solve time, real-time factor, landing error; OUT/table.txt, OUT/benchmark.json). Each
# trial's run folder stays under OUT.
#
# usage: scripts/robustness.sh [--trials N] [--out DIR] [--closed-loop] [--parallel N]
#                              [--address ADDR] MOTION [MOTION...]
# Every graph has its own ROS domain id; --parallel N trials at once (default: the machine's
# CPUs / 2 for graph trials, its CPUs for closed-loop ones). --closed-loop: each trial through
# scripts/dev/closed_loop.py (the same libraries, messages and perturbations in one process, ~5x
# faster) instead of the graph; the table says which. docs/campaigns.md has the cluster mode.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
trials=10
out="$root/runs/robustness_$(date +%Y%m%d_%H%M%S)"
declare -a motions=()
declare -a options=()
need_value() { [ $# -ge 2 ] && [ "${2#--}" = "$2" ] || {
    echo "robustness.sh: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
    case "$1" in
        --trials) need_value "$@"; trials="$2"; shift 2 ;;
        --out) need_value "$@"; out="$2"; shift 2 ;;
        --closed-loop) options+=(--closed-loop); shift ;;
        --parallel|--address) need_value "$@"; options+=("$1" "$2"); shift 2 ;;
        -h|--help) sed -n 2,16p "$0" | sed "s/^# \{0,1\}//"; exit 0 ;;
        --*) echo "robustness.sh: unknown option $1" >&2; exit 2 ;;
        *) motions+=("$1"); shift ;;
    esac
done
[ "${#motions[@]}" -gt 0 ] || { echo "robustness.sh: name at least one motion" >&2; exit 2; }
[[ "$trials" =~ ^[0-9]+$ ]] && [ "$trials" -ge 1 ] || {
    echo "robustness.sh: --trials must be a positive integer" >&2; exit 2; }
kind="graph"
for option in "${options[@]+"${options[@]}"}"; do
    [ "$option" = --closed-loop ] && kind="closed loop (scripts/dev/closed_loop.py)"
done
status=0
"$root/scripts/campaign.py" "${motions[@]}" --grid default --seeds "$trials" --first-seed 1 \
    --out "$out" "${options[@]+"${options[@]}"}" \
    --title "robustness: $trials perturbed trials per motion, $kind" || status=$?
[ "$status" -le 1 ] || exit "$status"      # 1: a trial failed (in the tables), 2: bad request
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
python3 "$root/scripts/benchmark_table.py" "$out" \
    --title "robustness: $trials perturbed trials per motion, $kind"
