# SPDX-License-Identifier: Apache-2.0
"""The result of one tick of :class:`~ffm_dynamics.core.dynamics.DynamicsCore`."""

from dataclasses import dataclass

import numpy as np

from .tiers import Tier

__all__ = ['Tick', 'TickCdr', 'tick_from_fields']


@dataclass(frozen=True)
class Tick:
    """Everything one tick computes, for ``m`` end effectors and ``n`` arm joints.

    Sizes: ``N = 6 + n`` generalized velocities, ``r = n - 6 m >= 0`` self-motion speeds,
    ``G = 6 + 6 m`` rows of Gamma; ``N_ext = G + r = N`` rows of Gamma_ext (13 for one EE
    and 7 joints, 12 for one EE and 6). Row blocks of Gamma and of the reduced coordinates
    ``nu = Gamma_ext v``: ``[v_c (3); w_b (3); nu_e1_oplus (6); ...; nu_em_oplus (6);
    zeta (r)]``, the EEs in the order of ``ee_frames``.

    Frames: ``w`` world (inertial), ``b`` base, ``c`` system CoM with world orientation,
    ``e_i`` end effector i. Velocities in Pinocchio's free-flyer convention (base twist in
    the base frame). SI units. Arrays are float64 and new on every tick, except that a
    frozen tick returns the very (read-only) ``j_oplus_inv``, ``n_basis``, ``k_basis`` and
    ``z_basis`` of the tick it froze; fields of one tick may share memory. Treat them all as
    read-only. Every field is finite.

    The properties named for one EE or one self-motion vector keep their single-EE meaning,
    derived from the general fields: ``ee_position_com`` and ``ee_rotation`` are those of the
    first EE; ``n_hat``, ``k_hat``, ``z_a``, ``zeta`` and ``mu_k`` the first column (entry)
    of ``n_basis``, ``k_basis``, ``z_basis``, ``zetas`` and ``mu_k_matrix``, which is all of
    them when r = 1 (empty, or 0, when r = 0).
    """

    sigma_g: float
    """sigma_min(Gamma)."""
    sigma_max: float
    """sigma_max(Gamma)."""
    kappa: float
    """sigma_max / sigma_min of Gamma, capped at 1 / machine epsilon."""
    sigma_min_j: float
    """sigma_min of the stacked J_oplus (6 m x n): the smallest of its 6 m singular values."""
    tier: Tier
    ticks_in_tier: int
    """Consecutive ticks in ``tier``, this one included."""
    sigma_c2: float
    sigma_c3: float
    """Thresholds in force for this tick."""
    lambda_j: float
    """Damping of ``j_oplus_inv``: 0 when exact; when frozen, that of the frozen inverse."""
    frozen: bool
    """``tier == Tier.FROZEN``: inverse, n_hat, k_hat, z_a reused from a higher tier."""
    freeze_unavailable: bool
    """Below sigma_c3 with nothing to freeze yet: damped inverse and a fresh basis used."""
    mass: float
    """Total mass m [kg]."""
    p_bc: np.ndarray
    """(3,) system CoM from the base origin, base frame [m]."""
    jbar_v: np.ndarray
    """(3, n) mass-averaged linear Jacobian, base frame."""
    v_c: np.ndarray
    """(3,) CoM velocity, world frame [m/s] (Pinocchio's ``data.vcom[0]``)."""
    nu_e_oplus: np.ndarray
    """(6 m,) EE twists about the CoM, stacked in EE order; each [linear; angular] in its
    frame e_i [m/s, rad/s]."""
    j_oplus: np.ndarray
    """(6 m, n) stacked circumcentroidal EE Jacobian [J_oplus_1; ...; J_oplus_m]."""
    j_oplus_inv: np.ndarray
    """(n, 6 m) the tier's inverse of J_oplus."""
    gamma: np.ndarray
    """(G, N) coordinated map [v_b; w_b; qdot] -> [v_c; w_b; nu_e1_oplus; ...]."""
    gamma_dot: np.ndarray
    """(G, N) time derivative of Gamma along v."""
    gamma_ext: np.ndarray
    """(N_ext, N) [Gamma; Z_a^T] (Gamma for r = 0)."""
    gamma_ext_dot: np.ndarray
    """(N_ext, N) its time derivative (ruler rows 0 when frozen)."""
    gamma_ext_inv: np.ndarray
    """(N, N_ext) inverse of gamma_ext."""
    m: np.ndarray
    """(N, N) joint-space mass matrix M(q)."""
    c: np.ndarray
    """(N, N) Coriolis matrix C(q, v) (Mdot = C + C^T)."""
    m_hat: np.ndarray
    """(N_ext, N_ext) Gamma_ext^-T M Gamma_ext^-1 = blockdiag(m E, M_breve, mu_K)."""
    c_hat: np.ndarray
    """(N_ext, N_ext) Gamma_ext^-T (C - M Gamma_ext^-1 Gamma_ext_dot) Gamma_ext^-1."""
    m_breve: np.ndarray
    """(3 + 6 m, 3 + 6 m) attitude + end-effector block of m_hat, m_hat[3:G, 3:G]."""
    c_breve: np.ndarray
    """(3 + 6 m, 3 + 6 m) attitude + end-effector block of c_hat."""
    c_c: np.ndarray
    """(3 + 6 m, 3) coupling of v_c into the breve block (zero up to round-off)."""
    decoupling_residual: float
    """Largest |entry| of m_hat's off-diagonal blocks / largest |entry| of m_hat."""
    ruler_alignment: float
    """For r = 1, z_a^T k(q), k(q) the current self-motion vector (signed); for r > 1,
    ``ruler_sigma_min``; 1 unless frozen, and for r = 0."""
    ee_frames: tuple
    """(m,) names of the EE frames, in the order of the row blocks."""
    r: int
    """Redundancy n - 6 m: the number of self-motion speeds."""
    ee_positions_com: np.ndarray
    """(m, 3) p_ei - p_c for each EE, world axes [m]."""
    ee_rotations: np.ndarray
    """(m, 3, 3) R_wei for each EE."""
    ee_sigma_block: np.ndarray
    """(m,) sigma_min(J_oplus_i), each EE's 6 x n block alone."""
    ee_sigma_held: np.ndarray
    """(m,) sigma_min(J_oplus_i P_-i), P_-i the projector onto the kernel of the other EEs'
    blocks: EE i's motion about the CoM with the others held still about it. Always
    sigma_min_j <= ee_sigma_held[i] <= ee_sigma_block[i]; all equal for m = 1."""
    limiting_ee: int
    """argmin of ee_sigma_held: the EE that limits sigma_G."""
    n_basis: np.ndarray
    """(n, r) orthonormal basis of ker J_oplus, continued from tick to tick (Procrustes)."""
    k_basis: np.ndarray
    """(N, r) K_hat = [-Jbar_v N_hat; 0; N_hat]: Gamma K_hat = 0."""
    z_basis: np.ndarray
    """(N, r) Z_a = M K_hat mu_K^-1 (rows 0:3 zero): the ruler, zeta = Z_a^T v."""
    mu_k_matrix: np.ndarray
    """(r, r) m_hat[G:, G:]: K_hat^T M K_hat unless frozen."""
    zetas: np.ndarray
    """(r,) self-motion speeds Z_a^T v."""
    ruler_sigma_min: float
    """sigma_min(Z_a^T K_hat(q)) (r x r), K_hat(q) the current basis: 1 unless frozen (1 for
    r = 0). Gamma_ext is invertible iff it is not zero."""

    @property
    def n_hat(self) -> np.ndarray:
        """(n,) first self-motion direction n_basis[:, 0] ((0,) for r = 0)."""
        return self.n_basis[:, 0] if self.r else _NO_VECTOR

    @property
    def k_hat(self) -> np.ndarray:
        """(N,) k_basis[:, 0] = [-Jbar_v n_hat; 0; n_hat], Gamma k_hat = 0 ((0,) for r = 0)."""
        return self.k_basis[:, 0] if self.r else _NO_VECTOR

    @property
    def z_a(self) -> np.ndarray:
        """(N,) z_basis[:, 0]; for r = 1 the mass-weighted ruler M k_hat / mu_k ((0,) for
        r = 0)."""
        return self.z_basis[:, 0] if self.r else _NO_VECTOR

    @property
    def zeta(self) -> float:
        """First self-motion speed ``zetas[0]`` (0 for r = 0)."""
        return float(self.zetas[0]) if self.r else 0.0

    @property
    def mu_k(self) -> float:
        """m_hat[G, G] = mu_k_matrix[0, 0]: k_hat^T M k_hat unless frozen (0 for r = 0)."""
        return float(self.mu_k_matrix[0, 0]) if self.r else 0.0

    @property
    def ee_position_com(self) -> np.ndarray:
        """(3,) p_e1 - p_c: the first EE's origin from the system CoM, world axes [m]."""
        return self.ee_positions_com[0]

    @property
    def ee_rotation(self) -> np.ndarray:
        """(3, 3) R_we1: the first EE frame's orientation in the world."""
        return self.ee_rotations[0]


