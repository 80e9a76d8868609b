# SPDX-License-Identifier: Apache-2.0
"""RViz markers of one tick (``visualization_msgs/MarkerArray``, world frame), for ``~/markers``.

Built from the core's :class:`~ffm_dynamics.core.Tick` and the base pose it was computed at;
no rclpy here, only the message types. Positions in the world frame [m]:

- ``com``: the system centre of mass p_c = p_b + R_wb p_bc, a sphere of :data:`COM_DIAMETER`;
- ``v_c``: the CoM velocity as an arrow from p_c to p_c + v_c (one second of motion) [m/s];
- ``ee_velocity`` (one per end effector, ids ``2 + 2 i``): EE i's circumcentroidal velocity
  ellipsoid at p_ei = p_c + (p_ei - p_c): the linear velocities ``J_lin qdot`` of unit joint
  speeds (``|qdot| = 1``), ``J_lin`` the linear rows of EE i's block of J_oplus (EE frame).
  With ``J_lin = U diag(s) V^T``, its axes are the columns of R_wei U and its radii the
  singular values s [m/s per unit joint speed, drawn as m]; it flattens as EE i nears a
  singularity, and it is coloured by the tier in force (:data:`TIER_COLOURS`), which one EE
  sets for the whole robot;
- ``tier`` (ids ``3 + 2 i``): a text above each end effector: the tier and sigma_G above
  the limiting EE (``Tick.limiting_ee``; the only EE when m = 1), and with several EEs each
  EE's frame and held sigma_min;
- ``self_motion`` (ids ``2 + 2 m + k``, k < min(r, :data:`MAX_SELF_MOTION_ARROWS`)): for
  each of the first basis vectors ``K_hat[:, k]`` an arrow from the arm joint whose origin
  moves fastest under it, along that origin's velocity ``J_origin K_hat[:, k]`` [m/s per unit
  zeta_k], drawn over :data:`SELF_MOTION_SECONDS` of unit self-motion speed. The end
  effectors do not move under K_hat (``Gamma K_hat = 0``): the arm between is where the
  self-motion shows.
"""

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from ffm_dynamics.control.law import rotation_from_quaternion
from ffm_dynamics.core import Tick, Tier

__all__ = ['COM_DIAMETER', 'MAX_SELF_MOTION_ARROWS', 'NAMESPACE', 'SELF_MOTION_SECONDS',
           'TIER_COLOURS', 'SelfMotionPoints', 'build_markers', 'com_position',
           'velocity_ellipsoid']

NAMESPACE = 'ffm_dynamics'
COM_DIAMETER = 0.08  # [m] large enough to see at a robot's scale, small beside the arm
#: RGBA by tier: green exact, amber damped, red frozen (the ellipsoid half transparent).
TIER_COLOURS = {Tier.EXACT: (0.1, 0.8, 0.2, 0.5), Tier.DAMPED: (1.0, 0.65, 0.0, 0.5),
                Tier.FROZEN: (0.9, 0.1, 0.1, 0.5)}
COM_COLOUR = (1.0, 1.0, 1.0, 0.9)
V_C_COLOUR = (0.2, 0.5, 1.0, 0.9)
TEXT_HEIGHT = 0.05  # [m] of a capital letter
# Smallest drawn radius [m]: a zero scale makes RViz drop the marker, and a singular axis
# should show as flat, not vanish.
MIN_RADIUS = 1e-4
#: RGBA of the self-motion arrows, one per basis vector drawn (purple, magenta, violet).
SELF_MOTION_COLOURS = ((0.8, 0.3, 1.0, 0.9), (1.0, 0.2, 0.6, 0.9), (0.45, 0.3, 1.0, 0.9))
MAX_SELF_MOTION_ARROWS = len(SELF_MOTION_COLOURS)
SELF_MOTION_SECONDS = 0.5  # [s] of unit self-motion speed: an arrow of a few cm to dm


class SelfMotionPoints:
    """Where a robot's self-motion shows: for each of the first basis vectors of K_hat, the
    arm joint whose origin moves fastest under it, and that origin's velocity."""

    def __init__(self, robot):
        self._robot = robot
        self._model = robot.model
        self._data = robot.model.createData()

    def motion(self, q: np.ndarray, k_basis: np.ndarray) -> tuple:
        """``((joint name, position [m], velocity per unit zeta_k [m/s]), ...)`` for the first
        ``min(r, MAX_SELF_MOTION_ARROWS)`` columns of ``k_basis`` ((6 + n, r), base twist in
        the base frame) at the core's configuration ``q`` (7 + n, continuous joints by their
        angle); positions and velocities in the world frame."""
        model, data = self._model, self._data
        count = min(k_basis.shape[1], MAX_SELF_MOTION_ARROWS)
        if not count:
            return ()
        config = self._robot.pinocchio_configuration(q)
        pin.computeJointJacobians(model, data, config)  # also data.oMi
        joints = range(2, model.njoints)
        # Linear rows of each joint origin's Jacobian, world axes (LOCAL_WORLD_ALIGNED).
        linear = np.stack([pin.getJointJacobian(model, data, j,
                                                pin.LOCAL_WORLD_ALIGNED)[:3] for j in joints])
        points = []
        for k in range(count):
            velocities = linear.dot(k_basis[:, k])
            fastest = int(np.argmax(np.einsum('ij,ij->i', velocities, velocities)))
            joint = joints[fastest]
            points.append((model.names[joint], data.oMi[joint].translation.copy(),
                           velocities[fastest]))
        return tuple(points)


