"""The tick: Gamma, M_hat, C_hat, the three-tier inverse of J_oplus and the self-motion basis.

Implements the circumcentroidal formulation (Giordano, Ott, Albu-Schaeffer, RA-L 2019) as
written in the project's seed document ``coupled-dynamics-core.md``; symbols follow it.

Implementation notes (all exact, see "Structure worth exploiting" there):

- Gamma is built from Pinocchio's CoM Jacobian ``Jcom = Ag[:3] / m`` (world frame) and the
  EE Jacobian ``J_e`` (LOCAL): ``R_wb = Jcom[:, :3]``, ``R_eb = J_e[:3, :3]``,
  ``Gamma[6:12] = J_e - [R_ec; 0] Jcom``.
- ``Gamma_ext^-1`` is the LU inverse of ``Gamma_ext`` (``[Gamma^{+M}, k_hat]`` to round-off
  when the ruler is fresh; the exact inverse with a frozen one). ``z_a[0:3] = 0`` is imposed
  (it holds exactly: k_hat carries no linear momentum).
- Near an exact singularity (``sigma_G < LU_FLOOR sigma_max`` or ``|alpha| < LU_FLOOR``,
  ``alpha = z_a^T k(q)``) it is assembled block-wise instead, from the n x n inverse of
  ``A = [J_oplus; z_q^T]``, ``A^-1 = [J^+ - n w^T / alpha, n / alpha]`` with ``J^+`` the
  pseudo-inverse of J_oplus, ``n`` its current null vector and ``w^T = z_q^T J^+``; there
  singular values below ``INVERSE_FLOOR * max(s_max, 1)`` and ``|alpha|`` below
  ``INVERSE_FLOOR`` are raised to those floors, so that every output stays finite where
  M_hat is undefined.
"""

import numpy as np
import pinocchio as pin

from .errors import ParameterError
from .linalg import inverse, singular_values, svd_full
from .state import validate_state
from .tick import Tick, tick_from_fields
from .tiers import SUGGESTED_THRESHOLDS, Thresholds, Tier, select_tier

__all__ = ['DynamicsCore', 'INVERSE_FLOOR', 'LU_FLOOR', 'SUGGESTED_THRESHOLDS', 'Tick']

INVERSE_FLOOR = 1e-9
LU_FLOOR = 1e-7
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False
_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
_EXACT, _DAMPED, _FROZEN = Tier.EXACT, Tier.DAMPED, Tier.FROZEN


