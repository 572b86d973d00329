#!/usr/bin/env bash
# colcon build of the workspace with the venv's ROS 2 Jazzy (ENVIRONMENT.md, trap 3).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=$(pwd)/.venv
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE
export AMENT_PREFIX_PATH="$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
export PATH="$venv/bin:$PATH"
export VIRTUAL_ENV="$venv"
# src/rosbag2_interfaces stands in for rosbag2's package; an underlay that has the real one keeps it.
skip=()
IFS=: read -ra prefixes <<< "${AMENT_PREFIX_PATH#"$venv"}"
for prefix in "${prefixes[@]}"; do
    if [[ -n "$prefix" && -f "$prefix/share/rosbag2_interfaces/package.xml" && "$prefix" != "$(pwd)/install"* ]]; then
        skip=(--packages-skip rosbag2_interfaces)
    fi
done
exec "$venv/bin/colcon" build --base-paths msgs src --symlink-install "${skip[@]}" \
    --event-handlers console_direct- console_cohesion- console_start_end+ summary+ \
    --cmake-args -DPython3_EXECUTABLE="$venv/bin/python" -DBUILD_TESTING=OFF
