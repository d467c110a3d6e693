#!/usr/bin/env bash
# One motion, end to end: set up, start the whole graph on a ROS domain id of its own, plan
# with AAKD, execute through /execute_motion, record, stop every node, evaluate from the bag.
#
# usage: scripts/run_motion.sh MOTION [--out DIR] [--mode aakd|kd] [--seed N] [--perturb]
#                              [--no-report] [--node-param NODE:NAME:=VALUE]...
#                              [--without NODE]   (e.g. --without mpc: a deliberately bad run)
#                              [--NAME VALUE]...        (motion parameters, e.g. --distance 0.5)
#   MOTION: backflip frontflip spin180 forward_jump lateral_jump vertical_jump platform_backflip
#           table_jump
#   motion parameters (--distance, --height, --rotation, --flight_duration) and their ranges:
#   config/motions.yaml, listed in docs/interfaces.md; a value outside its range is refused
# Writes DIR/bag/ (rosbag2 MCAP), DIR/report.json, DIR/logs/; prints one line; exit 0 only if
# the motion succeeded by scripts/evaluate.py's criteria.
#   HUMANOID_PLAN_CACHE=DIR: the planner's plan cache ('' = plan afresh; default build/plan_cache)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
usage() { sed -n 2,16p "$0" | sed 's/^# \{0,1\}//'; }

[ $# -ge 1 ] || { usage >&2; exit 2; }
case "$1" in
    -h|--help) usage; exit 0 ;;
    -*) echo "run_motion.sh: the first argument is the motion, not '$1' (see --help)" >&2; exit 2 ;;
esac
motion="$1"; shift
out=""
mode="aakd"
seed=0
perturb=0
report=1
declare -a goal_params=()
declare -a node_params=()
declare -a without=()
nodes="recorder,sim,planner,mpc,wbic,phase_manager"
need_value() { [ $# -ge 2 ] && [ "${2#--}" = "$2" ] || {
    echo "run_motion.sh: $1 needs a value (see --help)" >&2; exit 2; }; }
while [ $# -gt 0 ]; do
    case "$1" in
        --out) need_value "$@"; out="$2"; shift 2 ;;
        --mode) need_value "$@"; mode="$2"; shift 2 ;;
        --seed) need_value "$@"; seed="$2"; shift 2 ;;
        --perturb) perturb=1; shift ;;
        --no-report) report=0; shift ;;
        --node-param) need_value "$@"; node_params+=("$2"); shift 2 ;;
        --without) need_value "$@"; [ "$2" != recorder ] && [ "$2" != sim ] || {
                       echo "run_motion.sh: cannot run without $2" >&2; exit 2; }
                   nodes="$(echo "$nodes" | tr ',' '\n' | grep -vx "$2" | paste -sd, -)"
                   without+=("$2"); shift 2 ;;
        -h|--help) usage; exit 0 ;;
        --*=*) name="${1%%=*}"; goal_params+=("${name#--}=${1#*=}"); shift ;;
        --*) [ $# -ge 2 ] || { echo "run_motion.sh: $1 needs a value" >&2; exit 2; }
             goal_params+=("${1#--}=$2"); shift 2 ;;
        *) echo "run_motion.sh: unexpected argument '$1'" >&2; exit 2 ;;
    esac
done

setup_log="$(mktemp)"
"$root/scripts/setup.sh" > "$setup_log" 2>&1 || {
    cat "$setup_log" >&2; echo "run_motion.sh: set-up failed (output above)" >&2; exit 1; }
rm -f "$setup_log"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"

# Check the request before starting anything (same check as the planner service).
scene_args="$(python3 - "$motion" "${goal_params[@]+"${goal_params[@]}"}" <<'PY'
import sys
from humanoid_planner.motions import MotionLibrary
from humanoid_description.model import scene_surface_height
motion, pairs = sys.argv[1], sys.argv[2:]
names, values = [], []
for pair in pairs:
    name, _, value = pair.partition('=')
    try:
        values.append(float(value))
    except ValueError:
        sys.exit(f'run_motion.sh: --{name}: {value!r} is not a number')
    names.append(name)
