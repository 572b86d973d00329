#!/usr/bin/env bash
# Run a command in the built workspace: the venv's Python and ROS 2 Jazzy,
# then install/setup.bash, with the `cell` tool on PATH.
# Usage: tools/in_workspace.sh COMMAND [ARGS...]
set -eo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
# shellcheck disable=SC1091
source "$root/.venv/bin/activate"
export AMENT_PREFIX_PATH="$root/.venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
source "$root/install/setup.bash"
export PATH="$root/install/cell_campaign/lib/cell_campaign:$PATH"
# Large messages (camera images) between processes: see src/cell_bringup/config/fastdds.xml.
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$root/src/cell_bringup/config/fastdds.xml}"
exec "$@"
