#!/usr/bin/env bash
# Replay a rosbag2-format MCAP bag with its recorded timing.
#
# usage: scripts/replay.sh BAG [--rate R] [--start S] [--topics /a,/b] [--loop]
#                          [--clock [HZ]] [--param NAME:=VALUE]...
#   BAG         bag folder (metadata.yaml + .mcap) or one .mcap file
#   --rate R    speed factor (> 0, default 1)
#   --start S   skip the first S seconds of the bag
#   --topics    comma-separated topics to play (default: all)
#   --loop      play again and again (Ctrl-C to stop)
#   --clock     publish /clock from the bag's log times (default 100 Hz; the bag's own /clock
#               topic is then not played)
#   --param     any other player parameter (see config/recording.yaml)
# Uses ROS_DOMAIN_ID from the environment. Exit status: 0 when played to the end.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
# shellcheck disable=SC1091
. "$root/scripts/topic_list.sh"

usage() { sed -n 2,13p "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "replay.sh: $*" >&2; echo "(see scripts/replay.sh --help)" >&2; exit 2; }
need_value() { [ $# -ge 2 ] && [ -n "$2" ] && [ "${2#--}" = "$2" ] || die "$1 needs a value"; }
is_number() { [[ "$1" =~ ^[0-9]+([.][0-9]*)?$|^[.][0-9]+$ ]]; }
# ROS double parameters refuse integers ("4"): always pass a decimal point.
as_float() { case "$1" in *.*) echo "$1" ;; *) echo "$1.0" ;; esac; }

bag=""
declare -a args=()
while [ $# -gt 0 ]; do
    case "$1" in
        --rate)
            need_value "$@"; is_number "$2" && [[ ! "$2" =~ ^[0.]+$ ]] \
                || die "--rate must be a number > 0, not '$2'"
            args+=(-p "rate:=$(as_float "$2")"); shift 2 ;;
        --start)
            need_value "$@"; is_number "$2" || die "--start must be seconds >= 0, not '$2'"
            args+=(-p "start_offset:=$(as_float "$2")"); shift 2 ;;
        --topics)
            need_value "$@"
            list="$(topic_list_parameter "$2")" || die "$list"
            args+=(-p "topics:=$list"); shift 2 ;;
        --loop) args+=(-p loop:=true); shift ;;
        --clock)
            args+=(-p publish_clock:=true); shift
            if [ $# -gt 0 ] && is_number "$1"; then args+=(-p "clock_hz:=$(as_float "$1")"); shift; fi ;;
        --param) need_value "$@"; args+=(-p "$2"); shift 2 ;;
        -h|--help) usage; exit 0 ;;
        -*) die "unknown option '$1'" ;;
        *) [ -z "$bag" ] || die "one bag only (got '$bag' and '$1')"; bag="$1"; shift ;;
    esac
done
[ -n "$bag" ] || die "BAG is required"
[ -e "$bag" ] || die "no such bag: $bag"

# shellcheck disable=SC1091
. "$root/scripts/env.sh"
exec python3 -m humanoid_recording.player_node --ros-args \
    --params-file "$root/config/recording.yaml" -p "bag:=$bag" "${args[@]+"${args[@]}"}"
