#!/usr/bin/env bash
# Several motions in one graph session, one after the other without a reset: each starts from
# wherever the previous one left the robot standing (the phase manager moves the plan there).
# Records one bag; judges each motion from it (scripts/evaluate.py --motion-index).
#
# usage: scripts/run_sequence.sh [--out DIR] [--settle S] MOTION[:NAME=VALUE,...] ...
#   e.g. scripts/run_sequence.sh --out /tmp/seq spin180 spin180 forward_jump:distance=0.4
#   flat-scene motions only (a box scene's plan is fixed in the world: see docs/interfaces.md)
# Writes DIR/bag/, DIR/execute_<i>_<motion>.json, DIR/report_<i>_<motion>.json; prints one
# line per motion; exit 0 only if every motion succeeded.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
usage() { sed -n 2,10p "$0" | sed 's/^# \{0,1\}//'; }
out=""
settle=2.5
declare -a motions=()
while [ $# -gt 0 ]; do
    case "$1" in
        --out) out="$2"; shift 2 ;;
        --settle) settle="$2"; shift 2 ;;
        -h|--help) usage; exit 0 ;;
        -*) echo "run_sequence.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
        *) motions+=("$1"); shift ;;
    esac
done
[ ${#motions[@]} -ge 1 ] || { usage >&2; exit 2; }
"$root/scripts/setup.sh" > /dev/null 2>&1 || { echo "run_sequence.sh: set-up failed" >&2; exit 1; }
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
out="${out:-$root/runs/sequence_$(date +%Y%m%d_%H%M%S)}"
[ ! -e "$out/bag" ] || { echo "run_sequence.sh: $out/bag exists (pick --out)" >&2; exit 2; }
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cd "$out"
# shellcheck source=scripts/graph_session.sh
. "$root/scripts/graph_session.sh"
start_graph run_sequence.sh "$out" --run-dir "$out"
index=0
for item in "${motions[@]}"; do
    motion="${item%%:*}"
    declare -a exec_args=("$motion" --settle "$settle" --require-recorder
                          --result "$out/execute_${index}_${motion}.json")
    if [ "$item" != "$motion" ]; then
        IFS=',' read -r -a pairs <<< "${item#*:}"
        for p in "${pairs[@]}"; do exec_args+=(--param "$p"); done
    fi
    set +e
    python3 "$root/scripts/execute_motion.py" "${exec_args[@]}" >> "$out/execute.log" 2>&1
    set -e
    index=$((index + 1))
done
stop_graph
trap - EXIT
status=0
index=0
takeoff=0
for item in "${motions[@]}"; do
    motion="${item%%:*}"
    result="$out/execute_${index}_${motion}.json"
    # A goal refused or not planned never took off: no part of the bag is its.
    if python3 -c "import json, sys; r = json.load(open(sys.argv[1])); sys.exit(0 if r.get('accepted') and r.get('outcome') != 'PLAN_FAILED' and not r.get('message', '').startswith(('refused', 'canceled before take-off')) else 1)" "$result" 2>/dev/null; then
        set +e
        python3 "$root/scripts/evaluate.py" "$out" --motion-index "$takeoff" --result "$result" \
            --report "$out/report_${index}_${motion}.json" || status=1
        set -e
        takeoff=$((takeoff + 1))
    else
        python3 -c "import json, sys; from humanoid_recording.evaluation import outcome_line; print(outcome_line(None, json.load(open(sys.argv[1])), sys.argv[2]))" "$result" "$motion" 2>/dev/null || echo "$motion: no result"
        status=1
    fi
    index=$((index + 1))
done
exit "$status"
