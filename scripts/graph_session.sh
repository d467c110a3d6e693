# shellcheck shell=bash
# Shared by run_motion.sh and run_sequence.sh: one graph (scripts/start.sh) in the background for
# the lifetime of the script that sources this.
#   start_graph NAME OUT [start.sh args...]  start it (its output in OUT/start.out), stop it when
#       the script exits or gets INT / TERM, wait for its ROS domain id (OUT/domain_id) and
#       export ROS_DOMAIN_ID; says why and exits 1 (as NAME) when the graph does not start
#   stop_graph  stop it now: SIGTERM (start.sh's own stop), then wait for it
graph_pid=''

stop_graph() {
    if [ -n "$graph_pid" ] && kill -0 "$graph_pid" 2>/dev/null; then
        kill -TERM "$graph_pid" 2>/dev/null || true
        wait "$graph_pid" 2>/dev/null || true
    fi
}

start_graph() {
    local name="$1" out="$2" here
    shift 2
    here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
    "$here/start.sh" "$@" > "$out/start.out" 2>&1 &
    graph_pid=$!
    trap 'stop_graph' EXIT
    trap 'stop_graph; exit 130' INT TERM
    for _ in $(seq 1 100); do [ -f "$out/domain_id" ] && break; sleep 0.1; done
    [ -f "$out/domain_id" ] || { echo "$name: the graph did not start; see $out/start.out" >&2
                                 exit 1; }
    ROS_DOMAIN_ID="$(cat "$out/domain_id")"
    export ROS_DOMAIN_ID
}
