# SPDX-License-Identifier: Apache-2.0
"""ffm_dynamics: reduced dynamics of a free-flying manipulator (core library, nodes, tools)."""
