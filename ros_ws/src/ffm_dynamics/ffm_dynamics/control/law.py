# SPDX-License-Identifier: Apache-2.0
"""The coordinated control law in the reduced coordinates (NumPy only, no ROS, no model).

Coordinates (see ``docs/theory.md``), for ``m`` end effectors and ``r`` self-motion speeds:
``nu = Gamma_ext v = [v_c (3); w_b (3); nu_e1_oplus (6); ...; nu_em_oplus (6); zeta (r)]``,
``v_c`` the CoM velocity (world axes), ``w_b`` the base angular velocity (base frame),
``nu_ei_oplus`` EE i's twist about the CoM in its own axes (linear:
``R_eiw d/dt(p_ei - p_c)``; angular: its angular velocity), ``zeta`` the self-motion speeds.
The reduced dynamics ``M_hat nu_dot + C_hat nu = w_hat`` with
``M_hat = blockdiag(m E, M_breve, mu_K)``, ``M_breve`` of size ``3 + 6 m``.

The law (Giordano, Ott, Albu-Schaeffer, RA-L 2019, stacked over the EEs),
``w_hat = [0; tau_breve; w_zeta]``:

    tau_breve = M_breve a_r + C_breve nu_r + C_c v_c - K_d (nu_breve - nu_r) - grad V
    w_zeta    = -d_zeta zeta           (all r speeds)

``nu_breve = [w_b; nu_e1_oplus; ...]``, ``nu_r`` and ``a_r`` the reference velocity and its
rate (each EE target's velocity and acceleration relative to the CoM, in that EE's axes; the
attitude targets are at rest), and ``V`` the potential of the pose errors:

- base attitude: ``2 k_b (1 - eta_b)`` with ``(eta_b, eps_b)`` the quaternion of
  ``R_wb,d^T R_wb`` (``eta >= 0``); its gradient on ``w_b`` (base frame) is ``k_b eps_b``;
- EE i position: ``1/2 k_p |p_cei - p_di|^2`` on ``p_cei = p_ei - p_c`` (world axes),
  gradient ``k_p R_eiw (p_cei - p_di)`` on the linear rows of ``nu_ei_oplus``;
- EE i orientation: ``2 k_o (1 - eta_ei)``, gradient ``k_o eps_ei`` on its angular rows.

``f_c = 0``: the CoM row of ``Gamma_ext^T`` is ``[R_cb^T f_c; 0; ...]``, so the generalized
force ``u = Gamma_ext^T w_hat`` has a zero base force, ``u[0:3]``, to round-off (reported);
``u[3:6]`` is the base torque (base frame), ``u[6:]`` the joint torques. Without the
feed-forward (the first three terms) the law is a PD with damping, and passivity of the
published ``M_hat``, ``C_hat`` makes :func:`energy` non-increasing in regulation.
"""

from dataclasses import dataclass

import numpy as np

__all__ = ['Command', 'Gains', 'ReducedState', 'Target', 'attitude_error', 'coordinated_law',
           'energy', 'potential', 'rotation_from_quaternion']


@dataclass(frozen=True)
class Gains:
    """Stiffness and damping of the law, the same for every EE; SI units."""

    k_base: float
    """Base attitude stiffness [N m/rad]."""
    d_base: float
    """Base angular-velocity damping [N m s/rad]."""
    k_position: float
    """EE position stiffness [N/m]."""
    d_position: float
    """EE linear-velocity damping [N s/m]."""
    k_orientation: float
    """EE orientation stiffness [N m/rad]."""
    d_orientation: float
    """EE angular-velocity damping [N m s/rad]."""
    d_zeta: float
    """Self-motion damping, on each of the r speeds [units of mu_K per s]."""


@dataclass(frozen=True)
class Target:
    """Where the law steers: base attitude, and each EE's pose relative to the CoM
    (``m`` rows, in the EE order of the dynamics node)."""

    base_rotation: np.ndarray
    """(3, 3) R_wb,d."""
    ee_positions: np.ndarray
    """(m, 3) p_di: EE i relative to the CoM, world axes [m]."""
    ee_rotations: np.ndarray
    """(m, 3, 3) R_wei,d."""
    ee_velocities: np.ndarray
    """(m, 3) d/dt p_di, world axes [m/s]."""
    ee_accelerations: np.ndarray
    """(m, 3) d^2/dt^2 p_di, world axes [m/s^2]."""


