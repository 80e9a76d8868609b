// SPDX-License-Identifier: Apache-2.0
//
// See base_state.hpp. CMakeLists.txt compiles this file with -ffp-contract=off: a fused
// multiply-add in the squared norm would round differently from Python's floats, and the
// normalised quaternion, which the outputs carry, would differ in its last bit.

#include "base_state.hpp"

#include <cmath>

namespace ffm_state
{

namespace
{

// state_from_ros's per-field check: any NaN or infinity first, then any entry beyond
// kMaxAbsValue. (state_from_ros first tests the norm of all the values at once and checks the
// fields only when it fails; as the norm is at least each entry's magnitude, the outcome is
// the fields' check either way.)
BaseCheck field_check(const double * values, int n)
{
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) {
      return BaseCheck::kNan;
    }
  }
  for (int i = 0; i < n; ++i) {
    if (std::fabs(values[i]) > kMaxAbsValue) {
      return BaseCheck::kRange;
    }
  }
  return BaseCheck::kOk;
}

}  // namespace

BaseVerdict base_q_v(const double pose[7], const double twist[6], double q_base[7],
                     double v_base[6])
{
  const double * fields[3] = {pose, pose + 3, twist};
  const int sizes[3] = {3, 4, 6};
  for (int f = 0; f < 3; ++f) {
    const BaseCheck check = field_check(fields[f], sizes[f]);
    if (check != BaseCheck::kOk) {
      return {check, f, 0.0};
    }
  }
  const double x = pose[3], y = pose[4], z = pose[5], w = pose[6];
  // The order of state.py's _squared_norm: ((x x + y y) + z z) + w w.
  const double norm = std::sqrt(((x * x + y * y) + z * z) + w * w);
  if (std::fabs(norm - 1.0) > kQuaternionNormTolerance) {
    return {BaseCheck::kQuaternion, 1, norm};
  }
  for (int i = 0; i < 3; ++i) {
    q_base[i] = pose[i];
  }
  for (int i = 3; i < 7; ++i) {
    q_base[i] = pose[i] / norm;
  }
  for (int i = 0; i < 6; ++i) {
    v_base[i] = twist[i];
  }
  return {BaseCheck::kOk, -1, norm};
}

}  // namespace ffm_state
