# SPDX-License-Identifier: Apache-2.0
"""The tick in NumPy: the readable reference that the compiled tick is tested against.

:class:`ReferenceCore` has :class:`~ffm_dynamics.core.dynamics.DynamicsCore`'s API and
computes the same :class:`~ffm_dynamics.core.tick.Tick`; the node, ``ffm-analyze`` and the
simulator use the compiled one (``ffm_dynamics_core_cpp``, whose C++ follows these stages).
Implements the circumcentroidal formulation (Giordano, Ott, Albu-Schaeffer, RA-L 2019) as
written in ``docs/theory.md``; symbols follow it. :meth:`ReferenceCore.step` runs five named
stages, each returning a small frozen dataclass:

- :func:`coordinated_maps` -> :class:`Maps`: M, C, Gamma and Gamma_dot
  (§Dynamics, §Coordinated map Gamma);
- :func:`conditioning` -> :class:`Spectrum`: the SVD of J_oplus, sigma_G, kappa and the
  tier (§Conditioning);
- :func:`j_oplus_inverse` -> :class:`JInverse`: the tier's inverse of J_oplus (§Three-tier
  damped inverse of J_oplus);
- :func:`self_motion_ruler` -> :class:`Ruler`: n_hat, k_hat, z_a and z_a_dot (§Self-motion
  basis);
- :func:`reduced_dynamics` -> :class:`Reduced`: Gamma_ext^-1, M_hat and C_hat (§Reduced
  equations of motion).

The state kept between ticks for the frozen tier is a :class:`Freeze`.

Implementation notes (all exact, see §Structure worth exploiting):

- Gamma is built from Pinocchio's CoM Jacobian ``Jcom = Ag[:3] / m`` (world frame) and the
  EE Jacobian ``J_e`` (LOCAL): ``R_wb = Jcom[:, :3]``, ``R_eb = J_e[:3, :3]``,
  ``Gamma[6:12] = J_e - [R_ec; 0] Jcom``.
- ``Gamma_ext^-1`` is the LU inverse of ``Gamma_ext`` (``[Gamma^{+M}, k_hat]`` to round-off
  when the ruler is fresh; the exact inverse with a frozen one). ``z_a[0:3] = 0`` is imposed
  (it holds exactly: k_hat carries no linear momentum). The compiled tick takes the same
  inverse by block elimination around the n x n LU inverse of ``[J_oplus; z_q^T]``.
- Near an exact singularity (``sigma_G < LU_FLOOR sigma_max`` or ``|alpha| < LU_FLOOR``,
  ``alpha = z_a^T k(q)``) it is assembled block-wise instead, from the n x n inverse of
  ``A = [J_oplus; z_q^T]``, ``A^-1 = [J^+ - n w^T / alpha, n / alpha]`` with ``J^+`` the
  pseudo-inverse of J_oplus, ``n`` its current null vector and ``w^T = z_q^T J^+``; there
  singular values below ``INVERSE_FLOOR * max(s_max, 1)`` and ``|alpha|`` below
  ``INVERSE_FLOOR`` are raised to those floors, so that every output stays finite where
  M_hat is undefined.
"""

from dataclasses import dataclass, fields

import numpy as np
import pinocchio as pin

from .errors import ParameterError
from .linalg import inverse, singular_values, svd_full
from .state import validate_state
from .tick import Tick, tick_from_fields
from .tiers import Thresholds, Tier, select_tier

__all__ = ['INVERSE_FLOOR', 'LU_FLOOR', 'ReferenceCore']

INVERSE_FLOOR = 1e-9
LU_FLOOR = 1e-7
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False
_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
_EXACT, _DAMPED, _FROZEN = Tier.EXACT, Tier.DAMPED, Tier.FROZEN
_new = object.__new__
_setattr = object.__setattr__


