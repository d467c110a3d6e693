#!/usr/bin/env bash
# Robustness campaign: N seeded trials per motion with the sim perturbed (link masses +-5 %,
# ground friction 0.6-1.0, joint position noise, contact-timing jitter) and the planner and
# controllers not told. Prints a success table; each trial's run folder stays under OUT.
#
# usage: scripts/robustness.sh [--trials N] [--out DIR] MOTION [MOTION...]
# Runs are sequential (each graph already uses both cores); every run has its own domain id.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
trials=10
out="$root/runs/robustness_$(date +%Y%m%d_%H%M%S)"
declare -a motions=()
while [ $# -gt 0 ]; do
    case "$1" in
        --trials) trials="$2"; shift 2 ;;
        --out) out="$2"; shift 2 ;;
        -h|--help) sed -n 2,7p "$0"; exit 0 ;;
        --*) echo "robustness.sh: unknown option $1" >&2; exit 2 ;;
        *) motions+=("$1"); shift ;;
    esac
done
[ "${#motions[@]}" -gt 0 ] || { echo "robustness.sh: name at least one motion" >&2; exit 2; }
[[ "$trials" =~ ^[0-9]+$ ]] && [ "$trials" -ge 1 ] || {
    echo "robustness.sh: --trials must be a positive integer" >&2; exit 2; }
mkdir -p "$out"
printf '%-20s %8s %8s\n' motion success trials | tee "$out/table.txt"
for motion in "${motions[@]}"; do
    ok=0
    for seed in $(seq 1 "$trials"); do
        if "$root/scripts/run_motion.sh" "$motion" --out "$out/${motion}_seed$seed" \
                --seed "$seed" --perturb --no-report > "$out/${motion}_seed$seed.log" 2>&1; then
            ok=$((ok + 1))
        fi
    done
    printf '%-20s %8d %8d\n' "$motion" "$ok" "$trials" | tee -a "$out/table.txt"
done
