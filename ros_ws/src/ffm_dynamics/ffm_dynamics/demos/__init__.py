# SPDX-License-Identifier: Apache-2.0
"""``make demo`` and ``make demo-control``: the nodes as processes, a live view, plots.

The top layer: may import every other folder; nothing imports it.
"""