@dataclass(frozen=True)
class ReducedState:
    """What the law reads of one tick of the dynamics node (its ``ReducedDynamics`` and
    ``SelfMotion``); ``N = 6 + n`` generalized velocities, ``B = 3 + 6 m``."""

    gamma_ext: np.ndarray
    """(N, N) [Gamma; Z_a^T]."""
    m_breve: np.ndarray
    """(B, B)."""
    c_breve: np.ndarray
    """(B, B)."""
    c_c: np.ndarray
    """(B, 3)."""
    mu_k: np.ndarray
    """(r, r) self-motion inertia mu_K."""
    v_c: np.ndarray
    """(3,) [m/s], world axes."""
    w_b: np.ndarray
    """(3,) [rad/s], base frame."""
    nu_e_oplus: np.ndarray
    """(6 m,) [m/s, rad/s], each EE's in its own axes."""
    zeta: np.ndarray
    """(r,) self-motion speeds."""
    ee_positions: np.ndarray
    """(m, 3) p_ei - p_c, world axes [m]."""
    ee_rotations: np.ndarray
    """(m, 3, 3) R_wei."""
    base_rotation: np.ndarray
    """(3, 3) R_wb."""

    @property
    def m(self) -> int:
        """Number of end effectors."""
        return self.ee_positions.shape[0]


@dataclass(frozen=True)
class Command:
    """The law's output for one tick."""

    w_hat: np.ndarray
    """(N,) reduced forces [0 (3); tau_breve (3 + 6 m); w_zeta (r)]."""
    u: np.ndarray
    """(N,) generalized forces Gamma_ext^T w_hat, [f_b; tau_b; tau], before clipping."""
    base_torque: np.ndarray
    """(3,) base frame [N m], clipped."""
    joint_torques: np.ndarray
    """(n,) [N m or N], clipped."""
    base_force_residual: float
    """max |u[0:3]| [N]: zero to round-off, the base force that is not commanded."""
    clipped: np.ndarray
    """(3 + n,) bool: the base torque axes and the joints that were clipped."""
    position_error: np.ndarray
    """(m, 3) p_cei - p_di, world axes [m]."""
    orientation_error: np.ndarray
    """(m, 3) eps_ei, each EE attitude error's quaternion vector part, EE axes."""
    base_error: np.ndarray
    """(3,) eps_b, the base attitude error's quaternion vector part, base frame."""
    feed_forward: bool
    """Whether the feed-forward terms were applied."""


def rotation_from_quaternion(xyzw) -> np.ndarray:
    """The rotation matrix of a quaternion x y z w (normalised here)."""
    x, y, z, w = np.asarray(xyzw, dtype=float) / np.linalg.norm(xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def attitude_error(rotation: np.ndarray, target: np.ndarray):
    """``(eta, eps)`` of the unit quaternion of ``target^T rotation`` with ``eta >= 0``;
    ``eps`` is in the rotating frame's own axes, ``2 asin |eps|`` the angle of the error."""
    r = target.T @ rotation
    trace = float(np.trace(r))
    eta = 0.5 * np.sqrt(max(1.0 + trace, 0.0))
    vee = 0.5 * np.array((r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]))
    if eta > 0.5:
        return eta, vee / (2.0 * eta)
    # Near a half turn, eps from the largest diagonal entry (Shepperd), sign set by vee.
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    eps = np.empty(3)
    eps[i] = 0.5 * np.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 0.0))
    eps[j] = (r[i, j] + r[j, i]) / (4.0 * eps[i])
    eps[k] = (r[i, k] + r[k, i]) / (4.0 * eps[i])
    eta_signed = (r[k, j] - r[j, k]) / (4.0 * eps[i])
    if eta_signed < 0.0:
        eps = -eps
    return abs(eta_signed), eps


