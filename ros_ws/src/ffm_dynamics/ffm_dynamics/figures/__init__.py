# SPDX-License-Identifier: Apache-2.0
"""ROS-free figures of a run (matplotlib): drawn by the demos and by ``ffm-analyze``.

Imports matplotlib, NumPy and :mod:`ffm_dynamics.core`; never rclpy, a message package, the
bag tools or the demos.
"""
