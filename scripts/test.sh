#!/usr/bin/env bash
# Set up (idempotent) and run the test suite: lint and the unit, graph and end-to-end tiers
# (the campaign tier runs only with -m campaign; docs/testing.md). Prints the 25 slowest tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m unit, scripts/test.sh -x
#   (any pytest option works; scripts/test.sh --pytest-help shows pytest's own help)
#   With no argument (CI): the unit tier, then the graph and end-to-end tiers, on
#   HUMANOID_TEST_WORKERS pytest-xdist workers (default: the CPUs); then the solo tests alone.
#   HUMANOID_PLAN_CACHE=DIR: the run's one plan cache (default build/plan_cache; empty: a
#   fresh folder, every plan solved once, as on a fresh clone)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
case "${1:-}" in
    -h|--help) sed -n 2,9p "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --pytest-help) set -- --help ;;
esac
workers="${HUMANOID_TEST_WORKERS:-$(nproc)}"
case "$workers" in
    ''|*[!0-9]*|0) echo "test.sh: HUMANOID_TEST_WORKERS must be a whole number >= 1, not '$workers'" >&2
                   exit 2 ;;
esac
"$root/scripts/setup.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
if [ "${HUMANOID_PLAN_CACHE+set}" = set ] && [ -z "$HUMANOID_PLAN_CACHE" ]; then
    # One fresh folder for the whole run (every worker and both passes below share it).
    mkdir -p "$root/build/test_plan_caches"
    HUMANOID_PLAN_CACHE="$(mktemp -d "$root/build/test_plan_caches/run_XXXXXX")"
    export HUMANOID_PLAN_CACHE
    trap 'rm -rf "$HUMANOID_PLAN_CACHE"' EXIT
fi
if [ $# -gt 0 ]; then
    exec python3 -m pytest -ra --durations=25 "$@"
fi
# Three passes, a test file per worker at a time (--dist loadfile: a file's tests share their
# plans, NLP builds and graphs): the unit tier; then the graph and end-to-end tiers, each graph
# on its own ROS domain ids (test/graph/graph_harness.py), reading the plans the unit tier
# solved from the plan cache; then the solo tests (they time reactions in wall time) alone.
status=0
run() { python3 -m pytest -ra --durations=25 "$@" || { s=$?; [ "$status" -ne 0 ] || status=$s; }; }
run -m unit -n "$workers" --dist loadfile
run -m "(graph or e2e) and not solo" -n "$workers" --dist loadfile
run -m "(graph or e2e) and solo"
exit "$status"
