#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite: lint, unit, graph and end-to-end tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m "not e2e" -x
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
"$root/scripts/setup.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
exec python3 -m pytest -ra "$@"
