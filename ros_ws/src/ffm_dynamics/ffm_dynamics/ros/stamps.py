# SPDX-License-Identifier: Apache-2.0
"""Helpers of the message fillers: stamps to and from integer nanoseconds, arrays of doubles."""

from array import array

import numpy as np
from builtin_interfaces.msg import Time

__all__ = ['doubles', 'stamp_from_ns', 'stamp_to_ns']


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_from_ns(ns: int) -> Time:
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def doubles(values) -> array:
    """A NumPy array (any shape) as ``array('d')``, row-major, in one copy.

    The generated message setters accept an ``array('d')`` without a per-element check,
    which is what keeps filling a message at 1 kHz cheap.
    """
    return array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())