def potential(state: ReducedState, target: Target, gains: Gains) -> float:
    """``V`` of the pose errors [J], summed over the EEs."""
    eta_b, _ = attitude_error(state.base_rotation, target.base_rotation)
    value = 2.0 * gains.k_base * (1.0 - eta_b)
    for i in range(state.m):
        eta_e, _ = attitude_error(state.ee_rotations[i], target.ee_rotations[i])
        dp = state.ee_positions[i] - target.ee_positions[i]
        value += 2.0 * gains.k_orientation * (1.0 - eta_e) + 0.5 * gains.k_position * dp @ dp
    return float(value)


def energy(state: ReducedState, target: Target, gains: Gains) -> float:
    """``1/2 nu_breve^T M_breve nu_breve + 1/2 zeta^T mu_K zeta + V`` [J]: the CoM's kinetic
    energy left out (constant when ``f_c = 0``)."""
    nu = np.concatenate((state.w_b, state.nu_e_oplus))
    zeta = state.zeta
    return (0.5 * float(nu @ state.m_breve @ nu) + 0.5 * float(zeta @ state.mu_k @ zeta)
            + potential(state, target, gains))


def coordinated_law(state: ReducedState, target: Target, gains: Gains, *, feed_forward: bool,
                    effort_limit: np.ndarray, base_torque_limit: float) -> Command:
    """The command for one tick; ``effort_limit`` (n,) [N m or N] and ``base_torque_limit``
    [N m] bound each joint torque and each base torque axis. ``target`` must have the
    state's ``m`` EEs (else ``ValueError``)."""
    m = state.m
    if np.shape(target.ee_positions) != (m, 3):
        raise ValueError(f'the target has {np.shape(target.ee_positions)[0]} EE positions, '
                         f'the state {m} end effectors')
    size = 3 + 6 * m
    nu_breve = np.concatenate((state.w_b, state.nu_e_oplus))
    nu_r = np.zeros(size)
    a_r = np.zeros(size)
    grad = np.empty(size)
    _, eps_b = attitude_error(state.base_rotation, target.base_rotation)
    grad[:3] = gains.k_base * eps_b
    position_error = state.ee_positions - target.ee_positions
    orientation_error = np.empty((m, 3))
    for i in range(m):
        row = 3 + 6 * i
        r_ew = state.ee_rotations[i].T
        lin_r = r_ew @ target.ee_velocities[i]
        nu_r[row:row + 3] = lin_r
        # d/dt (R_ew pdot_d) = R_ew pddot_d - w_e^x R_ew pdot_d, since d/dt R_ew = -w_e^x R_ew.
        w_e = state.nu_e_oplus[6 * i + 3:6 * i + 6]
        a_r[row:row + 3] = r_ew @ target.ee_accelerations[i] - np.cross(w_e, lin_r)
        _, orientation_error[i] = attitude_error(state.ee_rotations[i], target.ee_rotations[i])
        grad[row:row + 3] = gains.k_position * (r_ew @ position_error[i])
        grad[row + 3:row + 6] = gains.k_orientation * orientation_error[i]
    damping = np.concatenate((np.full(3, gains.d_base), np.tile(np.repeat(
        (gains.d_position, gains.d_orientation), 3), m)))
    tau_breve = -damping * (nu_breve - nu_r) - grad
    if feed_forward:
        tau_breve += state.m_breve @ a_r + state.c_breve @ nu_r + state.c_c @ state.v_c
    w_hat = np.zeros(state.gamma_ext.shape[0])
    w_hat[3:3 + size] = tau_breve
    w_hat[3 + size:] = -gains.d_zeta * state.zeta
    u = state.gamma_ext.T @ w_hat
    limits = np.concatenate((np.full(3, base_torque_limit), effort_limit))
    actuated = u[3:]
    bounded = np.clip(actuated, -limits, limits)
    return Command(w_hat=w_hat, u=u, base_torque=bounded[:3], joint_torques=bounded[3:],
                   base_force_residual=float(np.abs(u[:3]).max()),
                   clipped=bounded != actuated, position_error=position_error,
                   orientation_error=orientation_error, base_error=eps_b,
                   feed_forward=feed_forward)
