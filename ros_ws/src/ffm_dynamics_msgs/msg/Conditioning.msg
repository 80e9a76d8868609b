# SPDX-License-Identifier: Apache-2.0
# Conditioning of the coordinated map Gamma and of the stacked circumcentroidal end-effector
# Jacobian J_oplus = [J_oplus_1; ...; J_oplus_m] (6m x n) of m end effectors, and the tier of
# the damped inverse of J_oplus in force.
# header.stamp: stamp of the joint state this tick used. header.frame_id: the base frame.

# Tier of the three-tier damped inverse of J_oplus (mirrors ffm_dynamics.core.Tier).
uint8 TIER_EXACT=0   # sigma_g >= sigma_c2: exact inverse V diag(1/s) U^T
uint8 TIER_DAMPED=1  # sigma_c3 <= sigma_g < sigma_c2: Tikhonov inverse with lambda_j
uint8 TIER_FROZEN=2  # sigma_g < sigma_c3: last inverse and self-motion basis reused

std_msgs/Header header

float64 sigma_g      # sigma_min of the (6+6m) x (6+n) Gamma [mixed units, SI]
float64 sigma_max    # sigma_max(Gamma) [mixed units, SI]
float64 kappa        # condition number sigma_max / sigma_g [dimensionless]
float64 sigma_min_j  # sigma_min of the stacked J_oplus, over its 6m singular values [mixed SI]
uint8 tier           # one of TIER_* above: one EE sets the tier of the whole robot
float64 lambda_j     # Tikhonov damping in force [same units as sigma_min_j]; 0 when exact
float64 sigma_c2     # threshold exact/damped in force [same units as sigma_g]
float64 sigma_c3     # threshold damped/frozen (freeze floor) in force [same units as sigma_g]
uint32 ticks_in_tier # consecutive ticks in the current tier, this one included [count]

# Per end effector, in the row-block order of Gamma (m entries each).
string[] ee_frames       # end-effector frame names
float64[] ee_sigma_block # sigma_min(J_oplus_i), the EE's 6 x n block alone [mixed SI]
float64[] ee_sigma_held  # sigma_min(J_oplus_i P_-i): EE i moving while the others hold still
                         # about the CoM; sigma_min_j <= held_i <= block_i [mixed SI]
uint32 limiting_ee       # index in ee_frames of the least held sigma: the EE limiting sigma_g
