// SPDX-License-Identifier: Apache-2.0
//
// A base state's pose and twist checked and made Pinocchio's free-flyer (q_base, v_base): the
// C++ side of state_from_ros of ffm_dynamics/core/state.py for a base state alone, which is the
// specification (tests/runtime/test_compiled_cdr.py compares the two, refusal for refusal and
// bit for bit). No Python here: base_state.cpp is compiled without floating-point contraction,
// so that the quaternion's squared norm is rounded as Python rounds it.

#ifndef FFM_DYNAMICS_CORE_CPP_BASE_STATE_HPP_
#define FFM_DYNAMICS_CORE_CPP_BASE_STATE_HPP_

namespace ffm_state
{

// Must equal MAX_ABS_VALUE and QUATERNION_NORM_TOLERANCE of ffm_dynamics/core/state.py (a test
// checks it).
constexpr double kMaxAbsValue = 1e100;
constexpr double kQuaternionNormTolerance = 1e-3;

// What the check found: the base state usable, or the reason of state_from_ros's refusal.
enum class BaseCheck { kOk = 0, kNan = 1, kRange = 2, kQuaternion = 3 };

struct BaseVerdict
{
  BaseCheck check;
  int field;    // the field refused: 0 position, 1 quaternion, 2 twist (-1 when kOk)
  double norm;  // the quaternion's norm (when the values are finite and within range)
};

// `pose`: position [m] (3) then quaternion x y z w (4), in the world frame; `twist`: linear
// [m/s] (3) then angular [rad/s] (3) in the base frame. Writes q_base = (position, the
// quaternion normalised) (7) and v_base = twist (6) when usable, else leaves them unwritten.
BaseVerdict base_q_v(const double pose[7], const double twist[6], double q_base[7],
                     double v_base[6]);

}  // namespace ffm_state

#endif  // FFM_DYNAMICS_CORE_CPP_BASE_STATE_HPP_