def _positional(cls):
    """``cls.make(*values)``, equal to ``cls(*values)`` for the frozen dataclass ``cls``.

    The generated ``__init__`` of a frozen dataclass pays an ``object.__setattr__`` per field;
    a tick builds six of these, so they take their ``__dict__`` in one call instead.
    """
    names = tuple(field.name for field in fields(cls))

    def make(*values):
        obj = _new(cls)
        _setattr(obj, '__dict__', dict(zip(names, values)))
        return obj
    cls.make = staticmethod(make)
    return cls


@_positional
@dataclass(frozen=True)
class Maps:
    """Stage 1: the Pinocchio quantities and the coordinated map, at (q, v).

    ``ext`` stacks ``[Gamma_ext, Gamma_ext_dot]`` (2 x N_ext x N; rows 0:3 CoM, 3:6 base rate,
    6:12 nu_e_oplus, 12 the ruler, which :func:`self_motion_ruler` fills), so that one
    product serves a matrix and its derivative. ``jb = R_bw [Jcom, dJcom]`` (2 x 3 x N), whose
    first slice is ``[E, -p_bc^x, Jbar_v]``. ``nu = Gamma v = [v_c; w_b; nu_e_oplus]``.
    ``p_bc`` is the CoM from the base origin (base frame), ``ee_position_com`` p_e - p_c
    (world axes) [m], ``ee_rotation`` R_we.
    """

    mass_matrix: np.ndarray
    coriolis: np.ndarray
    ext: np.ndarray
    jb: np.ndarray
    nu: np.ndarray
    p_bc: np.ndarray
    ee_position_com: np.ndarray
    ee_rotation: np.ndarray


@_positional
@dataclass(frozen=True)
class Spectrum:
    """Stage 2: the SVD of J_oplus, Gamma's extreme singular values and the tier.

    ``J_oplus = U diag(s) V^T`` (``vt`` square); sigma_G and sigma_max of Gamma, ``kappa``.
    """

    u: np.ndarray
    s: np.ndarray
    vt: np.ndarray
    sigma_g: float
    sigma_max: float
    kappa: float
    tier: Tier
    freeze_unavailable: bool


@_positional
@dataclass(frozen=True)
class JInverse:
    """Stage 3: the tier's inverse of J_oplus and its damping.

    ``j_pinv`` is the floored pseudo-inverse (``None`` when frozen: computed later only if the
    block-wise inverse needs it).
    """

    j_inv: np.ndarray
    lambda_j: float
    j_pinv: np.ndarray | None


@_positional
@dataclass(frozen=True)
class Ruler:
    """Stage 4 (n = 7): the self-motion basis in force and the current null vector.

    ``n_hat``, ``k_hat``, ``z_a`` are the frozen ones when frozen; ``n_cur`` is the current
    (sign-continued) last right singular vector of J_oplus; ``alpha = z_a^T k(q)``.
    """

    n_hat: np.ndarray
    k_hat: np.ndarray
    z_a: np.ndarray
    n_cur: np.ndarray
    alpha: float


@_positional
@dataclass(frozen=True)
class Reduced:
    """Stage 5: ``Gamma_ext^-1`` and the reduced M_hat, C_hat.

    ``decoupling_residual``: M_hat's largest off-diagonal-block entry over its largest entry.
    """

    gamma_ext_inv: np.ndarray
    m_hat: np.ndarray
    c_hat: np.ndarray
    decoupling_residual: float


@_positional
@dataclass(frozen=True)
class Freeze:
    """What the frozen tier reuses: the last higher tier's inverse, damping and basis.

    Read-only arrays; the basis is ``(0,)`` for n = 6.
    """

    j_inv: np.ndarray
    lambda_j: float
    n_hat: np.ndarray
    k_hat: np.ndarray
    z_a: np.ndarray


