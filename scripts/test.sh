#!/usr/bin/env bash
# Set up (idempotent) and run the test suite: lint and the unit, graph and end-to-end tiers
# (the campaign tier runs only with -m campaign; docs/testing.md). Prints the 25 slowest tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m unit, scripts/test.sh -x
#   (any pytest option works; scripts/test.sh --pytest-help shows pytest's own help)
#   HUMANOID_PLAN_CACHE=DIR: the run's one plan cache (default build/plan_cache; empty: a
#   fresh folder, every plan solved once, as on a fresh clone)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
case "${1:-}" in
    -h|--help) sed -n 2,7p "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --pytest-help) set -- --help ;;
esac
"$root/scripts/setup.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
exec python3 -m pytest -ra --durations=25 "$@"
