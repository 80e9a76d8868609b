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
- ``tier``: a text above the end effector, the tier and sigma_G.
"""

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray

from .control.law import rotation_from_quaternion
from .core import Tick, Tier

__all__ = ['COM_DIAMETER', 'NAMESPACE', 'TIER_COLOURS', 'build_markers', 'com_position',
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
                  stamp: Time) -> MarkerArray:
    """The markers of ``tick`` (module docstring), computed at the base pose given (position
    [m], quaternion xyzw, in the world frame ``frame_id``), stamped ``stamp``."""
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
    return MarkerArray(markers=[com, v_c, ellipsoid, text])
