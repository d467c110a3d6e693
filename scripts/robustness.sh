#!/usr/bin/env bash
# Robustness campaign: N seeded trials per motion with the sim perturbed (link masses +-5 %,
# ground friction 0.6-1.0, joint position noise, contact-timing jitter) and the planner and
# controllers not told. Prints the benchmark table (scripts/benchmark_table.py: per motion the
# success rate, wall time of a run, plan solve time, real-time factor, landing error); each
# trial's run folder stays under OUT, with OUT/table.txt and OUT/benchmark.json.
#
# usage: scripts/robustness.sh [--trials N] [--out DIR] [--closed-loop] MOTION [MOTION...]
# Runs are sequential (each graph already uses both cores); every run has its own domain id.
# --closed-loop: each trial through scripts/dev/closed_loop.py (the same libraries, messages and
# perturbations in one process, ~5x faster, the plan solved once per motion) instead of the
# graph; the table says which.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
trials=10
closed_loop=0
out="$root/runs/robustness_$(date +%Y%m%d_%H%M%S)"
declare -a motions=()
need_value() { [ $# -ge 2 ] && [ "${2#--}" = "$2" ] || {
    echo "robustness.sh: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
    case "$1" in
        --trials) need_value "$@"; trials="$2"; shift 2 ;;
        --out) need_value "$@"; out="$2"; shift 2 ;;
        --closed-loop) closed_loop=1; shift ;;
        -h|--help) sed -n 2,12p "$0" | sed "s/^# \{0,1\}//"; exit 0 ;;
        --*) echo "robustness.sh: unknown option $1" >&2; exit 2 ;;
        *) motions+=("$1"); shift ;;
    esac
done
[ "${#motions[@]}" -gt 0 ] || { echo "robustness.sh: name at least one motion" >&2; exit 2; }
[[ "$trials" =~ ^[0-9]+$ ]] && [ "$trials" -ge 1 ] || {
    echo "robustness.sh: --trials must be a positive integer" >&2; exit 2; }
mkdir -p "$out"
if [ "$closed_loop" = 1 ]; then
    "$root/scripts/setup.sh" > "$out/setup.log" 2>&1 || {
        cat "$out/setup.log" >&2; echo "robustness.sh: set-up failed" >&2; exit 1; }
    # shellcheck disable=SC1091
    . "$root/scripts/env.sh"
fi
trial() {  # motion seed -> exit status of one perturbed trial
    if [ "$closed_loop" = 1 ]; then
        python3 "$root/scripts/dev/closed_loop.py" "$1" --out "$out/${1}_seed$2" --seed "$2" \
            --perturb --plan-cache "$out/plans"
    else
        "$root/scripts/run_motion.sh" "$1" --out "$out/${1}_seed$2" --seed "$2" --perturb \
            --no-report
    fi
}
kind=$([ "$closed_loop" = 1 ] && echo "closed loop (scripts/dev/closed_loop.py)" || echo "graph")
echo "robustness: $trials perturbed trials per motion, $kind; runs in $out"
for motion in "${motions[@]}"; do
    for seed in $(seq 1 "$trials"); do
        if trial "$motion" "$seed" > "$out/${motion}_seed$seed.log" 2>&1; then
            echo "  $motion seed $seed: success"
        else
            echo "  $motion seed $seed: failed ($(tail -n 1 "$out/${motion}_seed$seed.log"))"
        fi
    done
done
# The table (success rate, wall time of a run, plan solve time, RTF, landing error per
# motion) from the trials' report.json files: also DIR/table.txt and DIR/benchmark.json.
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
python3 "$root/scripts/benchmark_table.py" "$out" \
    --title "robustness: $trials perturbed trials per motion, $kind"
