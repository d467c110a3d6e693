#!/usr/bin/env bash
# Plots, pictures and a video of a run from its bag alone: DIR/bag/ -> DIR/report/index.html.
#
# usage: scripts/report.sh DIR [--no-video] [--frame-size WxH] [--video-size WxH] [--fps N]
#                              [--bag BAG] [--out OUT] [--motion-index K]
# Shows DIR/report.json (scripts/evaluate.py) when present. A bag without some topic gives the
# plots it can (one line on stderr names the missing topics); exit 2 if DIR/bag is not a bag.
# --motion-index K: motion K of a scripts/run_sequence.sh run (use --out for each motion).
# Called by scripts/run_motion.sh at the end of a run (unless --no-report).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
usage() { sed -n 2,9p "$0" | sed 's/^# \{0,1\}//'; }
if [ $# -lt 1 ]; then usage >&2; exit 2; fi
case "$1" in -h|--help) usage; exit 0 ;; esac
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
exec python3 "$root/scripts/report.py" "$@"