class DynamicsCore:
    """Stateful per-tick computation for one robot.

    ``robot`` is a :class:`~ffm_dynamics.core.robot.RobotDescription` with n = 6 or 7 arm
    joints. ``sigma_c2 > sigma_c3 >= 0`` are the tier thresholds on sigma_G, ``lambda_j > 0``
    the damping, ``hysteresis >= 0`` the band by which sigma_G must clear a threshold to go
    back to a better tier (0: tiers exactly as specified). All finite; a bad value raises
    :class:`~ffm_dynamics.core.errors.ParameterError` (a ``ValueError``).

    State kept across :meth:`step` calls: the previous tier, the last ``n_hat`` (sign
    continuity), and the last inverse and ``(n_hat, k_hat, z_a)`` of a higher tier (what the
    frozen tier reuses). :meth:`reset` forgets it.
    """

    def __init__(self, robot, *, sigma_c2, sigma_c3, lambda_j, hysteresis=0.0):
        self._th = Thresholds.validated(sigma_c2, sigma_c3, lambda_j, hysteresis)
        model = robot.model
        self.robot = robot
        self.n = n = robot.n
        if n not in (6, 7):
            raise ParameterError('robot', robot.source, f'an arm of 6 or 7 joints, not {n}')
        self._model = model
        self._data = model.createData()
        self._fid = robot.ee_frame_id
        self._nq, self._nv = model.nq, model.nv
        self._redundant = n == 7
        self._mass = float(sum(inertia.mass for inertia in model.inertias))
        self._inv_mass = 1.0 / self._mass
        nv, ne = self._nv, self._nv if n == 7 else 12
        self._ext_template = np.zeros((2, ne, nv))  # [Gamma_ext, Gamma_ext_dot]
        self._ext_template[0, 3:6, 3:6] = np.eye(3)
        self._inv_template = np.zeros((nv, ne))
        self._inv_template[3:6, 3:6] = np.eye(3)
        mask = np.ones((ne, ne), dtype=bool)  # the off-diagonal blocks of M_hat
        mask[:3, :3] = False
        mask[3:12, 3:12] = False
        mask[12:, 12:] = False
        self._offdiag = np.flatnonzero(mask)
        self._ag_linear = self._data.Ag[:3]  # a view: computeCentroidalMapTimeVariation fills it
        # -p_bc^x = [[0, z, -y], [-z, 0, x], [y, -x, 0]] sits in columns 3:6 of R_bw Jcom, the
        # first of the 2 x 3 x nv R_bw [Jcom, dJcom].
        self._p_bc_index = np.ravel_multi_index(((0, 0, 0), (1, 2, 0), (5, 3, 4)), (2, 3, nv))
        self._skew_map = np.zeros((3, 3, 3))  # self._skew_map.dot(w) = w^x
        for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            self._skew_map[i, j, k], self._skew_map[j, i, k] = -1.0, 1.0
        self._h_template = np.zeros((6, 9))
        self._h_template[:, 3:] = -np.eye(6)
        self.reset()

    @property
    def thresholds(self):
        """The :class:`~ffm_dynamics.core.tiers.Thresholds` in force."""
        return self._th

    def set_thresholds(self, *, sigma_c2=None, sigma_c3=None, lambda_j=None, hysteresis=None):
        """Change some parameters (``None`` keeps one) from the next tick; all or nothing."""
        th = self._th
        self._th = Thresholds.validated(
            th.sigma_c2 if sigma_c2 is None else sigma_c2,
            th.sigma_c3 if sigma_c3 is None else sigma_c3,
            th.lambda_j if lambda_j is None else lambda_j,
            th.hysteresis if hysteresis is None else hysteresis)

    def reset(self):
        """Forget the history: the next tick behaves as the first."""
        self._tier = None
        self._ticks_in_tier = 0
        self._n_prev = None
        self._store = None

    def _structured_inverse(self, gamma_ext, j_pinv, n_cur, alpha):
        """Gamma_ext^-1 block-wise from ``j_pinv`` (floored J_oplus^+) and the null vector.

        Used near an exact singularity, where LU would overflow: with singular values and
        ``alpha`` floored, every entry stays finite. Rows of ``qdot`` first:
        ``[0, X - p_zeta row, p_zeta]`` with ``X = [-J^+ G_wb, J^+]``, then ``v_b`` from
        ``v_b = R_wb^T v_c + p_bc^x w_b - Jbar_v qdot``.
        """
        inv = self._inv_template.copy()
        h = self._h_template.copy()
        h[:, :3] = gamma_ext[6:12, 3:6]
        x = j_pinv @ h
        x *= -1.0
        if n_cur is not None:
            if abs(alpha) < INVERSE_FLOOR:
                alpha = INVERSE_FLOOR if alpha >= 0.0 else -INVERSE_FLOOR
            z_a = gamma_ext[12]
            p_zeta = n_cur / alpha
            row = z_a[6:] @ x
            row[:3] += z_a[3:6]
            x -= p_zeta[:, None] * row
            inv[6:, 12] = p_zeta
        inv[6:, 3:12] = x
        r_bw = gamma_ext[:3, :3].T
        jbar_full = r_bw @ gamma_ext[:3]
        inv[:3] = jbar_full[:, 6:] @ inv[6:]
        inv[:3] *= -1.0
        inv[:3, :3] = r_bw
        inv[:3, 3:6] -= jbar_full[:, 3:6]
        return inv

    @staticmethod
    def _pseudo_inverse(v_r, s, u_t):
        """``J_oplus^+ = V_r diag(1/s) U^T``, each s raised to ``INVERSE_FLOOR max(s_0, 1)``."""
        s_floor = INVERSE_FLOOR * max(float(s[0]), 1.0)
        gain = 1.0 / s if s[-1] >= s_floor else 1.0 / np.maximum(s, s_floor)
        return (v_r * gain).dot(u_t)

    def step(self, q, v):
        """One tick at configuration ``q`` (7+n) and velocity ``v`` (6+n); returns a Tick.

        Raises :class:`~ffm_dynamics.core.errors.InvalidStateError` for unusable input.
        """
        q, v = validate_state(q, v, self._nq, self._nv)
        model, data, fid, th = self._model, self._data, self._fid, self._th
        mass_matrix = pin.crba(model, data, q)
        coriolis = pin.computeCoriolisMatrix(model, data, q, v)
        d_ag = pin.computeCentroidalMapTimeVariation(model, data, q, v)
        j_e = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
        dj_e = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)

        # [Gamma_ext, Gamma_ext_dot] stacked (rows 0:3 CoM, 3:6 base rate, 6:12 nu_e_oplus,
        # 12 the ruler), so that one product serves a matrix and its derivative.
        nv = self._nv
        ext = self._ext_template.copy()
        gamma_ext, gamma_ext_dot = ext[0], ext[1]
        gamma, gamma_dot = gamma_ext[:12], gamma_ext_dot[:12]
        jcom = np.multiply(self._ag_linear, self._inv_mass, out=gamma[:3])
        np.multiply(d_ag[:3], self._inv_mass, out=gamma_dot[:3])
        gamma[6:12] = j_e
        gamma_dot[6:12] = dj_e
        # R_bw [Jcom, dJcom] = [[E, -p_bc^x, Jbar_v], R_bw dJcom].
        jb = np.matmul(jcom[:, :3].T, ext[:, :3])
        r_ec_jcom = np.matmul(j_e[:3, :3], jb)  # R_ec [Jcom, dJcom], R_ec = R_eb R_bw
        ext[:, 6:9] -= r_ec_jcom
        nu = gamma.dot(v)  # [v_c; w_b; nu_e_oplus], nu[9:12] = w_e (EE angular velocity, e)
        gamma_dot[6:9] += self._skew_map.dot(nu[9:12]).dot(r_ec_jcom[0])
        jbar_full = jb[0]
        jbar_v = jbar_full[:, 6:]
        ee_placement = pin.updateFramePlacement(model, data, fid)  # joints placed by crba

        j_oplus = gamma[6:12, 6:]
        u, s, vt = svd_full(j_oplus)
        sg = singular_values(gamma)
        sigma_g, sigma_max = float(sg[-1]), float(sg[0])
        kappa = sigma_max / max(sigma_g, sigma_max * _EPS, _TINY)

        tier = select_tier(sigma_g, self._tier, th)
        store = self._store
        freeze_unavailable = tier is _FROZEN and store is None
        if freeze_unavailable:
            tier = _DAMPED
        frozen = tier is _FROZEN

        v_r, u_t = vt[:6].T, u.T
        j_pinv = None
        if frozen:
            j_inv, lambda_j = store[0], store[1]
        else:
            j_pinv = self._pseudo_inverse(v_r, s, u_t)
            if tier is _EXACT:
                j_inv, lambda_j = j_pinv, 0.0
            else:
                lambda_j = th.lambda_j
                j_inv = (v_r * (s / (s * s + lambda_j * lambda_j))).dot(u_t)

        alpha = 1.0
        if self._redundant:
            n_hat = vt[6]
            ref = self._n_prev
            if ref is None:
                if n_hat[np.argmax(np.abs(n_hat))] < 0.0:
                    n_hat = -n_hat
            elif n_hat.dot(ref) < 0.0:
                n_hat = -n_hat
            if frozen:
                z_a = store[4]
                alpha = float(z_a[6:].dot(n_hat))
                n_cur, n_hat, k_hat = n_hat, store[2], store[3]
            else:
                n_cur = n_hat
                # k_hat, and k_dot = [-R_bw (dJcom k_hat + Jcom[:, 6:] n_dot); 0; n_dot] from
                # differentiating Jcom k_hat = 0, with n_dot = -J^+ Jdot_oplus n_hat; the second
                # row of k_both holds -k_dot.
                k_both = np.zeros((2, nv))
                k_hat, minus_k_dot = k_both[0], k_both[1]
                np.negative(jbar_v.dot(n_hat), out=k_hat[:3])
                k_hat[6:] = n_hat
                minus_n_dot = np.dot(j_pinv, gamma_dot[6:12, 6:].dot(n_hat), out=minus_k_dot[6:])
                minus_k_dot[:3] = jb[1].dot(k_hat) - jbar_v.dot(minus_n_dot)
                m_k = k_both.dot(mass_matrix)  # [M k_hat, -M k_dot] (M symmetric)
                mk = m_k[0]
                mu_fresh, k_m_kdot = k_both.dot(mk).tolist()  # k_hat^T M k_hat, -k_dot^T M k_hat
                z_a = mk / mu_fresh
                z_a[:3] = 0.0
                # z_a_dot from Mdot = C + C^T: (M k_dot + Mdot k_hat - z_a mu_dot) / mu_k,
                # mu_dot = 2 k_hat^T M k_dot + k_hat^T Mdot k_hat
                #        = 2 (k_dot^T M k_hat + k_hat^T C k_hat).
                z_num = coriolis.dot(k_hat)
                mu_dot = 2.0 * (float(k_hat.dot(z_num)) - k_m_kdot)
                z_num += k_hat.dot(coriolis)
                z_num -= m_k[1]
                z_num -= z_a * mu_dot
                np.divide(z_num[3:], mu_fresh, out=gamma_ext_dot[12, 3:])
            gamma_ext[12] = z_a
        inv = None
        if sigma_g > LU_FLOOR * sigma_max and abs(alpha) > LU_FLOOR:
            inv = inverse(gamma_ext)
        if inv is None:
            if j_pinv is None:
                j_pinv = self._pseudo_inverse(v_r, s, u_t)
            inv = self._structured_inverse(gamma_ext, j_pinv, n_cur if self._redundant else None,
                                           alpha)

        inv_t = inv.T
        m_inv = mass_matrix.dot(inv)
        m_hat = inv_t.dot(m_inv)
        c_hat = inv_t.dot((coriolis - m_inv.dot(gamma_ext_dot)).dot(inv))
        abs_m_hat = np.abs(m_hat)
        residual = float(abs_m_hat.take(self._offdiag).max() / abs_m_hat.max())

        if self._redundant:
            mu_k = float(m_hat[12, 12])
            zeta = float(z_a.dot(v))
            self._n_prev = n_hat
        else:
            n_hat = k_hat = z_a = _EMPTY
            mu_k = zeta = 0.0
        if not frozen and not freeze_unavailable:
            j_inv.setflags(write=False)
            n_hat.setflags(write=False)
            k_hat.setflags(write=False)
            z_a.setflags(write=False)
            self._store = (j_inv, lambda_j, n_hat, k_hat, z_a)
        if tier == self._tier:
            self._ticks_in_tier += 1
        else:
            self._tier, self._ticks_in_tier = tier, 1

        return tick_from_fields({
            'sigma_g': sigma_g, 'sigma_max': sigma_max, 'kappa': kappa,
            'sigma_min_j': float(s[-1]), 'tier': tier, 'ticks_in_tier': self._ticks_in_tier,
            'sigma_c2': th.sigma_c2, 'sigma_c3': th.sigma_c3, 'lambda_j': lambda_j,
            'frozen': frozen, 'freeze_unavailable': freeze_unavailable, 'mass': self._mass,
            'p_bc': jb.take(self._p_bc_index), 'jbar_v': jbar_v, 'v_c': nu[:3],
            'ee_position_com': ee_placement.translation - data.com[0],
            'ee_rotation': ee_placement.rotation.copy(), 'nu_e_oplus': nu[6:12], 'zeta': zeta, 'j_oplus': j_oplus, 'j_oplus_inv': j_inv,
            'gamma': gamma, 'gamma_dot': gamma_dot, 'gamma_ext': gamma_ext,
            'gamma_ext_dot': gamma_ext_dot, 'gamma_ext_inv': inv, 'm': mass_matrix,
            'c': coriolis, 'm_hat': m_hat, 'c_hat': c_hat, 'm_breve': m_hat[3:12, 3:12],
            'c_breve': c_hat[3:12, 3:12], 'c_c': c_hat[3:12, :3],
            'decoupling_residual': residual, 'n_hat': n_hat, 'k_hat': k_hat, 'z_a': z_a,
            'mu_k': mu_k, 'ruler_alignment': alpha})
