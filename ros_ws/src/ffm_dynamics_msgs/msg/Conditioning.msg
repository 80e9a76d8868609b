# SPDX-License-Identifier: Apache-2.0
# Conditioning of the coordinated map Gamma and of the circumcentroidal
# end-effector Jacobian J_oplus, and the tier of the damped inverse of J_oplus in force.
# header.stamp: stamp of the joint state this tick used. header.frame_id: the base frame.

# Tier of the three-tier damped inverse of J_oplus (mirrors ffm_dynamics.core.Tier).
uint8 TIER_EXACT=0   # sigma_g >= sigma_c2: exact inverse V diag(1/s) U^T
uint8 TIER_DAMPED=1  # sigma_c3 <= sigma_g < sigma_c2: Tikhonov inverse with lambda_j
uint8 TIER_FROZEN=2  # sigma_g < sigma_c3: last inverse and self-motion vectors reused

std_msgs/Header header

float64 sigma_g      # sigma_min(Gamma), smallest singular value of Gamma [mixed units, SI]
float64 sigma_max    # sigma_max(Gamma) [mixed units, SI]
float64 kappa        # condition number sigma_max / sigma_g [dimensionless]
float64 sigma_min_j  # sigma_min(J_oplus) [mixed units, SI]
uint8 tier           # one of TIER_* above
float64 lambda_j     # Tikhonov damping in force [same units as sigma_min_j]; 0 when exact
float64 sigma_c2     # threshold exact/damped in force [same units as sigma_g]
float64 sigma_c3     # threshold damped/frozen (freeze floor) in force [same units as sigma_g]
uint32 ticks_in_tier # consecutive ticks in the current tier, this one included [count]
