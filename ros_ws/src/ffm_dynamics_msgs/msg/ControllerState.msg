# SPDX-License-Identifier: Apache-2.0
# What the coordinated controller did on one tick of the dynamics node: its pose errors, the
# base force its law implies (zero: the base has no thrusters), the energy it keeps passive.
# End effectors in the order of the dynamics node's ee_frames (m of them).
# header.stamp: stamp of the tick (joint state) the commands answer. header.frame_id: world.

std_msgs/Header header

float64[] position_error      # 3m: per EE, p_ei - p_c minus its target, world axes [m]
float64[] orientation_error   # 3m: per EE, vector part of quat(R_wei,d^T R_wei), EE axes
float64[3] base_error         # base attitude error, vector part of quat(R_wb,d^T R_wb), base
                              # frame; the angle of an error is 2 asin |vector part| [rad]
geometry_msgs/Vector3 base_force  # u[0:3] = R_cb^T f_c of u = Gamma_ext^T w_hat, base frame
                                  # [N]: zero to round-off, and never commanded
float64 energy                # 1/2 nu_breve^T M_breve nu_breve + 1/2 zeta^T mu_K zeta + V [J]
bool feed_forward             # feed-forward applied (false when off or in the frozen tier)
bool frozen                   # the dynamics node's frozen tier was in force
uint32 clipped                # actuator axes clipped to their limits this tick [count]
float64[] w_hat               # reduced forces [0 (3); tau_breve (3+6m); w_zeta (r)], SI
