# shellcheck shell=bash
# The one environment file: every script sources it. Safe to source twice.
# Sets up the venv, the ROS 2 prefixes of the PyPI wheels and the colcon install.
HUMANOID_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export HUMANOID_ROOT
export HUMANOID_VENV="${HUMANOID_VENV:-$HUMANOID_ROOT/.venv}"
if [ ! -x "$HUMANOID_VENV/bin/python" ]; then
    echo "error: no virtual environment at $HUMANOID_VENV; run scripts/setup.sh first" >&2
    return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
. "$HUMANOID_VENV/bin/activate"
_site="$("$HUMANOID_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
# The ros-jazzy wheels install their ament prefix inside the venv.
export HUMANOID_ROS_PREFIX="$HUMANOID_VENV"
# Every package of the colcon install (isolated layout: one prefix each), so the ament index
# finds their share/ folders (the installed config/: humanoid_description.parameters).
_ament=""
for _prefix in "$HUMANOID_ROOT"/install/*/; do
    [ -d "${_prefix}share/ament_index" ] && _ament="$_ament${_prefix%/}:"
done
export AMENT_PREFIX_PATH="$_ament$HUMANOID_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$HUMANOID_VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
_msgs_py="$(ls -d "$HUMANOID_ROOT"/install/humanoid_msgs/lib/python3*/site-packages 2>/dev/null | head -n 1 || true)"
_src_py=""
for _pkg in "$HUMANOID_ROOT"/src/*/; do
    [ -f "$_pkg/setup.py" ] && _src_py="$_src_py:${_pkg%/}"
done
export PYTHONPATH="${_msgs_py}${_src_py}${PYTHONPATH:+:$PYTHONPATH}"
export LD_LIBRARY_PATH="$HUMANOID_ROOT/install/humanoid_msgs/lib:$HUMANOID_VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Fast DDS's participant defaults: discovery announcements that span a graph's start-up
# (config/fastdds_profile.xml says why); a profile file of the user's own replaces it.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$HUMANOID_ROOT/config/fastdds_profile.xml}"
# Localhost-only discovery unless a run opens it (start.sh --open-network).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
export PYTHONDONTWRITEBYTECODE=1
# One BLAS thread per process: the graph's six nodes and the tests' two workers share two
# cores, and the planner's MUMPS with a threaded OpenBLAS fought them (a plan's wall time 0.61x
# with one thread; a lone solve spent as much CPU again spinning in the second thread).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
# The planner's compiled derivative kernels (humanoid_planner/kernels.py, built by setup.sh);
# empty: none, the planner evaluates its derivatives in casadi's virtual machine.
export HUMANOID_KERNEL_CACHE="${HUMANOID_KERNEL_CACHE-$HUMANOID_ROOT/build/planner_kernels}"
unset _site _msgs_py _src_py _pkg _ament _prefix
# Read by scripts/_env.py: this checkout's environment is in effect (no re-exec needed).
export HUMANOID_ENV_READY="$HUMANOID_ROOT"
