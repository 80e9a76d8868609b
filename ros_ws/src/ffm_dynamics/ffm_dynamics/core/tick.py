# SPDX-License-Identifier: Apache-2.0
"""The result of one tick of :class:`~ffm_dynamics.core.dynamics.DynamicsCore`."""

from dataclasses import dataclass

import numpy as np

from .tiers import Tier

__all__ = ['Tick', 'tick_from_fields']


@dataclass(frozen=True)
class Tick:
    """Everything one tick computes; ``N = 6 + n``, ``N_ext = 13`` (n = 7) or ``12`` (n = 6).

    Frames: ``w`` world (inertial), ``b`` base, ``c`` system CoM with world orientation,
    ``e`` end effector. Velocities in Pinocchio's free-flyer convention (base twist in the
    base frame). SI units. Arrays are float64 and new on every tick, except that a frozen
    tick returns the very (read-only) ``j_oplus_inv``, ``n_hat``, ``k_hat`` and ``z_a`` of
    the tick it froze; fields of one tick may share memory. Treat them all as read-only.
    Every field is finite.
    """

    sigma_g: float
    """sigma_min(Gamma)."""
    sigma_max: float
    """sigma_max(Gamma)."""
    kappa: float
    """sigma_max / sigma_min of Gamma, capped at 1 / machine epsilon."""
    sigma_min_j: float
    """sigma_min(J_oplus)."""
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
    """(6,) EE twist about the CoM, [linear; angular] in frame e [m/s, rad/s]."""
    zeta: float
    """Self-motion speed z_a^T v (0 for n = 6)."""
    j_oplus: np.ndarray
    """(6, n) circumcentroidal EE Jacobian."""
    j_oplus_inv: np.ndarray
    """(n, 6) the tier's inverse of J_oplus."""
    gamma: np.ndarray
    """(12, N) coordinated map [v_b; w_b; qdot] -> [v_c; w_b; nu_e_oplus]."""
    gamma_dot: np.ndarray
    """(12, N) time derivative of Gamma along v."""
    gamma_ext: np.ndarray
    """(N_ext, N) [Gamma; z_a^T] (Gamma for n = 6)."""
    gamma_ext_dot: np.ndarray
    """(N_ext, N) its time derivative (ruler row 0 when frozen)."""
    gamma_ext_inv: np.ndarray
    """(N, N_ext) inverse of gamma_ext."""
    m: np.ndarray
    """(N, N) joint-space mass matrix M(q)."""
    c: np.ndarray
    """(N, N) Coriolis matrix C(q, v) (Mdot = C + C^T)."""
    m_hat: np.ndarray
    """(N_ext, N_ext) Gamma_ext^-T M Gamma_ext^-1 = blockdiag(m E, M_breve, mu_k)."""
    c_hat: np.ndarray
    """(N_ext, N_ext) Gamma_ext^-T (C - M Gamma_ext^-1 Gamma_ext_dot) Gamma_ext^-1."""
    m_breve: np.ndarray
    """(9, 9) attitude + end-effector block of m_hat."""
    c_breve: np.ndarray
    """(9, 9) attitude + end-effector block of c_hat."""
    c_c: np.ndarray
    """(9, 3) coupling of v_c into the breve block (zero up to round-off)."""
    decoupling_residual: float
    """Largest |entry| of m_hat's off-diagonal blocks / largest |entry| of m_hat."""
    n_hat: np.ndarray
    """(n,) unit self-motion direction of the arm ((0,) for n = 6)."""
    k_hat: np.ndarray
    """(N,) self-motion [-Jbar_v n_hat; 0; n_hat], Gamma k_hat = 0 ((0,) for n = 6)."""
    z_a: np.ndarray
    """(N,) mass-weighted ruler M k_hat / mu_k ((0,) for n = 6)."""
    mu_k: float
    """m_hat[-1, -1]: k_hat^T M k_hat unless frozen (0 for n = 6)."""
    ruler_alignment: float
    """z_a^T k(q), k(q) the current self-motion vector: 1 unless frozen (1 for n = 6)."""
    ee_position_com: np.ndarray
    """(3,) p_e - p_c: EE origin from the system CoM, world axes [m]."""
    ee_rotation: np.ndarray
    """(3, 3) R_we: the EE frame's orientation in the world."""


_new = object.__new__
_setattr = object.__setattr__


def tick_from_fields(fields):
    """The :class:`Tick` equal to ``Tick(**fields)``; ``fields`` must name every field once.

    The generated ``__init__`` of a frozen dataclass pays an ``object.__setattr__`` per field,
    about 6 us for the 39 fields; here the dict (which the caller gives up) becomes the
    instance's ``__dict__`` in one call.
    """
    tick = _new(Tick)
    _setattr(tick, '__dict__', fields)
    return tick
