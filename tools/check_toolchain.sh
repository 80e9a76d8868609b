#!/usr/bin/env bash
# SPDX-License-Identifier: Apache-2.0
# What the compiled tick (ros_ws/src/ffm_dynamics_core_cpp) needs before colcon runs CMake: a
# working C++ compiler, CMake, Python's and NumPy's C headers, and Pinocchio's, Eigen's and
# Boost.Python's C++ packages where CMake looks (CMAKE_PREFIX_PATH, as env.sh sets it, then the
# system). Silent when all is there; otherwise one line naming what is missing and how to get
# it, exit status 2. Called by `make build` with env.sh sourced.
set -uo pipefail

fail() {
  echo "build: $*" >&2
  exit 2
}

cxx="${CXX:-c++}"
command -v "$cxx" >/dev/null 2>&1 \
  || fail "no C++ compiler ('$cxx' not found): install one (apt-get install g++) or set CXX"
echo 'int main() { return 0; }' | "$cxx" -x c++ - -o /dev/null >/dev/null 2>&1 \
  || fail "the C++ compiler '$cxx' cannot build a program: check its installation (apt-get install g++)"
command -v cmake >/dev/null 2>&1 || fail "no cmake found: install it (apt-get install cmake)"

python - <<'PY' || exit 2
import os, sys, sysconfig
if not os.path.isfile(os.path.join(sysconfig.get_paths()['include'], 'Python.h')):
    sys.exit('build: no Python C headers (Python.h): install python3-dev')
import numpy
if not os.path.isfile(os.path.join(numpy.get_include(), 'numpy', 'arrayobject.h')):
    sys.exit('build: no NumPy C headers (numpy/arrayobject.h): install python3-numpy')
PY

IFS=: read -r -a prefixes <<< "${CMAKE_PREFIX_PATH:-}"
prefixes+=(/usr /usr/local)

# The first prefix holding one of the given files (globs relative to the prefix), or nothing.
find_in_prefixes() {
  local prefix pattern match
  for prefix in "${prefixes[@]}"; do
    [ -n "$prefix" ] || continue
    for pattern in "$@"; do
      for match in "$prefix"/$pattern; do
        if [ -f "$match" ]; then
          echo "$prefix"
          return
        fi
      done
    done
  done
}

pinocchio="$(find_in_prefixes lib/cmake/pinocchio/pinocchioConfig.cmake \
  'lib/*/cmake/pinocchio/pinocchioConfig.cmake' share/pinocchio/cmake/pinocchioConfig.cmake)"
[ -n "$pinocchio" ] || fail "no Pinocchio C++ package (pinocchioConfig.cmake) in" \
  "CMAKE_PREFIX_PATH or /usr: install ros-jazzy-pinocchio, or let make setup bring the pin wheel's"
[ -n "$(find_in_prefixes share/eigen3/cmake/Eigen3Config.cmake lib/cmake/eigen3/Eigen3Config.cmake)" ] \
  || fail "no Eigen3 CMake package (Eigen3Config.cmake): install libeigen3-dev, or cmeel-eigen" \
    "from requirements.txt (make setup)"
[ -n "$(find_in_prefixes include/boost/python.hpp)" ] \
  || fail "no Boost.Python headers (boost/python.hpp): install libboost-python-dev"
exit 0