class _Layout:
    """Constant templates and index sets of one model, built once per core."""

    def __init__(self, model, data, n):
        nv = model.nv
        ne = nv if n == 7 else 12
        self.mass = float(sum(inertia.mass for inertia in model.inertias))
        self.inv_mass = 1.0 / self.mass
        self.ext = np.zeros((2, ne, nv))  # [Gamma_ext, Gamma_ext_dot]
        self.ext[0, 3:6, 3:6] = np.eye(3)
        self.inv = np.zeros((nv, ne))
        self.inv[3:6, 3:6] = np.eye(3)
        mask = np.ones((ne, ne), dtype=bool)  # the off-diagonal blocks of M_hat
        mask[:3, :3] = False
        mask[3:12, 3:12] = False
        mask[12:, 12:] = False
        self.offdiag = np.flatnonzero(mask)
        self.ag_linear = data.Ag[:3]  # a view: computeCentroidalMapTimeVariation fills it
        # -p_bc^x = [[0, z, -y], [-z, 0, x], [y, -x, 0]] sits in columns 3:6 of R_bw Jcom, the
        # first of the 2 x 3 x nv R_bw [Jcom, dJcom].
        self.p_bc_index = np.ravel_multi_index(((0, 0, 0), (1, 2, 0), (5, 3, 4)), (2, 3, nv))
        self.skew_map = np.zeros((3, 3, 3))  # self.skew_map.dot(w) = w^x
        for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
            self.skew_map[i, j, k], self.skew_map[j, i, k] = -1.0, 1.0
        self.h = np.zeros((6, 9))
        self.h[:, 3:] = -np.eye(6)


def coordinated_maps(model, data, fid, layout, q, v):
    """M, C, [Gamma_ext, Gamma_ext_dot] (ruler row still zero) and nu at (q, v).

    theory.md §Dynamics (M from crba, C with Mdot = C + C^T) and §Coordinated map Gamma: the
    five Pinocchio calls of a tick, then ``Gamma`` and ``Gamma_dot`` from Jcom, J_e and their
    time variations, with the transport term ``-(w_e^x R_ec) Jcom`` of ``d/dt R_ec``.
    """
    mass_matrix = pin.crba(model, data, q)
    coriolis = pin.computeCoriolisMatrix(model, data, q, v)
    d_ag = pin.computeCentroidalMapTimeVariation(model, data, q, v)
    j_e = pin.getFrameJacobian(model, data, fid, pin.LOCAL)
    dj_e = pin.getFrameJacobianTimeVariation(model, data, fid, pin.LOCAL)
    ee = data.oMf[fid].homogeneous

    ext = layout.ext.copy()
    gamma, gamma_dot = ext[0, :12], ext[1, :12]
    jcom = np.multiply(layout.ag_linear, layout.inv_mass, out=gamma[:3])
    np.multiply(d_ag[:3], layout.inv_mass, out=gamma_dot[:3])
    gamma[6:12] = j_e
    gamma_dot[6:12] = dj_e
    # R_bw [Jcom, dJcom] = [[E, -p_bc^x, Jbar_v], R_bw dJcom].
    jb = np.matmul(jcom[:, :3].T, ext[:, :3])
    r_ec_jcom = np.matmul(j_e[:3, :3], jb)  # R_ec [Jcom, dJcom], R_ec = R_eb R_bw
    ext[:, 6:9] -= r_ec_jcom
    nu = gamma.dot(v)  # [v_c; w_b; nu_e_oplus], nu[9:12] = w_e (EE angular velocity, e)
    gamma_dot[6:9] += layout.skew_map.dot(nu[9:12]).dot(r_ec_jcom[0])
    p_bc = jb.take(layout.p_bc_index)
    # p_c = p_b + R_wb p_bc: the CoM from quantities at hand rather than another Pinocchio read.
    ee_position_com = ee[:3, 3] - q[:3] - jcom[:, :3].dot(p_bc)
    return Maps.make(mass_matrix, coriolis, ext, jb, nu, p_bc, ee_position_com, ee[:3, :3])


