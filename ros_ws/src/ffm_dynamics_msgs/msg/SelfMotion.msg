# SPDX-License-Identifier: Apache-2.0
# Self-motion of the redundant arm: the one motion that changes none of
# [v_c; w_b; nu_e_oplus]. All arrays are empty when the arm has no redundancy (n = 6).
# header.stamp: stamp of the joint state this tick used. header.frame_id: the base frame
# (k_hat and z_a are in generalized coordinates, base twist in the base frame).

std_msgs/Header header

string[] joint_names  # arm joint names, the order of n_hat and of the last n entries below
float64[] n_hat       # unit null-space direction of J_oplus (n entries) [rad/s per unit zeta]
float64[] k_hat       # self-motion generalized velocity (6+n), [base linear (3) m/s,
                      # base angular (3) rad/s, arm joints (n) rad/s] per unit zeta
float64[] z_a         # mass-weighted ruler (6+n), zeta = z_a . v, same ordering as k_hat
                      # [s/m, s/rad ...: inverse units of k_hat]
float64 mu_k          # k_hat^T M k_hat, inertia of the self-motion [kg m^2 (mixed SI)]
bool frozen           # true when k_hat and z_a are reused from the last unfrozen tick
float64 ruler_alignment  # z_a^T k_hat(q) at the current configuration [dimensionless];
                         # 1 when fresh, its drift from 1 measures a frozen ruler's validity
