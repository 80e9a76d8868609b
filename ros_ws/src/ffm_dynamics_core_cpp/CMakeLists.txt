# SPDX-License-Identifier: Apache-2.0
# The compiled tick of ffm_dynamics.core: one Python extension module, ffm_dynamics_core_cpp,
# built against Pinocchio's C++ package and the Boost.Python its Python bindings use (from the
# pin wheel's cmeel prefix, or from ros-jazzy-pinocchio and the system Boost). colcon builds it
# as an ament package; without ament (plain CMake, tools/check_compat.sh) it installs the module
# into lib/pythonX.Y/site-packages of CMAKE_INSTALL_PREFIX, a virtual environment's own layout.
cmake_minimum_required(VERSION 3.16)
project(ffm_dynamics_core_cpp LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE)
  # -O2 without debug information: one translation unit, compiled once per set-up.
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG")
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(ament_cmake QUIET)
if(ament_cmake_FOUND)
  find_package(ament_cmake_python REQUIRED)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
# FindBoost warns about every Boost newer than CMake itself (the wheel's is 1.90).
set(Boost_NO_WARN_NEW_VERSIONS ON)
find_package(pinocchio REQUIRED)
find_package(Boost REQUIRED
  COMPONENTS python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR})

Python3_add_library(${PROJECT_NAME} MODULE WITH_SOABI src/tick.cpp src/base_state.cpp)
# The base state's squared norm is rounded term by term, as Python's floats are: no fused
# multiply-add (GCC contracts by default where the target has one; see base_state.hpp).
set_source_files_properties(src/base_state.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_link_libraries(${PROJECT_NAME} PRIVATE
  pinocchio::pinocchio
  Boost::python${Python3_VERSION_MAJOR}${Python3_VERSION_MINOR}
  Python3::NumPy)
target_compile_options(${PROJECT_NAME} PRIVATE -Wall -Wextra)
# Find Pinocchio's and Boost's libraries where they were found at build time.
set_target_properties(${PROJECT_NAME} PROPERTIES INSTALL_RPATH_USE_LINK_PATH TRUE)

if(ament_cmake_FOUND)
  ament_get_python_install_dir(python_install_dir)
else()
  set(python_install_dir
    "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages")
  message(STATUS "No ament_cmake: a plain CMake build, the module installs into "
    "${CMAKE_INSTALL_PREFIX}/${python_install_dir}")
endif()
install(TARGETS ${PROJECT_NAME} LIBRARY DESTINATION "${python_install_dir}")

if(ament_cmake_FOUND)
  ament_package()
endif()
