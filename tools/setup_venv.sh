#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# Make .venv from nothing: the Python dependencies pinned in requirements.txt, and, on a machine
# without ROS, the ROS 2 Jazzy wheels made usable by CMake. Writes nothing outside the
# repository. Called by the Makefile; safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

find_python() {
  local v candidate
  for v in 3.12 3.11; do
    for candidate in "$(command -v "python$v" 2>/dev/null || true)" \
        "${PYENV_ROOT:-$HOME/.pyenv}"/versions/"$v"*/bin/"python$v"; do
      # A pyenv shim may exist for a version that is not selected: it must really run.
      if [ -n "$candidate" ] && "$candidate" -c 'import venv' 2>/dev/null; then
        echo "$candidate"; return
      fi
    done
  done
  echo "setup: no Python 3.12 or 3.11 found (ROS 2 Jazzy wheels exist for those only)" >&2
  exit 1
}

if [ -f /opt/ros/jazzy/setup.bash ] && [ "${FFM_ROS:-system}" = system ]; then
  echo "setup: system ROS 2 Jazzy found at /opt/ros/jazzy: using it, the rest from pip"
  rm -rf .venv
  /usr/bin/python3 -m venv --system-site-packages .venv
  # The system's message extensions were built against the system NumPy: keep it, and take
  # from the system what is built against it too (apt's ros-jazzy-pinocchio, python3-scipy,
  # python3-matplotlib where installed); pip brings the rest, held to that NumPy.
  skip='^(ros-jazzy-|colcon-|numpy=|setuptools=|PyYAML=)'
  for module_package in pinocchio:pin scipy:scipy matplotlib:matplotlib; do
    if /usr/bin/python3 -c "import ${module_package%%:*}" 2>/dev/null; then
      skip="${skip%)}|${module_package#*:}=)"
    fi
  done
  # With the system's Pinocchio its C++ package is the system's too: no wheel headers for it.
  case "$skip" in *'|pin='*) skip="${skip%)}|cmeel-eigen=|cmeel-urdfdom-headers=)" ;; esac
  grep -vE "$skip" requirements.txt | grep -vE '^\s*(#|$)' > .venv/requirements-system.txt
  /usr/bin/python3 -c 'import numpy; print(f"numpy=={numpy.__version__}")' \
    > .venv/constraints-system.txt
  .venv/bin/pip install --quiet -r .venv/requirements-system.txt \
    -c .venv/constraints-system.txt
else
  python="$(find_python)"
  echo "setup: no system ROS: ROS 2 Jazzy wheels into .venv with $python"
  rm -rf .venv
  "$python" -m venv .venv
  .venv/bin/pip install --quiet -r requirements.txt
  .venv/bin/python tools/patch_ros_wheels.py .venv
fi
