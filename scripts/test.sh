#!/usr/bin/env bash
# Set up (idempotent) and run the test suite: lint and the unit, graph and end-to-end tiers
# (the campaign tier runs only with -m campaign; docs/testing.md). Prints the 25 slowest tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m unit, scripts/test.sh -x
#   HUMANOID_PLAN_CACHE=DIR: the run's one plan cache (default build/plan_cache; empty: a
#   fresh folder, every plan solved once, as on a fresh clone)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
exec python3 -m pytest -ra --durations=25 "$@"
