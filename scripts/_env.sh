# Sourced by every script: make sure the environment exists and is current, then enter it.
# Not meant to be run directly.
_PREGRASP_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PREGRASP_ROOT="$_PREGRASP_ROOT"

# scripts/setup is idempotent and fast when nothing changed (it compares a stamp of the
# requirements and the interface/package sources), so every script simply calls it.
"$PREGRASP_ROOT/scripts/setup" --quiet || exit $?

if [ -z "${PREGRASP_USE_SYSTEM_ROS:-}" ] && [ -f "$PREGRASP_ROOT/.venv/bin/activate" ]; then
  # shellcheck disable=SC1091
  VIRTUAL_ENV_DISABLE_PROMPT=1 source "$PREGRASP_ROOT/.venv/bin/activate"
fi
# colcon's setup.bash reads unset variables; relax nounset while sourcing it.
case $- in *u*) _pg_u=1; set +u;; *) _pg_u=;; esac
# shellcheck disable=SC1091
source "$PREGRASP_ROOT/ros_ws/install/setup.bash"
[ -n "$_pg_u" ] && set -u
# Source trees first so edits take effect without a rebuild (the install space holds the
# same packages; only the interface package needs colcon).
_pg_src=""
for _pg_setup in "$PREGRASP_ROOT"/ros_ws/src/*/setup.py; do _pg_src="$_pg_src${_pg_src:+:}$(dirname "$_pg_setup")"; done
export PYTHONPATH="$_pg_src:${PYTHONPATH:-}"
unset _pg_src _pg_setup
export PATH="$PREGRASP_ROOT/scripts/bin:$PATH"
# The ROS wheels install their ament index into the venv (share/ament_index): without the venv
# on AMENT_PREFIX_PATH, ament_index (and a real `ros2 interface show std_srvs/srv/Trigger`) only
# finds the workspace's own packages.
if [ -z "${PREGRASP_USE_SYSTEM_ROS:-}" ] && [ -d "$PREGRASP_ROOT/.venv/share/ament_index" ]; then
  case ":${AMENT_PREFIX_PATH:-}:" in
    *":$PREGRASP_ROOT/.venv:"*) ;;
    *) export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$PREGRASP_ROOT/.venv";;
  esac
fi
# Localhost-only discovery unless the user says otherwise: nothing leaves the machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The participant lease (a killed node's endpoints leave the graph in about 10 s) and, on the
# localhost-only graph, UDP bound to 127.0.0.1: the discovery range alone leaves Fast DDS's
# receiving ports on every interface (the files' comments).
# A profile of the user's own is kept; one of ours follows the range (a shell that sourced this
# file and then set ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET must not keep the loopback profile).
_pregrasp_dds="$PREGRASP_ROOT/ros_ws/src/pregrasp_runtime/config"
case "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" in
  "" | "$_pregrasp_dds/fastdds_profile.xml" | "$_pregrasp_dds/fastdds_profile_network.xml")
    if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" = "LOCALHOST" ]; then
      export FASTRTPS_DEFAULT_PROFILES_FILE="$_pregrasp_dds/fastdds_profile.xml"
    else
      export FASTRTPS_DEFAULT_PROFILES_FILE="$_pregrasp_dds/fastdds_profile_network.xml"
    fi;;
esac
unset _pregrasp_dds
