# SPDX-License-Identifier: Apache-2.0
# Reduced equations of motion of the free-flying manipulator in the coordinates
# nu = Gamma_ext v = [v_c (3); w_b (3); nu_e_oplus (6); zeta (1 when n = 7)].
# Generalized velocity v = [base linear (3) m/s, base angular (3) rad/s, arm joints (n) rad/s],
# base twist in the base frame (Pinocchio free-flyer convention, REP 103, SI units).
# header.stamp: stamp of the joint state this tick used. header.frame_id: the world frame,
# that of v_c (base_state's header.frame_id, else the node's world_frame parameter).
# All matrices are row-major (see Matrix.msg).

std_msgs/Header header

float64 mass                   # total system mass m [kg]
geometry_msgs/Vector3 v_c      # system centre-of-mass velocity, world frame [m/s]
geometry_msgs/Vector3 w_b      # base angular velocity, base frame [rad/s] (nu[3:6])
# Pose of the end effector relative to the system CoM: position p_e - p_c in world axes [m],
# orientation R_we (EE axes in the world frame). A controller's EE error needs nothing else.
geometry_msgs/Pose ee_pose_com
# Base orientation R_wb of the base state this tick was computed with (the one paired with
# the joint state of header.stamp), so that a consumer's attitude error matches the tick.
geometry_msgs/Quaternion base_orientation
float64[6] nu_e_oplus          # circumcentroidal EE twist, EE frame, [linear m/s; angular rad/s]
float64 zeta                   # self-motion speed z_a . v [per unit of k_hat]; 0 when n = 6
Matrix gamma                   # coordinated map Gamma, 12 x (6+n) [mixed SI]
Matrix gamma_dot               # time derivative of Gamma_ext, (12 or 13) x (6+n) [per second]
Matrix m_hat                   # reduced inertia Gamma_ext^-T M Gamma_ext^-1, square [kg, kg m^2]
Matrix c_hat                   # reduced Coriolis matrix, square [M_hat units per second]
Matrix m_breve                 # 9 x 9 attitude + end-effector inertia block of M_hat
Matrix c_breve                 # 9 x 9 attitude + end-effector Coriolis block of C_hat
Matrix c_c                     # 9 x 3 coupling of breve_v to v_c in C_hat; zero up to round-off
float64 decoupling_residual    # largest off-diagonal block of M_hat over its norm [dimensionless]