library = MotionLibrary.from_yaml()
try:
    params = library.check_parameters(motion, names, values)
    spec = library.spec(motion)
except ValueError as error:
    sys.exit(f'run_motion.sh: {error}')
height = 0.0
for name, value in params.items():
    if spec.parameters[name].sets == 'scene_height':
        height = value
print(spec.scene, scene_surface_height(spec.scene, height or None))
PY
)" || exit 2
scene="${scene_args% *}"
scene_height="${scene_args#* }"

out="${out:-$root/runs/${motion}_$(date +%Y%m%d_%H%M%S)}"
if [ -e "$out/bag" ]; then
    echo "run_motion.sh: $out/bag exists; a run never overwrites a recording (pick --out)" >&2
    exit 2
fi
mkdir -p "$out"
out="$(cd "$out" && pwd)"
# Everything below runs in the run folder: whatever a process writes into its working
# directory (MuJoCo's MUJOCO_LOG.TXT when the simulation goes unstable) lands there, never in
# the checkout.
cd "$out"
# The commit the run ran at (scripts/results_table.py stamps its table with it).
if commit="$(git -C "$root" rev-parse --short HEAD 2>/dev/null)"; then
    [ -z "$(git -C "$root" status --porcelain --untracked-files=no 2>/dev/null)" ] || \
        commit="$commit-dirty"
    echo "$commit" > "$out/commit"
fi

declare -a start_args=(--run-dir "$out" --nodes "$nodes" --param "sim:scene:=$scene"
                       --param "sim:scene_height:=$scene_height" --param "sim:seed:=$seed"
                       --param "phase_manager:surface_height:=0.0")
if [ "$perturb" = 1 ]; then
    # The perturbed trial's sim values: config/sim.yaml's perturbed_trial section.
    while IFS= read -r pair; do start_args+=(--param "sim:$pair"); done < <(python3 -c "
from humanoid_description.parameters import yaml_parameters
for name, value in yaml_parameters('sim.yaml', 'perturbed_trial').items():
    print(f'{name}:={str(value).lower() if isinstance(value, bool) else value}')")
fi
# A deliberately bad run: the phase manager waits for no plan receipt from a node left out
# (config/phase_manager.yaml plan_consumers), so the motion starts and fails in the air.
consumers="$(printf '%s\n' wbic_node mpc_node | grep -vxF -f <(printf '%s_node\n' \
             "${without[@]+"${without[@]}"}") | paste -sd, - || true)"
[ "$consumers" != "wbic_node,mpc_node" ] && [ -n "$consumers" ] && \
    start_args+=(--param "phase_manager:plan_consumers:=[$consumers]")
for p in "${node_params[@]+"${node_params[@]}"}"; do start_args+=(--param "$p"); done

# shellcheck source=scripts/graph_session.sh
. "$root/scripts/graph_session.sh"
start_graph run_motion.sh "$out" "${start_args[@]}"

wall_start=$(date +%s.%N)
declare -a exec_args=("$motion" --mode "$mode" --result "$out/execute_result.json"
                       --require-recorder)
for p in "${goal_params[@]+"${goal_params[@]}"}"; do exec_args+=(--param "$p"); done
set +e
python3 "$root/scripts/execute_motion.py" "${exec_args[@]}" > "$out/execute.log" 2>&1
set -e
wall_end=$(date +%s.%N)
stop_graph
trap - EXIT
python3 -c "import json, sys; json.dump({'wall_time_s': float(sys.argv[2]) - float(sys.argv[1])}, open(sys.argv[3], 'w'))" "$wall_start" "$wall_end" "$out/wall_time.json"

set +e
python3 "$root/scripts/evaluate.py" "$out"
status=$?
set -e
if [ "$report" = 1 ] && [ -x "$root/scripts/report.sh" ]; then
    "$root/scripts/report.sh" "$out" > "$out/report.log" 2>&1 || \
        echo "run_motion.sh: report failed; see $out/report.log" >&2
fi
exit "$status"
