# SPDX-License-Identifier: Apache-2.0
"""The simulator's published messages, built from its arrays (REP 103, SI units)."""

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from .stamps import doubles

__all__ = ['joint_state_msg', 'odometry_msg']


def joint_state_msg(names, positions, velocities, efforts, stamp) -> JointState:
    """A ``sensor_msgs/JointState`` [rad, rad/s, N m] stamped ``stamp`` (a ``Time``)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = doubles(positions)
    msg.velocity = doubles(velocities)
    msg.effort = doubles(efforts)
    return msg


def odometry_msg(position, quaternion_xyzw, twist_linear_base, twist_angular_base, stamp,
                 frame_id, child_frame_id) -> Odometry:
    """A ``nav_msgs/Odometry``: pose of ``child_frame_id`` in ``frame_id`` [m], twist in
    ``child_frame_id`` [m/s, rad/s]. Covariances are left at zero (unknown)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(x) for x in position)
    o.x, o.y, o.z, o.w = (float(x) for x in quaternion_xyzw)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(x) for x in twist_linear_base)
    ang.x, ang.y, ang.z = (float(x) for x in twist_angular_base)
    return msg
