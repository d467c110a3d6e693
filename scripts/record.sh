#!/usr/bin/env bash
# Record the graph's topics to a rosbag2-format MCAP bag folder until Ctrl-C (or SIGTERM).
#
# usage: scripts/record.sh --out DIR [--topics /a,/b] [--compression zstd|lz4|none]
#                          [--sim-time] [--param NAME:=VALUE]...
#   --out DIR       bag folder to create (must not exist, or be empty): DIR/metadata.yaml and
#                   DIR/<name>_0.mcap
#   --topics        comma-separated topics (default: every topic, also ones that appear later)
#   --compression   MCAP chunk compression (default: zstd)
#   --sim-time      log times on the sim clock (/clock) instead of system time
#   --param         any other recorder parameter (see config/recording.yaml)
# Uses ROS_DOMAIN_ID from the environment. Exit status: the recorder's (0 after a clean close).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/topic_list.sh"

usage() { sed -n 2,12p "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "record.sh: $*" >&2; echo "(see scripts/record.sh --help)" >&2; exit 2; }
need_value() { [ $# -ge 2 ] && [ -n "$2" ] && [ "${2#--}" = "$2" ] || die "$1 needs a value"; }

out=""
topics=""
compression=""
declare -a extra=()
while [ $# -gt 0 ]; do
    case "$1" in
        --out) need_value "$@"; out="$2"; shift 2 ;;
        --topics) need_value "$@"; topics="$2"; shift 2 ;;
        --compression) need_value "$@"; compression="$2"; shift 2 ;;
        --sim-time) extra+=(-p use_sim_time:=true); shift ;;
        --param) need_value "$@"; extra+=(-p "$2"); shift 2 ;;
        -h|--help) usage; exit 0 ;;
        *) die "unknown argument '$1'" ;;
    esac
done
[ -n "$out" ] || die "--out DIR is required"
if [ -e "$out" ] && [ -n "$(ls -A "$out" 2>/dev/null || echo x)" ]; then
    die "$out already exists; a bag is never overwritten (pick another --out)"
fi
case "$compression" in
    ""|zstd|lz4|none) ;;
    *) die "--compression must be zstd, lz4 or none, not '$compression'" ;;
esac

declare -a args=(--ros-args --params-file "$root/config/recording.yaml" -p "output:=$out")
[ -z "$compression" ] || args+=(-p "compression:=$compression")
if [ -n "$topics" ]; then
    list="$(topic_list_parameter "$topics")" || die "$list"
    args+=(-p "topics:=$list")
fi

# shellcheck disable=SC1091
. "$root/scripts/env.sh"
exec python3 -m humanoid_recording.recorder_node "${args[@]}" "${extra[@]+"${extra[@]}"}"