def _quaternion(rotation) -> tuple:
    """X y z w of a proper rotation matrix (Shepperd's method, stable near every angle)."""
    m = np.asarray(rotation, dtype=float)
    trace = np.trace(m)
    if trace > 0.0:
        s = 2.0 * np.sqrt(1.0 + trace)
        return ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s,
                0.25 * s)
    i = int(np.argmax(np.diag(m)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
    q = np.empty(4)
    q[i] = 0.25 * s
    q[j] = (m[j, i] + m[i, j]) / s
    q[k] = (m[k, i] + m[i, k]) / s
    q[3] = (m[k, j] - m[j, k]) / s
    return tuple(q)


def com_position(tick: Tick, base_position, base_quaternion) -> np.ndarray:
    """(3,) system CoM in the world [m] from the base pose (position [m], quaternion xyzw)."""
    rotation = rotation_from_quaternion(base_quaternion)
    return np.asarray(base_position, float) + rotation.dot(tick.p_bc)


def velocity_ellipsoid(tick: Tick, ee: int = 0) -> tuple:
    """``(axes, radii)``: (3, 3) proper rotation whose columns are the ellipsoid's axes in the
    world, and (3,) radii, of EE ``ee``'s linear circumcentroidal velocities for unit joint
    speeds (the SVD of the linear rows of its block of J_oplus, rotated by R_wei)."""
    u, s, _ = np.linalg.svd(tick.j_oplus[6 * ee:6 * ee + 3], full_matrices=True)
    if np.linalg.det(u) < 0.0:  # an axis' sign is free: make the frame right-handed
        u[:, 2] = -u[:, 2]
    return tick.ee_rotations[ee].dot(u), s


def _marker(kind, marker_id, frame_id, stamp, rgba) -> Marker:
    marker = Marker(type=kind, id=marker_id, ns=NAMESPACE, action=Marker.ADD)
    marker.header.frame_id = frame_id
    marker.header.stamp = stamp
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = (float(c) for c in rgba)
    marker.pose.orientation.w = 1.0
    return marker


def _set_position(marker, p):
    marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = (float(x)
                                                                               for x in p)


def _ee_markers(tick: Tick, ee: int, p_e, frame_id: str, stamp: Time) -> list:
    """EE ``ee``'s velocity ellipsoid and its text, at its position ``p_e`` in the world."""
    axes, radii = velocity_ellipsoid(tick, ee)
    ellipsoid = _marker(Marker.SPHERE, 2 + 2 * ee, frame_id, stamp, TIER_COLOURS[tick.tier])
    _set_position(ellipsoid, p_e)
    o = ellipsoid.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in _quaternion(axes))
    # A sphere's scale is its diameter along each of its own axes.
    ellipsoid.scale.x, ellipsoid.scale.y, ellipsoid.scale.z = (
        float(2.0 * max(r, MIN_RADIUS)) for r in radii)

    text = _marker(Marker.TEXT_VIEW_FACING, 3 + 2 * ee, frame_id, stamp,
                   TIER_COLOURS[tick.tier][:3] + (1.0,))
    _set_position(text, p_e + np.array([0.0, 0.0, float(radii[0]) + 2.0 * TEXT_HEIGHT]))
    text.scale.z = TEXT_HEIGHT
    lines = []
    if ee == tick.limiting_ee:
        lines.append(f'{tick.tier.name} sigma_G {tick.sigma_g:.4g}')
    if len(tick.ee_frames) > 1:
        lines.append(f'{tick.ee_frames[ee]} held {tick.ee_sigma_held[ee]:.4g}')
    text.text = '\n'.join(lines)
    return [ellipsoid, text]


def build_markers(tick: Tick, base_position, base_quaternion, frame_id: str,
                  stamp: Time, self_motion: tuple = ()) -> MarkerArray:
    """The markers of ``tick`` (module docstring), computed at the base pose given (position
    [m], quaternion xyzw, in the world frame ``frame_id``), stamped ``stamp``;
    ``self_motion``: :meth:`SelfMotionPoints.motion` at the tick's state, for the
    self-motion arrows (none when empty)."""
    p_c = com_position(tick, base_position, base_quaternion)

    com = _marker(Marker.SPHERE, 0, frame_id, stamp, COM_COLOUR)
    _set_position(com, p_c)
    com.scale.x = com.scale.y = com.scale.z = COM_DIAMETER

    v_c = _marker(Marker.ARROW, 1, frame_id, stamp, V_C_COLOUR)
    v_c.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in (p_c, p_c + tick.v_c)]
    v_c.scale.x, v_c.scale.y, v_c.scale.z = 0.01, 0.02, 0.03  # shaft, head diameters, head [m]

    markers = [com, v_c]
    m = len(tick.ee_frames)
    for ee in range(m):
        markers += _ee_markers(tick, ee, p_c + tick.ee_positions_com[ee], frame_id, stamp)
    for k, (_, start, velocity) in enumerate(self_motion[:MAX_SELF_MOTION_ARROWS]):
        arrow = _marker(Marker.ARROW, 2 + 2 * m + k, frame_id, stamp, SELF_MOTION_COLOURS[k])
        arrow.points = [Point(x=float(a), y=float(b), z=float(c))
                        for a, b, c in (start, start + SELF_MOTION_SECONDS * velocity)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.03  # as v_c's [m]
        markers.append(arrow)
    return MarkerArray(markers=markers)