def conditioning(gamma, previous_tier, thresholds, freeze_available):
    """The SVD of J_oplus, sigma_G, sigma_max, kappa and the tier.

    theory.md §Conditioning and §Three-tier damped inverse of J_oplus (the tier choice, and
    its edge case: below sigma_c3 with nothing to freeze, the damped tier).
    """
    u, s, vt = svd_full(gamma[6:12, 6:])
    sg = singular_values(gamma)
    sigma_g, sigma_max = float(sg[-1]), float(sg[0])
    kappa = sigma_max / max(sigma_g, sigma_max * _EPS, _TINY)
    tier = select_tier(sigma_g, previous_tier, thresholds)
    freeze_unavailable = tier is _FROZEN and not freeze_available
    if freeze_unavailable:
        tier = _DAMPED
    return Spectrum.make(u, s, vt, sigma_g, sigma_max, kappa, tier, freeze_unavailable)


def pseudo_inverse(v_r, s, u_t):
    """``J_oplus^+ = V_r diag(1/s) U^T``, each s raised to ``INVERSE_FLOOR max(s_0, 1)``."""
    s_floor = INVERSE_FLOOR * max(float(s[0]), 1.0)
    gain = 1.0 / s if s[-1] >= s_floor else 1.0 / np.maximum(s, s_floor)
    return (v_r * gain).dot(u_t)


def j_oplus_inverse(spectrum, lambda_j, freeze):
    """The tier's inverse of J_oplus, theory.md §Three-tier damped inverse of J_oplus.

    Exact ``V diag(1/s) U^T``, damped ``V diag(s / (s^2 + lambda_j^2)) U^T``, or the frozen
    one of ``freeze``.
    """
    if spectrum.tier is _FROZEN:
        return JInverse.make(freeze.j_inv, freeze.lambda_j, None)
    s = spectrum.s
    v_r, u_t = spectrum.vt[:6].T, spectrum.u.T
    j_pinv = pseudo_inverse(v_r, s, u_t)
    if spectrum.tier is _EXACT:
        return JInverse.make(j_pinv, 0.0, j_pinv)
    return JInverse.make((v_r * (s / (s * s + lambda_j * lambda_j))).dot(u_t), lambda_j, j_pinv)


def self_motion_ruler(maps, spectrum, j_pinv, n_prev, freeze):
    """n_hat, k_hat, z_a, and the ruler rows of Gamma_ext and Gamma_ext_dot (n = 7).

    theory.md §Self-motion basis: ``n_hat`` the last right singular vector of J_oplus, its
    sign continued from ``n_prev`` (on the first tick, its largest entry positive);
    ``k_hat = [-Jbar_v n_hat; 0; n_hat]``, ``z_a = M k_hat / (k_hat^T M k_hat)``; and
    §Reduced equations of motion: ``z_a_dot`` into ``Gamma_ext_dot[12]`` (zero when frozen,
    where the basis of ``freeze`` is reused). Writes row 12 of ``maps.ext``.
    """
    gamma_ext, gamma_ext_dot = maps.ext
    n_hat = spectrum.vt[6]
    if n_prev is None:
        if n_hat[np.argmax(np.abs(n_hat))] < 0.0:
            n_hat = -n_hat
    elif n_hat.dot(n_prev) < 0.0:
        n_hat = -n_hat
    if spectrum.tier is _FROZEN:
        z_a = freeze.z_a
        gamma_ext[12] = z_a
        return Ruler.make(freeze.n_hat, freeze.k_hat, z_a, n_hat, float(z_a[6:].dot(n_hat)))
    jbar_v = maps.jb[0, :, 6:]
    mass_matrix, coriolis = maps.mass_matrix, maps.coriolis
    # k_hat, and k_dot = [-R_bw (dJcom k_hat + Jcom[:, 6:] n_dot); 0; n_dot] from
    # differentiating Jcom k_hat = 0, with n_dot = -J^+ Jdot_oplus n_hat; the second
    # row of k_both holds -k_dot.
    k_both = np.zeros((2, mass_matrix.shape[0]))
    k_hat, minus_k_dot = k_both[0], k_both[1]
    np.negative(jbar_v.dot(n_hat), out=k_hat[:3])
    k_hat[6:] = n_hat
    minus_n_dot = np.dot(j_pinv, gamma_ext_dot[6:12, 6:].dot(n_hat), out=minus_k_dot[6:])
    minus_k_dot[:3] = maps.jb[1].dot(k_hat) - jbar_v.dot(minus_n_dot)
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
    return Ruler.make(n_hat, k_hat, z_a, n_hat, 1.0)


