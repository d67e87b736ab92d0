#!/usr/bin/env bash
# Source ROS and the colcon install, then run the command (the demo by default).
set -e
source /opt/ros/jazzy/setup.bash
source /ws/install/setup.bash
exec "$@"
