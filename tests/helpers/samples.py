# SPDX-License-Identifier: Apache-2.0
"""One message of each ffm_dynamics_msgs type, with distinctive values in every field.

Values are chosen so that a field swapped, truncated or rounded to float32 shows: irrational
fractions, negative and huge numbers, two 7-DOF arms' worth of entries (m = 2 end effectors,
n = 14 joints, r = 2 self-motion speeds).
"""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import Header

from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion

N = 14
M = 2
R = N - 6 * M
JOINTS = [f"{side}_{j}" for side in ("left", "right")
          for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
EE_FRAMES = ["left_gripper", "right_gripper"]


def header(frame: str = "panda_link0") -> Header:
    return Header(stamp=Time(sec=1_700_000_123, nanosec=456_789_012), frame_id=frame)


def values(count: int, offset: float = 0.0) -> list:
    return [math.sqrt(2.0 + i) * (-1) ** i + offset for i in range(count)]


def matrix(rows: int, cols: int, offset: float) -> Matrix:
    return Matrix(rows=rows, cols=cols, data=values(rows * cols, offset))


def conditioning() -> Conditioning:
    return Conditioning(
        header=header(), sigma_g=0.1234567890123, sigma_max=12.3456789, kappa=1.0e8 / 3.0,
        sigma_min_j=math.pi / 100, tier=Conditioning.TIER_DAMPED, lambda_j=0.0314159,
        sigma_c2=0.05, sigma_c3=0.01, ticks_in_tier=4_000_000_000, ee_frames=EE_FRAMES,
        ee_sigma_block=values(M, 0.25), ee_sigma_held=values(M, 0.125), limiting_ee=1)


def self_motion() -> SelfMotion:
    return SelfMotion(
        header=header(), joint_names=JOINTS, r=R, n_hat=matrix(N, R, 0.5),
        k_hat=matrix(6 + N, R, 1.5), z_a=matrix(6 + N, R, -2.5), mu_k=matrix(R, R, 1.0 / 7.0),
        zeta=values(R, -0.75), frozen=True, ruler_alignment=0.999999999)


def reduced_dynamics() -> ReducedDynamics:
    nv = 6 + N
    return ReducedDynamics(
        header=header(), mass=103.25, v_c=Vector3(x=1e-17, y=-2.5, z=math.e),
        ee_poses_com=[Pose(position=Point(x=0.5 + i, y=-1e-3, z=math.pi),
                           orientation=Quaternion(x=0.5, y=-0.5, z=0.5, w=(-1) ** i * 0.5))
                      for i in range(M)],
        nu_e_oplus=values(6 * M, 3.0), zeta=values(R, -0.75), gamma=matrix(6 + 6 * M, nv, 0.1),
        gamma_dot=matrix(nv, nv, 0.2), m_hat=matrix(nv, nv, 0.3), c_hat=matrix(nv, nv, 0.4),
        m_breve=matrix(3 + 6 * M, 3 + 6 * M, 0.5), c_breve=matrix(3 + 6 * M, 3 + 6 * M, 0.6),
        c_c=matrix(3 + 6 * M, 3, 0.7), decoupling_residual=1.5e-16)


SAMPLES = {
    "sample/conditioning": conditioning,
    "sample/self_motion": self_motion,
    "sample/reduced_dynamics": reduced_dynamics,
}
