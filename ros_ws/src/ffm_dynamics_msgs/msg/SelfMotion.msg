# SPDX-License-Identifier: Apache-2.0
# Self-motion of the robot: the r = n - 6m joint motions that change none of
# [v_c; w_b; nu_e1_oplus; ...; nu_em_oplus]. Every matrix has r columns, none when r = 0.
# The basis is continued from tick to tick (the Procrustes rule of docs/theory.md), so its
# columns are coordinates that depend on the history of ticks when r > 1.
# header.stamp: stamp of the joint state this tick used. header.frame_id: the base frame
# (k_hat and z_a are in generalized coordinates, base twist in the base frame).
# All matrices are row-major (see Matrix.msg).

std_msgs/Header header

string[] joint_names  # arm joint names, the order of n_hat's rows and of the last n rows below
uint32 r              # redundancy n - 6m: the number of self-motion speeds
Matrix n_hat          # n x r orthonormal basis of ker J_oplus [rad/s per unit zeta]
Matrix k_hat          # (6+n) x r self-motion generalized velocities, rows [base linear (3) m/s,
                      # base angular (3) rad/s, arm joints (n) rad/s] per unit zeta
Matrix z_a            # (6+n) x r mass-weighted ruler, zeta = z_a^T v, rows as k_hat
                      # [inverse units of k_hat]; its base-linear rows are zero
Matrix mu_k           # r x r k_hat^T M k_hat, inertia of the self-motion [kg m^2, mixed SI]
float64[] zeta        # r self-motion speeds z_a^T v [units of zeta]
bool frozen           # true when n_hat, k_hat and z_a are reused from the last unfrozen tick
float64 ruler_alignment  # sigma_min(z_a^T k_hat(q)) at the current configuration
                         # [dimensionless]: 1 when fresh (and when r = 0); its fall below 1
                         # measures a frozen ruler's validity
