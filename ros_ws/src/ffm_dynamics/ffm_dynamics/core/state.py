# SPDX-License-Identifier: Apache-2.0
"""Robot state: ROS fields to Pinocchio's free-flyer ``(q, v)``, and input validation.

Conventions (REP 103, SI units):

- ``q = [p_wb (3), quaternion x y z w (4), q_arm (n)]``: base position in the world frame
  [m], base orientation ``R_wb`` as a unit quaternion, arm joint positions [rad or m].
- ``v = [v_b (3), w_b (3), qdot (n)]``: base linear [m/s] and angular [rad/s] velocity,
  **both in the base frame** (the twist of ``nav_msgs/Odometry`` with child frame = base),
  then arm joint velocities [rad/s or m/s].

A quaternion whose norm is within ``QUATERNION_NORM_TOLERANCE`` of 1 is normalised (its
squared norm, for ``state_from_ros``, summed as ``((x x + y y) + z z) + w w``, so that the
compiled base reader rounds it alike; by
``validate_state`` only when its squared norm is more than 4 ulps off 1: closer than that,
dividing by the rounded norm moves nothing but rounding); beyond it (or zero) the state is
rejected. The tolerance, 1e-3, covers float32 serialisation (~1e-7)
and integrator drift over long runs, while a norm off by more than 0.1 % signals a bug (wrong
field order, an unnormalised sum), not drift. Values larger in magnitude than
``MAX_ABS_VALUE`` (1e100; for ``validate_state`` the norm of ``(q, v)``) are rejected with
reason 'range': the outputs are linear in velocity, and far beyond it a product overflows.
"""

import math

import numpy as np
from numpy.typing import ArrayLike

from .errors import InvalidStateError

__all__ = ['MAX_ABS_VALUE', 'QUATERNION_NORM_TOLERANCE', 'base_state_refusal', 'state_from_ros',
           'validate_state']

QUATERNION_NORM_TOLERANCE = 1e-3
MAX_ABS_VALUE = 1e100
_UNIT_NORM2_SLACK = 4.0 * float(np.finfo(np.float64).eps)


def _within_range(q, v):
    """Whether the Euclidean norm of ``(q, v)`` is at most ``MAX_ABS_VALUE`` (False for NaN).

    ``math.hypot`` rather than a dot product: its sum of squares cannot overflow, so entries
    near float64's largest are refused without a RuntimeWarning in the node's log.
    """
    return math.hypot(*q.tolist(), *v.tolist()) <= MAX_ABS_VALUE


