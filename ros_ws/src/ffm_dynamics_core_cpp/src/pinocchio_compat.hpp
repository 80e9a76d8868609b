// SPDX-License-Identifier: Apache-2.0
//
// What differs for the compiled tick between the Pinocchio series it supports (3.4 to 4.x),
// in one place: the header of pinocchio::Model and pinocchio::Data. Pinocchio 4 gathers them in
// pinocchio/multibody.hpp and keeps the 3.x paths only as deprecated forwards (reached through
// the include/pinocchio/deprecated folder its CMake target adds); Pinocchio 3 has no
// pinocchio/multibody.hpp. The algorithm headers the tick includes have one path in both.

#ifndef FFM_DYNAMICS_CORE_CPP_PINOCCHIO_COMPAT_HPP
#define FFM_DYNAMICS_CORE_CPP_PINOCCHIO_COMPAT_HPP

#include <pinocchio/config.hpp>

#if PINOCCHIO_VERSION_AT_LEAST(4, 0, 0)
#include <pinocchio/multibody.hpp>
#else
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#endif

#endif  // FFM_DYNAMICS_CORE_CPP_PINOCCHIO_COMPAT_HPP