def structured_inverse(layout, gamma_ext, j_pinv, n_cur, alpha):
    """Gamma_ext^-1 block-wise from ``j_pinv`` (floored J_oplus^+) and the null vector.

    Used near an exact singularity, where LU would overflow: with singular values and
    ``alpha`` floored, every entry stays finite. Rows of ``qdot`` first:
    ``[0, X - p_zeta row, p_zeta]`` with ``X = [-J^+ G_wb, J^+]``, then ``v_b`` from
    ``v_b = R_wb^T v_c + p_bc^x w_b - Jbar_v qdot``.
    """
    inv = layout.inv.copy()
    h = layout.h.copy()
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


def reduced_dynamics(layout, maps, spectrum, j_pinv, n_cur, alpha):
    """Gamma_ext^-1, M_hat and C_hat, theory.md §Reduced equations of motion.

    ``M_hat = Gamma_ext^-T M Gamma_ext^-1`` and
    ``C_hat = Gamma_ext^-T (C - M Gamma_ext^-1 Gamma_ext_dot) Gamma_ext^-1``; the inverse by
    LU, or block-wise (:func:`structured_inverse`) near an exact singularity. ``j_pinv`` is
    ``None`` when frozen (then computed here if needed); ``n_cur`` ``None`` for n = 6.
    """
    gamma_ext, gamma_ext_dot = maps.ext
    inv = None
    if spectrum.sigma_g > LU_FLOOR * spectrum.sigma_max and abs(alpha) > LU_FLOOR:
        inv = inverse(gamma_ext)
    if inv is None:
        if j_pinv is None:
            j_pinv = pseudo_inverse(spectrum.vt[:6].T, spectrum.s, spectrum.u.T)
        inv = structured_inverse(layout, gamma_ext, j_pinv, n_cur, alpha)
    inv_t = inv.T
    m_inv = maps.mass_matrix.dot(inv)
    m_hat = inv_t.dot(m_inv)
    c_hat = inv_t.dot((maps.coriolis - m_inv.dot(gamma_ext_dot)).dot(inv))
    abs_m_hat = np.abs(m_hat)
    residual = float(abs_m_hat.take(layout.offdiag).max() / abs_m_hat.max())
    return Reduced.make(inv, m_hat, c_hat, residual)


