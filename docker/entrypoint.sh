#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# Entrypoint of the ffm_dynamics image: the workspace's environment, then the command.
# env.sh sources /opt/ros/jazzy, the .venv made on top of it, then ros_ws/install (the role
# /ros_entrypoint.sh plays in the osrf images, for this workspace).
set -e
# shellcheck disable=SC1091
source /home/ros/ffm_dynamics/env.sh
exec "$@"
