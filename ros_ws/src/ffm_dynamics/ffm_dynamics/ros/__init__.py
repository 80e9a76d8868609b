# SPDX-License-Identifier: Apache-2.0
"""The DDS side the nodes share: rclpy plumbing and message objects, no node of its own.

Parameters, the serving loop, stamps, ``/diagnostics``, ``~/markers``, the robot description
topic, the simulator's messages, signals, real-time settings. May import rclpy, message
packages and the ROS-free folders (core, runtime, control, sim, figures); never nodes, bag or
demos.
"""