_NO_VECTOR = np.zeros(0)
_NO_VECTOR.setflags(write=False)


_new = object.__new__
_setattr = object.__setattr__


def tick_from_fields(fields):
    """The :class:`Tick` equal to ``Tick(**fields)``; ``fields`` must name every field once.

    The generated ``__init__`` of a frozen dataclass pays an ``object.__setattr__`` per field,
    about 7 us for the 45 fields; here the dict (which the caller gives up) becomes the
    instance's ``__dict__`` in one call.
    """
    tick = _new(Tick)
    _setattr(tick, '__dict__', fields)
    return tick


@dataclass(frozen=True, slots=True)
class TickCdr:
    """One tick of :meth:`~ffm_dynamics.core.dynamics.DynamicsCore.step_cdr`: the node's three
    outputs as the CDR bytes a publisher sends (XCDR1 in the host's byte order, the bytes of
    :class:`ffm_dynamics.runtime.cdr_out.OutputWriter` for the same tick), and the tier and
    sigma_G the node's health keeps. The :class:`Tick` is made only when asked for
    (:meth:`~ffm_dynamics.core.dynamics.DynamicsCore.last_tick`).

    Slotted: it is made on every tick of the node, and slots make it the cheaper to build.
    """

    conditioning: bytes
    """``ffm_dynamics_msgs/Conditioning``, frame_id the base frame."""
    self_motion: bytes
    """``ffm_dynamics_msgs/SelfMotion``, frame_id the base frame."""
    reduced_dynamics: bytes | None
    """``ffm_dynamics_msgs/ReducedDynamics`` in the world frame given, None when not asked."""
    tier: Tier
    sigma_g: float
    """sigma_min(Gamma), as :attr:`Tick.sigma_g`."""
