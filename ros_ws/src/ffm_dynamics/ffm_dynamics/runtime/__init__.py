# SPDX-License-Identifier: Apache-2.0
"""ROS-free runtime: what turns message bytes into ticks and outputs, without DDS.

Inputs and their CDR codecs, the pairing rule, health counters, the session driver that the
node and ``ffm-analyze`` share, model intake, the command-line error rule. Imports the
standard library, NumPy, Pinocchio and :mod:`ffm_dynamics.core`; never rclpy or a message
package.
"""
