"""The tick: Gamma, M_hat, C_hat, the three-tier inverse of J_oplus and the self-motion basis.

Implements the circumcentroidal formulation (Giordano, Ott, Albu-Schaeffer, RA-L 2019) as
written in the project's seed document ``coupled-dynamics-core.md``; symbols follow it.

Implementation notes (all exact, see "Structure worth exploiting" there):

- Gamma is built from Pinocchio's CoM Jacobian ``Jcom = Ag[:3] / m`` (world frame) and the
  EE Jacobian ``J_e`` (LOCAL): ``R_wb = Jcom[:, :3]``, ``R_eb = J_e[:3, :3]``,
  ``Gamma[6:12] = J_e - [R_ec; 0] Jcom``.
- ``Gamma_ext^-1`` is assembled block-wise from the n x n inverse of ``A = [J_oplus; z_q^T]``,
  ``A^-1 = [J^+ - n w^T / alpha, n / alpha]`` with ``J^+`` the pseudo-inverse of J_oplus,
  ``n`` its current null vector, ``w^T = z_q^T J^+`` and ``alpha = z_a^T k(q)``. This is
  ``[Gamma^{+M}, k_hat]`` when the ruler is fresh and the exact inverse of ``Gamma_ext`` with
  a frozen ruler. ``z_a[0:3] = 0`` is imposed (it holds exactly: k_hat has no linear momentum).
- Singular values of J_oplus below ``INVERSE_FLOOR * s_max`` and ``|alpha|`` below
  ``INVERSE_FLOOR`` are raised to those floors in ``Gamma_ext^-1`` so that every output stays
  finite at an exact singularity (where M_hat is undefined); above them the inverse is exact.
"""

import numpy as np
import pinocchio as pin

from .errors import ParameterError
from .linalg import singular_values, svd_full
from .state import validate_state
from .tick import Tick
from .tiers import SUGGESTED_THRESHOLDS, Thresholds, Tier, select_tier

__all__ = ['DynamicsCore', 'INVERSE_FLOOR', 'SUGGESTED_THRESHOLDS', 'Tick']

INVERSE_FLOOR = 1e-9
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False
_EPS = np.finfo(float).eps


def _skew(w):
    """The 3 x 3 matrix of ``w x``."""
    x, y, z = w.tolist()
    return np.array(((0.0, -z, y), (z, 0.0, -x), (-y, x, 0.0)))


