# Sourced by the project's scripts: bootstrap if needed, then enter .venv and the colcon install space.
# Usage (from another script): source "$(dirname "${BASH_SOURCE[0]}")/env.sh"
_ST_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$_ST_ROOT/scripts/bootstrap" || exit $?
set +u
# shellcheck disable=SC1091
source "$_ST_ROOT/.venv/bin/activate"
# shellcheck disable=SC1091
source "$_ST_ROOT/install/setup.bash"
# DDS discovery stays on this machine: no multicast leaves loopback.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export SHAKE_TABLE_ROOT="$_ST_ROOT"
export MPLBACKEND="${MPLBACKEND:-Agg}"
