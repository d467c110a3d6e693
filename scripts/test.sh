#!/usr/bin/env bash
# Set up (idempotent) and run the whole test suite: lint, unit, graph and end-to-end tests.
# usage: scripts/test.sh [pytest args...]   e.g. scripts/test.sh -m "not e2e" -x
#   (any pytest option works; scripts/test.sh --pytest-help shows pytest's own help)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
case "${1:-}" in
    -h|--help) sed -n 2,4p "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --pytest-help) set -- --help ;;
esac
"$root/scripts/setup.sh"
# shellcheck disable=SC1091
. "$root/scripts/env.sh"
cd "$root"
exec python3 -m pytest -ra "$@"