def _readonly(a):
    a = a.copy()
    a.flags.writeable = False
    return a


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
        self._gamma_template = np.zeros((ne, nv))
        self._gamma_template[3:6, 3:6] = np.eye(3)
        self._inv_template = np.zeros((nv, ne))
        self._inv_template[3:6, 3:6] = np.eye(3)
        mask = np.ones((ne, ne), dtype=bool)
        mask[:3, :3] = False
        mask[3:12, 3:12] = False
        mask[12:, 12:] = False
        self._offdiag = mask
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
        jcom = data.Ag[:3] * self._inv_mass
        djcom = d_ag[:3] * self._inv_mass

        r_wb = jcom[:, :3]
        r_bw = r_wb.T
        r_ec = j_e[:3, :3] @ r_bw
        gamma_ext = self._gamma_template.copy()
        gamma = gamma_ext[:12]
        gamma[:3] = jcom
        gamma[6:12] = j_e
        g_jcom = r_ec @ jcom
        gamma[6:9] -= g_jcom
        gamma_ext_dot = np.zeros_like(gamma_ext)
        gamma_dot = gamma_ext_dot[:12]
        gamma_dot[:3] = djcom
        gamma_dot[6:12] = dj_e
        w_e = j_e[3:] @ v
        gamma_dot[6:9] -= r_ec @ djcom - _skew(w_e) @ g_jcom

        j_oplus = gamma[6:12, 6:]
        u, s, vt = svd_full(j_oplus)
        sg = singular_values(gamma)
        sigma_g, sigma_max = float(sg[-1]), float(sg[0])
        kappa = sigma_max / max(sigma_g, sigma_max * _EPS, np.finfo(float).tiny)
        jbar_full = r_bw @ jcom
        jbar_v = jbar_full[:, 6:]

        tier = select_tier(sigma_g, self._tier, th)
        store = self._store
        freeze_unavailable = tier == Tier.FROZEN and store is None
        if freeze_unavailable:
            tier = Tier.DAMPED
        frozen = tier == Tier.FROZEN

        vt_r = vt[:6].T
        s_inv = 1.0 / np.maximum(s, INVERSE_FLOOR * max(s[0], 1.0))
        j_pinv = (vt_r * s_inv) @ u.T
        if frozen:
            j_inv, lambda_j = store[0], store[1]
        elif tier == Tier.EXACT:
            j_inv, lambda_j = j_pinv, 0.0
        else:
            lambda_j = th.lambda_j
            j_inv = (vt_r * (s / (s * s + lambda_j * lambda_j))) @ u.T

        inv = self._inv_template.copy()
        g_wb = gamma[6:12, 3:6]
        if self._redundant:
            n_cur = vt[6]
            ref = self._n_prev
            if ref is None:
                if n_cur[np.argmax(np.abs(n_cur))] < 0.0:
                    n_cur = -n_cur
            elif n_cur @ ref < 0.0:
                n_cur = -n_cur
            k_cur = np.empty(self._nv)
            k_cur[:3] = -(jbar_v @ n_cur)
            k_cur[3:6] = 0.0
            k_cur[6:] = n_cur
            if frozen:
                n_hat, k_hat, z_a = store[2], store[3], store[4]
            else:
                n_hat, k_hat = n_cur, k_cur
                mk = mass_matrix @ k_hat
                mu_fresh = float(k_hat @ mk)
                z_a = mk / mu_fresh
                z_a[:3] = 0.0
            gamma_ext[12] = z_a
            z_q = z_a[6:]
            alpha = float(z_a @ k_cur)
            if abs(alpha) < INVERSE_FLOOR:
                alpha = INVERSE_FLOOR if alpha >= 0.0 else -INVERSE_FLOOR
            p_zeta = n_cur / alpha
            p_nu = j_pinv - np.outer(p_zeta, z_q @ j_pinv)
            inv[6:, 3:6] = -(p_nu @ g_wb) - np.outer(p_zeta, z_a[3:6])
            inv[6:, 6:12] = p_nu
            inv[6:, 12] = p_zeta
        else:
            inv[6:, 3:6] = -(j_pinv @ g_wb)
            inv[6:, 6:12] = j_pinv
        inv[:3] = -(jbar_v @ inv[6:])
        inv[:3, :3] = r_bw
        inv[:3, 3:6] -= jbar_full[:, 3:6]

        if self._redundant and not frozen:
            n_dot = -(j_pinv @ (gamma_dot[6:12, 6:] @ n_hat))
            t = djcom[:, 6:] @ n_hat + jcom[:, 6:] @ n_dot
            k_dot = np.empty(self._nv)
            k_dot[:3] = _skew(v[3:6]) @ k_hat[:3]
            k_dot[:3] -= r_bw @ t
            k_dot[3:6] = 0.0
            k_dot[6:] = n_dot
            a = coriolis @ k_hat + k_hat @ coriolis
            b = mass_matrix @ k_dot
            mu_dot = 2.0 * float(k_hat @ b) + float(k_hat @ a)
            z_dot = (a + b - z_a * mu_dot) / mu_fresh
            z_dot[:3] = 0.0
            gamma_ext_dot[12] = z_dot

        m_inv = mass_matrix @ inv
        m_hat = inv.T @ m_inv
        c_hat = inv.T @ (coriolis @ inv - m_inv @ (gamma_ext_dot @ inv))
        abs_m_hat = np.abs(m_hat)
        residual = float(abs_m_hat[self._offdiag].max() / abs_m_hat.max())
        nu = gamma_ext @ v

        if self._redundant:
            mu_k = float(m_hat[12, 12])
            zeta = float(nu[12])
            if not frozen:
                n_hat, k_hat, z_a = n_hat.copy(), k_hat.copy(), z_a.copy()
            self._n_prev = n_hat
        else:
            n_hat = k_hat = z_a = _EMPTY
            mu_k, zeta, alpha = 0.0, 0.0, 1.0
        if not frozen and not freeze_unavailable:
            self._store = (_readonly(j_inv), lambda_j, _readonly(n_hat), _readonly(k_hat),
                           _readonly(z_a))
        if tier == self._tier:
            self._ticks_in_tier += 1
        else:
            self._tier, self._ticks_in_tier = tier, 1

        return Tick(
            sigma_g=sigma_g, sigma_max=sigma_max, kappa=float(kappa),
            sigma_min_j=float(s[-1]), tier=tier, ticks_in_tier=self._ticks_in_tier,
            sigma_c2=th.sigma_c2, sigma_c3=th.sigma_c3, lambda_j=lambda_j, frozen=frozen,
            freeze_unavailable=freeze_unavailable, mass=self._mass,
            p_bc=-jbar_full[(2, 0, 1), (4, 5, 3)], jbar_v=jbar_v, v_c=nu[:3],
            nu_e_oplus=nu[6:12], zeta=zeta, j_oplus=j_oplus, j_oplus_inv=j_inv,
            gamma=gamma, gamma_dot=gamma_dot, gamma_ext=gamma_ext,
            gamma_ext_dot=gamma_ext_dot, gamma_ext_inv=inv, m=mass_matrix, c=coriolis,
            m_hat=m_hat, c_hat=c_hat, m_breve=m_hat[3:12, 3:12], c_breve=c_hat[3:12, 3:12],
            c_c=c_hat[3:12, :3], decoupling_residual=residual, n_hat=n_hat, k_hat=k_hat,
            z_a=z_a, mu_k=mu_k, ruler_alignment=alpha)
