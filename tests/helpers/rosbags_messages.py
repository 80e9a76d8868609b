# SPDX-License-Identifier: Apache-2.0
"""The rclpy input messages rebuilt as rosbags objects, field by field, for rosbags to write
the same message's CDR (in either byte order)."""

import numpy as np


def rosbags_header(store, header):
    """``std_msgs/Header`` of ``store`` (a rosbags typestore) from an rclpy one."""
    t = store.types
    return t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=header.stamp.sec,
                                               nanosec=header.stamp.nanosec),
        frame_id=header.frame_id)


def rosbags_joint_state(store, msg):
    """The same ``sensor_msgs/JointState`` as a rosbags object."""
    return store.types["sensor_msgs/msg/JointState"](
        header=rosbags_header(store, msg.header), name=list(msg.name),
        position=np.array(msg.position), velocity=np.array(msg.velocity),
        effort=np.array(msg.effort))


def rosbags_odometry(store, msg):
    """The same ``nav_msgs/Odometry`` as a rosbags object."""
    t = store.types
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    vector = t["geometry_msgs/msg/Vector3"]
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](x=p.x, y=p.y, z=p.z),
        orientation=t["geometry_msgs/msg/Quaternion"](x=o.x, y=o.y, z=o.z, w=o.w))
    twist = t["geometry_msgs/msg/Twist"](linear=vector(x=lin.x, y=lin.y, z=lin.z),
                                         angular=vector(x=ang.x, y=ang.y, z=ang.z))
    return t["nav_msgs/msg/Odometry"](
        header=rosbags_header(store, msg.header), child_frame_id=msg.child_frame_id,
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=pose, covariance=np.array(msg.pose.covariance)),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](
            twist=twist, covariance=np.array(msg.twist.covariance)))