def _vector(name, value, size=None):
    """``value`` as a 1-D float64 array (of ``size`` if given), else raise; values unchecked."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidStateError('shape', f'{name} is not numeric: {exc}') from exc
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        want = f'({size},)' if size is not None else 'a 1-D array'
        raise InvalidStateError('shape', f'{name} has shape {arr.shape}, expected {want}')
    return arr


def _refusal(reason, name, arr, norm=0.0):
    """The :class:`InvalidStateError` of a field ``name`` (values ``arr``, for a quaternion its
    ``norm``) refused for ``reason``."""
    if reason == 'nan':
        return InvalidStateError('nan', f'{name} contains NaN or Inf: {arr.tolist()}')
    if reason == 'range':
        return InvalidStateError('range', f'{name} has an entry beyond {MAX_ABS_VALUE:g}')
    return InvalidStateError('quaternion', f'{name} has norm {norm:.6g}; must be within '
                             f'{QUATERNION_NORM_TOLERANCE:g} of 1')


def _check_values(name, arr):
    """Raise on a non-finite or oversized entry of ``arr``."""
    if not np.isfinite(arr).all():
        raise _refusal('nan', name, arr)
    if np.abs(arr).max(initial=0.0) > MAX_ABS_VALUE:
        raise _refusal('range', name, arr)


def _unit_quaternion(quat, name, norm2):
    """Normalise ``quat`` (of squared norm ``norm2``) in place if near unit norm, else raise."""
    norm = math.sqrt(norm2)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise _refusal('quaternion', name, quat, norm)
    quat /= norm


def _squared_norm(quat):
    """``((x x + y y) + z z) + w w`` of the (4,) ``quat``, in Python floats: an order of
    summation (and no fused multiply-add) the compiled base reader keeps too, where NumPy's
    dot product leaves the order to the BLAS."""
    x, y, z, w = quat.tolist()
    return x * x + y * y + z * z + w * w


def base_state_refusal(reason: str, field: str, norm: float, pose: np.ndarray,
                       twist: np.ndarray) -> InvalidStateError:
    """The error :func:`state_from_ros` raises for a base state refused for ``reason`` on
    ``field`` (one of its argument names; ``norm`` the quaternion's norm), as the compiled
    base reader (:func:`ffm_dynamics.runtime.cdr.compiled_base_q_v_from_cdr`) finds it:
    ``pose`` (7) position [m] and quaternion xyzw, ``twist`` (6) [m/s, rad/s] as read."""
    values = {'base_position': pose[0:3], 'base_quaternion_xyzw': pose[3:7],
              'base_twist_in_base': twist}
    return _refusal(reason, field, values[field], norm)


def state_from_ros(base_position: ArrayLike, base_quaternion_xyzw: ArrayLike,
                   base_twist_in_base: ArrayLike, joint_positions: ArrayLike,
                   joint_velocities: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Assemble Pinocchio's ``(q, v)`` from ROS-style fields.

    ``base_position`` (3) [m] in the world frame; ``base_quaternion_xyzw`` (4) ``R_wb``;
    ``base_twist_in_base`` (6) ``[linear; angular]`` in the base frame [m/s, rad/s], as
    ``nav_msgs/Odometry.twist`` with the base as child frame; ``joint_positions`` and
    ``joint_velocities`` (n each) in the model's velocity order.
    Returns new float64 arrays ``q`` (7+n) and ``v`` (6+n).
    Raises :class:`InvalidStateError` (``reason`` 'shape', 'nan', 'quaternion' or 'range').
    """
    fields = {'base_position': _vector('base_position', base_position, 3),
              'base_quaternion_xyzw': _vector('base_quaternion_xyzw', base_quaternion_xyzw, 4),
              'base_twist_in_base': _vector('base_twist_in_base', base_twist_in_base, 6)}
    fields['joint_positions'] = qj = _vector('joint_positions', joint_positions)
    fields['joint_velocities'] = _vector('joint_velocities', joint_velocities, qj.shape[0])
    pos, quat, twist, qj, vj = fields.values()
    q, v = np.concatenate((pos, quat, qj)), np.concatenate((twist, vj))
    # One test for all values (NaN and Inf fail it, as does an entry beyond MAX_ABS_VALUE);
    # failing it, each field is checked to name the culprit, and a state whose entries are all
    # within bounds passes after all.
    if not _within_range(q, v):
        for name, arr in fields.items():
            _check_values(name, arr)
    _unit_quaternion(q[3:7], 'base_quaternion_xyzw', _squared_norm(quat))
    return q, v


def validate_state(q: ArrayLike, v: ArrayLike, nq: int,
                   nv: int) -> tuple[np.ndarray, np.ndarray]:
    """Check Pinocchio ``(q, v)`` for a model of sizes ``nq``, ``nv``.

    Returns float64 arrays (a copy of ``q`` with its quaternion normalised when its squared
    norm is more than 4 ulps off 1, see ``QUATERNION_NORM_TOLERANCE``).
    Raises :class:`InvalidStateError`.
    """
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if q.shape != (nq,) or v.shape != (nv,):
        raise InvalidStateError(
            'shape', f'q has shape {q.shape} and v {v.shape}, expected ({nq},) and ({nv},)')
    if not _within_range(q, v):
        _check_values('q', q)
        _check_values('v', v)
        raise InvalidStateError('range', f'|(q, v)| is beyond {MAX_ABS_VALUE:g}')
    quat = q[3:7]
    norm2 = float(quat.dot(quat))
    if abs(norm2 - 1.0) > _UNIT_NORM2_SLACK:
        q = q.copy()
        _unit_quaternion(q[3:7], 'q[3:7] (base quaternion)', norm2)
    return q, v
