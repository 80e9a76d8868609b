# SPDX-License-Identifier: Apache-2.0
"""The executables: ``dynamics_node``, ``sim_node``, ``coordinated_controller``.

Each node is thin glue over the ROS-free library and :mod:`ffm_dynamics.ros`. May import
those; never bag or demos.
"""
