# SPDX-License-Identifier: Apache-2.0
"""EE references relative to the system CoM: a circle for the demo and the tests (no ROS)."""

import math

import numpy as np

__all__ = ['circle_reference']


def circle_reference(start: np.ndarray, radius: float, period: float, t: float):
    """Position, velocity and acceleration [m, m/s, m/s^2] (world axes, relative to the CoM)
    at time ``t`` [s] on a circle of ``radius`` [m] in the world y-z plane through ``start``:

        p(t) = start + radius [0, sin(w t), 1 - cos(w t)],  w = 2 pi / period,

    so it starts at ``start`` moving along +y; ``t < 0`` holds ``start`` at rest.
    """
    start = np.asarray(start, dtype=float)
    if t < 0.0 or radius == 0.0:
        return start.copy(), np.zeros(3), np.zeros(3)
    w = 2.0 * math.pi / period
    s, c = math.sin(w * t), math.cos(w * t)
    p = start + radius * np.array((0.0, s, 1.0 - c))
    v = radius * w * np.array((0.0, c, s))
    a = radius * w * w * np.array((0.0, -s, c))
    return p, v, a
