# SPDX-License-Identifier: Apache-2.0
# Reduced equations of motion of a free-flying robot with m end effectors and n joints
# (r = n - 6m) in the coordinates
# nu = Gamma_ext v = [v_c (3); w_b (3); nu_e1_oplus (6); ...; nu_em_oplus (6); zeta (r)].
# Generalized velocity v = [base linear (3) m/s, base angular (3) rad/s, joints (n) rad/s],
# base twist in the base frame (Pinocchio free-flyer convention, REP 103, SI units).
# End effectors in the order of Conditioning's ee_frames.
# header.stamp: stamp of the joint state this tick used. header.frame_id: the world frame,
# that of v_c (base_state's header.frame_id, else the node's world_frame parameter).
# All matrices are row-major (see Matrix.msg).

std_msgs/Header header

float64 mass                   # total system mass m [kg]
geometry_msgs/Vector3 v_c      # system centre-of-mass velocity, world frame [m/s]
geometry_msgs/Vector3 w_b      # base angular velocity, base frame [rad/s] (nu[3:6])
# Pose of each end effector relative to the system CoM (m entries): position p_ei - p_c in
# world axes [m], orientation R_wei (EE axes in the world frame). A controller's EE errors
# need nothing else.
geometry_msgs/Pose[] ee_poses_com
# Base orientation R_wb of the base state this tick was computed with (the one paired with
# the joint state of header.stamp), so that a consumer's attitude error matches the tick.
geometry_msgs/Quaternion base_orientation
float64[] nu_e_oplus           # 6m circumcentroidal EE twists, each in its EE frame,
                               # [linear m/s; angular rad/s] per EE
float64[] zeta                 # r self-motion speeds z_a^T v (as SelfMotion)
Matrix gamma                   # coordinated map Gamma, (6+6m) x (6+n) [mixed SI]
Matrix gamma_dot               # time derivative of Gamma_ext, (6+n) x (6+n) [per second]
Matrix m_hat                   # reduced inertia Gamma_ext^-T M Gamma_ext^-1, (6+n) square
                               # [kg, kg m^2]
Matrix c_hat                   # reduced Coriolis matrix, (6+n) square [M_hat units per second]
Matrix m_breve                 # (3+6m) square attitude + end-effector inertia block of M_hat
Matrix c_breve                 # (3+6m) square attitude + end-effector Coriolis block of C_hat
Matrix c_c                     # (3+6m) x 3 coupling of breve_v to v_c in C_hat; zero up to
                               # round-off
float64 decoupling_residual    # largest off-diagonal block of M_hat over its norm [dimensionless]
