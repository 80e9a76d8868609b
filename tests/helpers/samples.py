# SPDX-License-Identifier: Apache-2.0
"""One message of each ffm_dynamics_msgs type, with distinctive values in every field.

Values are chosen so that a field swapped, truncated or rounded to float32 shows: irrational
fractions, negative and huge numbers, a 7-DOF arm's worth of entries.
"""

import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3
from std_msgs.msg import Header

from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion

N = 7
JOINTS = [f"panda_joint{i}" for i in range(1, N + 1)]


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
        sigma_c2=0.05, sigma_c3=0.01, ticks_in_tier=4_000_000_000)


def self_motion() -> SelfMotion:
    return SelfMotion(
        header=header(), joint_names=JOINTS, n_hat=values(N, 0.5), k_hat=values(6 + N, 1.5),
        z_a=values(6 + N, -2.5), mu_k=1.0 / 7.0, frozen=True, ruler_alignment=0.999999999)


def reduced_dynamics() -> ReducedDynamics:
    nv = 6 + N
    return ReducedDynamics(
        header=header(), mass=103.25, v_c=Vector3(x=1e-17, y=-2.5, z=math.e),
        nu_e_oplus=values(6, 3.0), zeta=-0.75, gamma=matrix(12, nv, 0.1),
        gamma_dot=matrix(13, nv, 0.2), m_hat=matrix(nv, nv, 0.3), c_hat=matrix(nv, nv, 0.4),
        m_breve=matrix(9, 9, 0.5), c_breve=matrix(9, 9, 0.6), c_c=matrix(9, 3, 0.7),
        decoupling_residual=1.5e-16)


SAMPLES = {
    "sample/conditioning": conditioning,
    "sample/self_motion": self_motion,
    "sample/reduced_dynamics": reduced_dynamics,
}
