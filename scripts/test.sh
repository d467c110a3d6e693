#!/usr/bin/env bash
# Set up (idempotent) and run the test suite: lint and the unit, graph and end-to-end tiers
# (the campaign tier runs only with -m campaign; docs/testing.md). Prints the 25 slowest tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m unit, scripts/test.sh -x
#   (any pytest option works; scripts/test.sh --pytest-help shows pytest's own help)
#   With no argument (CI): the unit tier on HUMANOID_TEST_WORKERS pytest-xdist workers
#   (default: the CPUs), then the graph and end-to-end tiers one test at a time.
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
# Unit tests in parallel, a test file per worker at a time (--dist loadfile: a file's tests
# share their plans and their NLP builds); the graph and end-to-end tiers after them, alone on
# the machine (a graph is a lock-step loop that needs both cores), reading the plans the unit
# tier solved from the plan cache.
status=0
python3 -m pytest -ra --durations=25 -m unit -n "$workers" --dist loadfile || status=$?
python3 -m pytest -ra --durations=25 -m "graph or e2e" || { s=$?; [ "$status" -ne 0 ] || status=$s; }
exit "$status"
