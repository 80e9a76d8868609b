# SPDX-License-Identifier: Apache-2.0
"""Rosbag2 bags (Jazzy format, metadata version 9) without rosbag2: replay, record, analyze.

Beside the nodes: may import :mod:`ffm_dynamics.ros` and the ROS-free folders; never nodes or
demos.

Bags are read and written with ``rosbags`` (pip). Messages travel as the CDR bytes a bag
stores: ``ffm-replay`` publishes them as they are, ``ffm-record`` writes what it takes, and
``ffm-analyze`` reads its inputs from them and writes its outputs as them, as the node does
(:mod:`ffm_dynamics.runtime.cdr`, :mod:`ffm_dynamics.runtime.cdr_out`), with no DDS involved. The
message definitions a bag carries come from :mod:`ffm_dynamics.bag.typestore`.
"""
