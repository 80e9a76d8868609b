# SPDX-License-Identifier: Apache-2.0
"""RViz markers of one tick (``visualization_msgs/MarkerArray``, world frame), for ``~/markers``.

Built from the core's :class:`~ffm_dynamics.core.Tick` and the base pose it was computed at;
no rclpy here, only the message types. Positions in the world frame [m]:

- ``com``: the system centre of mass p_c = p_b + R_wb p_bc, a sphere of :data:`COM_DIAMETER`;
- ``v_c``: the CoM velocity as an arrow from p_c to p_c + v_c (one second of motion) [m/s];
- ``ee_velocity``: the end effector's circumcentroidal velocity ellipsoid at
  p_e = p_c + (p_e - p_c): the linear velocities ``J_lin qdot`` of unit joint speeds
  (``|qdot| = 1``), ``J_lin`` the linear rows of J_oplus (EE frame). With
  ``J_lin = U diag(s) V^T``, its axes are the columns of R_we U and its radii the singular
  values s [m/s per unit joint speed, drawn as m]; it flattens as J_oplus nears a
  singularity, and it is coloured by the tier in force (:data:`TIER_COLOURS`);
- ``tier``: a text above the end effector, the tier and sigma_G;
- ``elbow_self_motion`` (a redundant arm, n = 7): an arrow from the elbow (the origin of the
  arm's middle joint) along its velocity under the self-motion k_hat, ``J_elbow k_hat``
  [m/s per unit zeta], drawn over :data:`SELF_MOTION_SECONDS` of unit self-motion speed.
  The end effector does not move under k_hat (``Gamma k_hat = 0``): the elbow is where the
  self-motion shows.
"""

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from ffm_dynamics.control.law import rotation_from_quaternion
from ffm_dynamics.core import Tick, Tier

__all__ = ['COM_DIAMETER', 'NAMESPACE', 'SELF_MOTION_SECONDS', 'TIER_COLOURS', 'Elbow',
           'build_markers', 'com_position', 'velocity_ellipsoid']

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
SELF_MOTION_COLOUR = (0.8, 0.3, 1.0, 0.9)
SELF_MOTION_SECONDS = 0.5  # [s] of unit self-motion speed: an arrow of a few cm to dm


class Elbow:
    """The elbow of a robot's arm: the origin of its middle joint (joint (n + 1) // 2 of the
    arm, the fourth of seven), and its motion under the self-motion vector k_hat."""

    def __init__(self, model: pin.Model):
        # Joint 1 is the free flyer; the arm's joints follow.
        self.joint_id = 1 + (model.njoints - 1) // 2
        self._model = model
        self._data = model.createData()

    def motion(self, q: np.ndarray, k_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(position [m], velocity per unit zeta [m/s]) of the elbow at ``q``, both in the
        world frame, under the generalized velocity ``k_hat`` (base twist in the base frame)."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)  # computeJointJacobian leaves data.oMi as it was
        jacobian = pin.computeJointJacobian(model, data, q, self.joint_id)  # LOCAL
        placement = data.oMi[self.joint_id]
        velocity = placement.rotation.dot(jacobian[:3].dot(k_hat))
        return placement.translation.copy(), velocity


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


def velocity_ellipsoid(tick: Tick) -> tuple:
    """``(axes, radii)``: (3, 3) proper rotation whose columns are the ellipsoid's axes in the
    world, and (3,) radii, of the EE's linear circumcentroidal velocities for unit joint
    speeds (the SVD of J_oplus's linear rows, rotated by R_we)."""
    u, s, _ = np.linalg.svd(tick.j_oplus[:3], full_matrices=True)
    if np.linalg.det(u) < 0.0:  # an axis' sign is free: make the frame right-handed
        u[:, 2] = -u[:, 2]
    return tick.ee_rotation.dot(u), s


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


def build_markers(tick: Tick, base_position, base_quaternion, frame_id: str,
                  stamp: Time, elbow: tuple | None = None) -> MarkerArray:
    """The markers of ``tick`` (module docstring), computed at the base pose given (position
    [m], quaternion xyzw, in the world frame ``frame_id``), stamped ``stamp``; ``elbow``:
    :meth:`Elbow.motion` at the tick's state, for the self-motion arrow (n = 7)."""
    p_c = com_position(tick, base_position, base_quaternion)
    p_e = p_c + tick.ee_position_com

    com = _marker(Marker.SPHERE, 0, frame_id, stamp, COM_COLOUR)
    _set_position(com, p_c)
    com.scale.x = com.scale.y = com.scale.z = COM_DIAMETER

    v_c = _marker(Marker.ARROW, 1, frame_id, stamp, V_C_COLOUR)
    v_c.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in (p_c, p_c + tick.v_c)]
    v_c.scale.x, v_c.scale.y, v_c.scale.z = 0.01, 0.02, 0.03  # shaft, head diameters, head [m]

    axes, radii = velocity_ellipsoid(tick)
    ellipsoid = _marker(Marker.SPHERE, 2, frame_id, stamp, TIER_COLOURS[tick.tier])
    _set_position(ellipsoid, p_e)
    o = ellipsoid.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in _quaternion(axes))
    # A sphere's scale is its diameter along each of its own axes.
    ellipsoid.scale.x, ellipsoid.scale.y, ellipsoid.scale.z = (
        float(2.0 * max(r, MIN_RADIUS)) for r in radii)

    text = _marker(Marker.TEXT_VIEW_FACING, 3, frame_id, stamp, TIER_COLOURS[tick.tier][:3]
                   + (1.0,))
    _set_position(text, p_e + np.array([0.0, 0.0, float(radii[0]) + 2.0 * TEXT_HEIGHT]))
    text.scale.z = TEXT_HEIGHT
    text.text = f'{tick.tier.name} sigma_G {tick.sigma_g:.4g}'
    markers = [com, v_c, ellipsoid, text]
    if elbow is not None and tick.k_hat.size:
        start, velocity = elbow
        arrow = _marker(Marker.ARROW, 4, frame_id, stamp, SELF_MOTION_COLOUR)
        arrow.points = [Point(x=float(a), y=float(b), z=float(c))
                        for a, b, c in (start, start + SELF_MOTION_SECONDS * velocity)]
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.01, 0.02, 0.03  # as v_c's [m]
        markers.append(arrow)
    return MarkerArray(markers=markers)
