# SPDX-License-Identifier: Apache-2.0
"""The reference of :mod:`ffm_dynamics.runtime.cdr_out`: the outputs as rclpy messages, filled
field by field from a core ``Tick``.

Large arrays are assigned whole (:func:`~ffm_dynamics.ros.stamps.doubles`), never element by
element. Generalized vectors are ordered ``[base linear (3), base angular (3), arm joints
(n)]``, with the base twist in the base frame.
"""

import numpy as np
import pinocchio as pin
from geometry_msgs.msg import Pose

from ffm_dynamics.ros.stamps import doubles
from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion

__all__ = ['fill_conditioning', 'fill_reduced_dynamics', 'fill_self_motion', 'new_outputs']


def new_outputs(joint_names, base_frame: str, world_frame: str):
    """The three output messages, made once and refilled every tick.

    ``Conditioning`` and ``SelfMotion`` carry ``base_frame`` (generalized coordinates with the
    base twist in the base frame); ``ReducedDynamics`` carries ``world_frame``, the frame of
    ``v_c`` (``nu_e_oplus`` is in the end-effector frame, as its comment says).
    """
    conditioning = Conditioning()
    conditioning.header.frame_id = base_frame
    self_motion = SelfMotion()
    self_motion.header.frame_id = base_frame
    self_motion.joint_names = list(joint_names)
    reduced = ReducedDynamics()
    reduced.header.frame_id = world_frame
    return conditioning, self_motion, reduced


def _fill_matrix(msg: Matrix, values: np.ndarray):
    msg.rows, msg.cols = values.shape
    msg.data = doubles(values)


def fill_conditioning(msg: Conditioning, tick, stamp) -> Conditioning:
    """Copy a core ``Tick``'s conditioning fields into ``msg``."""
    msg.header.stamp = stamp
    msg.sigma_g = tick.sigma_g
    msg.sigma_max = tick.sigma_max
    msg.kappa = tick.kappa
    msg.sigma_min_j = tick.sigma_min_j
    msg.tier = int(tick.tier)
    msg.lambda_j = tick.lambda_j
    msg.sigma_c2 = tick.sigma_c2
    msg.sigma_c3 = tick.sigma_c3
    msg.ticks_in_tier = min(tick.ticks_in_tier, 0xFFFFFFFF)
    msg.ee_frames = list(tick.ee_frames)
    msg.ee_sigma_block = doubles(tick.ee_sigma_block)
    msg.ee_sigma_held = doubles(tick.ee_sigma_held)
    msg.limiting_ee = int(tick.limiting_ee)
    return msg


def fill_self_motion(msg: SelfMotion, tick, stamp) -> SelfMotion:
    """Copy a core ``Tick``'s self-motion fields into ``msg`` (matrices of r columns, none
    for r = 0)."""
    msg.header.stamp = stamp
    msg.r = tick.r
    _fill_matrix(msg.n_hat, tick.n_basis)
    _fill_matrix(msg.k_hat, tick.k_basis)
    _fill_matrix(msg.z_a, tick.z_basis)
    _fill_matrix(msg.mu_k, tick.mu_k_matrix)
    msg.zeta = doubles(tick.zetas)
    msg.frozen = tick.frozen
    msg.ruler_alignment = tick.ruler_sigma_min
    return msg


def _quaternion_xyzw(rotation: np.ndarray) -> list:
    """Unit quaternion x y z w (w >= 0) of a rotation matrix."""
    xyzw = pin.Quaternion(rotation).normalized().coeffs()
    return (xyzw if xyzw[3] >= 0.0 else -xyzw).tolist()


def fill_reduced_dynamics(msg: ReducedDynamics, tick, stamp, q_base: np.ndarray,
                          v_base: np.ndarray) -> ReducedDynamics:
    """Copy a core ``Tick``'s reduced equations of motion into ``msg``.

    ``q_base`` (position [m], quaternion xyzw; 7) and ``v_base`` (twist in the base frame
    [m/s, rad/s]; 6) are the base state the tick was computed with
    (:attr:`ffm_dynamics.runtime.session.Served.q_base`, ``v_base``): they give
    ``base_orientation`` and ``w_b``.
    """
    msg.header.stamp = stamp
    msg.mass = tick.mass
    msg.v_c.x, msg.v_c.y, msg.v_c.z = tick.v_c.tolist()
    msg.w_b.x, msg.w_b.y, msg.w_b.z = v_base[3:6].tolist()
    poses = []
    for p_ce, r_we in zip(tick.ee_positions_com, tick.ee_rotations):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = p_ce.tolist()
        q = pose.orientation
        q.x, q.y, q.z, q.w = _quaternion_xyzw(r_we)
        poses.append(pose)
    msg.ee_poses_com = poses
    base_q = msg.base_orientation
    base_q.x, base_q.y, base_q.z, base_q.w = q_base[3:7].tolist()
    msg.nu_e_oplus = doubles(tick.nu_e_oplus)
    msg.zeta = doubles(tick.zetas)
    _fill_matrix(msg.gamma, tick.gamma)
    _fill_matrix(msg.gamma_dot, tick.gamma_ext_dot)
    _fill_matrix(msg.m_hat, tick.m_hat)
    _fill_matrix(msg.c_hat, tick.c_hat)
    _fill_matrix(msg.m_breve, tick.m_breve)
    _fill_matrix(msg.c_breve, tick.c_breve)
    _fill_matrix(msg.c_c, tick.c_c)
    msg.decoupling_residual = tick.decoupling_residual
    return msg