class ReferenceCore:
    """Stateful per-tick computation for one robot, in NumPy: the arguments, the errors and
    the :class:`~ffm_dynamics.core.tick.Tick` of
    :class:`~ffm_dynamics.core.dynamics.DynamicsCore`, which tests compare it with.

    State kept across :meth:`step` calls: the previous tier, the last ``n_hat`` (sign
    continuity), and the :class:`Freeze` of a higher tier (what the frozen tier reuses).
    :meth:`reset` forgets it.
    """

    def __init__(self, robot, *, sigma_c2: float, sigma_c3: float, lambda_j: float,
                 hysteresis: float = 0.0):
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
        self._layout = _Layout(model, self._data, n)
        self._mass = self._layout.mass
        self.reset()

    @property
    def thresholds(self) -> Thresholds:
        """The :class:`~ffm_dynamics.core.tiers.Thresholds` in force."""
        return self._th

    def set_thresholds(self, *, sigma_c2: float | None = None, sigma_c3: float | None = None,
                       lambda_j: float | None = None, hysteresis: float | None = None) -> None:
        """Change some parameters (``None`` keeps one) from the next tick; all or nothing."""
        self._th = self._th.replaced(sigma_c2=sigma_c2, sigma_c3=sigma_c3, lambda_j=lambda_j,
                                     hysteresis=hysteresis)

    def reset(self) -> None:
        """Forget the history: the next tick behaves as the first."""
        self._tier = None
        self._ticks_in_tier = 0
        self._n_prev = None
        self._freeze = None

    def step(self, q, v) -> Tick:
        """One tick at configuration ``q`` (7+n) and velocity ``v`` (6+n); returns a Tick.

        Raises :class:`~ffm_dynamics.core.errors.InvalidStateError` for unusable input.
        """
        q, v = validate_state(q, v, self._nq, self._nv)
        th, layout, freeze = self._th, self._layout, self._freeze
        maps = coordinated_maps(self._model, self._data, self._fid, layout, q, v)
        gamma_ext = maps.ext[0]
        spectrum = conditioning(gamma_ext[:12], self._tier, th, freeze is not None)
        tier = spectrum.tier
        frozen = tier is _FROZEN
        j_inverse = j_oplus_inverse(spectrum, th.lambda_j, freeze)
        if self._redundant:
            ruler = self_motion_ruler(maps, spectrum, j_inverse.j_pinv, self._n_prev, freeze)
            reduced = reduced_dynamics(layout, maps, spectrum, j_inverse.j_pinv, ruler.n_cur,
                                       ruler.alpha)
            n_hat, k_hat, z_a, alpha = ruler.n_hat, ruler.k_hat, ruler.z_a, ruler.alpha
            mu_k = float(reduced.m_hat[12, 12])
            zeta = float(z_a.dot(v))
            self._n_prev = n_hat
        else:
            reduced = reduced_dynamics(layout, maps, spectrum, j_inverse.j_pinv, None, 1.0)
            n_hat = k_hat = z_a = _EMPTY
            mu_k = zeta = 0.0
            alpha = 1.0
        j_inv = j_inverse.j_inv
        if not frozen and not spectrum.freeze_unavailable:
            j_inv.setflags(write=False)
            n_hat.setflags(write=False)
            k_hat.setflags(write=False)
            z_a.setflags(write=False)
            self._freeze = Freeze.make(j_inv, j_inverse.lambda_j, n_hat, k_hat, z_a)
        if tier == self._tier:
            self._ticks_in_tier += 1
        else:
            self._tier, self._ticks_in_tier = tier, 1

        gamma, gamma_dot = gamma_ext[:12], maps.ext[1, :12]
        m_hat, c_hat = reduced.m_hat, reduced.c_hat
        nu, jb = maps.nu, maps.jb
        return tick_from_fields({
            'sigma_g': spectrum.sigma_g, 'sigma_max': spectrum.sigma_max,
            'kappa': spectrum.kappa, 'sigma_min_j': float(spectrum.s[-1]), 'tier': tier,
            'ticks_in_tier': self._ticks_in_tier, 'sigma_c2': th.sigma_c2,
            'sigma_c3': th.sigma_c3, 'lambda_j': j_inverse.lambda_j, 'frozen': frozen,
            'freeze_unavailable': spectrum.freeze_unavailable, 'mass': self._mass,
            'p_bc': maps.p_bc, 'jbar_v': jb[0, :, 6:], 'v_c': nu[:3],
            'nu_e_oplus': nu[6:12], 'zeta': zeta, 'j_oplus': gamma[6:12, 6:],
            'j_oplus_inv': j_inv, 'gamma': gamma, 'gamma_dot': gamma_dot,
            'gamma_ext': gamma_ext, 'gamma_ext_dot': maps.ext[1],
            'gamma_ext_inv': reduced.gamma_ext_inv, 'm': maps.mass_matrix,
            'c': maps.coriolis, 'm_hat': m_hat, 'c_hat': c_hat,
            'm_breve': m_hat[3:12, 3:12], 'c_breve': c_hat[3:12, 3:12],
            'c_c': c_hat[3:12, :3], 'decoupling_residual': reduced.decoupling_residual,
            'n_hat': n_hat, 'k_hat': k_hat, 'z_a': z_a, 'mu_k': mu_k,
            'ruler_alignment': alpha, 'ee_position_com': maps.ee_position_com,
            'ee_rotation': maps.ee_rotation})
