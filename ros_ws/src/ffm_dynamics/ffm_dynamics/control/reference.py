# SPDX-License-Identifier: Apache-2.0
"""EE references relative to the system CoM: a circle for the demo and the tests (no ROS)."""

import math

import numpy as np

__all__ = ['circle_reference', 'circle_references']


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


def circle_references(starts: np.ndarray, radius: float, period: float, t: float):
    """The circle of :func:`circle_reference` for each of ``m`` EEs, each through its own
    start (``starts`` (m, 3), world axes, relative to the CoM): positions, velocities and
    accelerations, each (m, 3). Every other EE (index 1, 3, ...) runs its circle mirrored in
    the world x-z plane (along -y first), so that two hands on either side of the body move
    as mirror images and the y-momentum they exchange with the base cancels."""
    starts = np.asarray(starts, dtype=float).reshape(-1, 3)
    out = np.empty((3, starts.shape[0], 3))
    for i, start in enumerate(starts):
        p, v, a = circle_reference(start, radius, period, t)
        if i % 2:
            p[1] = 2.0 * start[1] - p[1]
            v[1], a[1] = -v[1], -a[1]
        out[:, i] = p, v, a
    return out[0], out[1], out[2]
