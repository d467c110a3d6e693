# shellcheck shell=bash
# Shared by record.sh and replay.sh: a comma-separated topic list -> a ROS string-array
# parameter value "['/a','/b']". Prints the reason and returns 1 for a bad list.
topic_list_parameter() {
    local list="" t
    local -a names
    IFS=',' read -r -a names <<< "$1"
    for t in "${names[@]}"; do
        t="${t// /}"
        [ -n "$t" ] || continue
        if ! [[ "$t" =~ ^/?[A-Za-z_~{][A-Za-z0-9_/{}~]*$ ]]; then
            echo "not a topic name: '$t'"; return 1
        fi
        list="${list:+$list,}'$t'"
    done
    [ -n "$list" ] || { echo "--topics has no topic names"; return 1; }
    echo "[$list]"
}
