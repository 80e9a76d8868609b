#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# The oldest stack ffm_dynamics supports, checked: the compiled tick built with plain CMake (no
# ament, no ROS) and the ROS-free tests run against Pinocchio 3.4 and Ubuntu 24.04's Python
# 3.12, NumPy 1.26.4 and SciPy 1.11.4 (python3-numpy, python3-scipy: what rclpy and
# ros-jazzy-pinocchio run on there), in a virtual environment of its own, .venv-compat/, made
# from nothing (again whenever this script changes). Never touches .venv. Arguments go to
# pytest. `make test-compat` runs it.
set -euo pipefail
cd "$(dirname "$0")/.."

env_dir=.venv-compat
python_version=3.12
pin_version=3.4.0
numpy_version=1.26.4
scipy_version=1.11.4
# The pin 3.4.0 wheel and the cmeel packages of its release (the Boost, urdfdom and tinyxml2
# its libraries link against; Eigen and urdfdom's headers for its CMake package), installed
# after the rest without dependency resolution: cmeel-boost 1.87 declares numpy>=2.2 although
# neither Pinocchio nor the tick uses Boost.Python's NumPy module, and eigenpy, built against
# NumPy 2, runs on NumPy 1.x (NumPy 2's default C-API target); later releases of urdfdom and
# tinyxml2 are not the ones its libraries link against.
pinocchio_stack=(
  "pin==$pin_version" eigenpy==3.10.3 coal-library==3.0.1 cmeel==0.62.0 cmeel-boost==1.87.0.1
  cmeel-urdfdom==4.0.1 cmeel-tinyxml2==10.0.0 cmeel-console-bridge==1.0.2.3
  cmeel-assimp==5.4.3.1 cmeel-octomap==1.10.0 cmeel-qhull==8.0.2.1 cmeel-zlib==1.3.2
  cmeel-eigen==3.4.0.2 cmeel-urdfdom-headers==1.1.2
)
# What the ROS-free tests import besides, resolved as usual and held to Ubuntu's NumPy.
python_stack=(
  "numpy==$numpy_version" "scipy==$scipy_version" example-robot-data==6.0.0 mujoco==4.0.1
  pytest==9.2.0 pytest-timeout==2.4.0
)
# The tests that import no rclpy and no message package (the others need the ROS workspace).
ros_free_tests=(
  tests/core tests/control tests/sim tests/runtime/test_health.py tests/runtime/test_pairing.py
  tests/runtime/test_pair_wait.py tests/runtime/test_compiled_outputs.py
)

fail() {
  echo "compat: $*" >&2
  exit 2
}

# Nothing of a sourced env.sh (the ROS underlay, the workspace's tick built against Pinocchio
# 4, .venv) may leak into this environment.
unset PYTHONPATH PYTHONHOME VIRTUAL_ENV CMAKE_PREFIX_PATH AMENT_PREFIX_PATH LD_LIBRARY_PATH \
  COLCON_PREFIX_PATH

find_python() {
  local candidate
  for candidate in "$(command -v "python$python_version" 2>/dev/null || true)" \
      "${PYENV_ROOT:-$HOME/.pyenv}"/versions/"$python_version"*/bin/"python$python_version"; do
    # A pyenv shim may exist for a version that is not selected: it must really run.
    if [ -n "$candidate" ] && "$candidate" -c 'import venv' 2>/dev/null; then
      echo "$candidate"
      return
    fi
  done
  fail "no Python $python_version found (Ubuntu 24.04's, which ROS 2 Jazzy uses): install" \
    "python$python_version and python$python_version-venv"
}

stamp="$env_dir/.ffm-compat-installed"
script_hash="$(sha256sum "$0" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$script_hash" ]; then
  python="$(find_python)"
  echo "compat: a new $env_dir with $python"
  rm -rf "$env_dir"
  "$python" -m venv "$env_dir"
  "$env_dir/bin/pip" install --quiet "${python_stack[@]}"
  "$env_dir/bin/pip" install --quiet --no-deps "${pinocchio_stack[@]}"
  site="$("$env_dir/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
  # ffm_dynamics from the source tree, as colcon's --symlink-install gives it.
  echo "$PWD/ros_ws/src/ffm_dynamics" > "$site/ffm_dynamics_source.pth"
  echo "$script_hash" > "$stamp"
fi

export PATH="$PWD/$env_dir/bin:$PATH"
site="$(python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
export CMAKE_PREFIX_PATH="$site/cmeel.prefix"
bash tools/check_toolchain.sh

# The extension with plain CMake (ament kept out on purpose), installed into the environment's
# site-packages; the log is shown only when a step fails.
build_dir="$env_dir/build"
log="$env_dir/build.log"
if ! { cmake -S ros_ws/src/ffm_dynamics_core_cpp -B "$build_dir" \
         -DCMAKE_DISABLE_FIND_PACKAGE_ament_cmake=ON \
         -DPython3_EXECUTABLE="$PWD/$env_dir/bin/python" \
         -DCMAKE_INSTALL_PREFIX="$PWD/$env_dir" \
       && cmake --build "$build_dir" \
       && cmake --install "$build_dir"; } > "$log" 2>&1; then
  tail -n 40 "$log" >&2
  fail "building the compiled tick failed (whole log: $log)"
fi

python - "$PWD/$env_dir" "$pin_version" "$numpy_version" "$scipy_version" <<'PY'
import os
import platform
import sys

import ffm_dynamics_core_cpp
import numpy
import pinocchio
import scipy

env_dir, pin_version, numpy_version, scipy_version = sys.argv[1:]
found = (pinocchio.__version__, numpy.__version__, scipy.__version__)
if found != (pin_version, numpy_version, scipy_version):
    sys.exit(f'compat: Pinocchio, NumPy, SciPy are {found}, not '
             f'{(pin_version, numpy_version, scipy_version)}')
if not os.path.realpath(ffm_dynamics_core_cpp.__file__).startswith(os.path.realpath(env_dir)):
    sys.exit(f'compat: the compiled tick comes from {ffm_dynamics_core_cpp.__file__}')
print(f'compat: Python {platform.python_version()}, Pinocchio {pinocchio.__version__}, '
      f'NumPy {numpy.__version__}, SciPy {scipy.__version__}')
PY

python -m pytest "${ros_free_tests[@]}" "$@"
