# SPDX-License-Identifier: Apache-2.0
"""The node's inputs read straight from the CDR bytes a raw subscription or a bag holds.

Building the Python message objects costs more than the rest of the input path at 1 kHz, so
the two input types are decoded here into :mod:`ffm_dynamics.runtime.inputs` types, with
``struct`` and NumPy only (no ROS module). These readers are the specification of the compiled
ones (``compiled_*``, in the extension module ``ffm_dynamics_core_cpp``, the node's path; for
the base state, with :func:`~ffm_dynamics.core.state_from_ros` after it): the same input from
the same bytes, or the same refusal (``tests/runtime/test_compiled_cdr.py`` compares them on
fuzzed bytes).

CDR (OMG XCDR version 1, what the ROS 2 middlewares put on the wire and rosbag2 stores):
a 4-byte encapsulation header, then the fields in order, each aligned to its own size
(at most 8) counted from the end of the header; a string is a uint32 length counting its
NUL, then the bytes; a sequence is a uint32 count, then the elements (an empty one has no
padding). Odometry's tail is 85 doubles in one run: pose (7), its covariance (36), twist
(6), its covariance (36).
"""

import struct

import numpy as np

from ffm_dynamics.core.records import slot_constructor
from ffm_dynamics.core.state import base_state_refusal
from ffm_dynamics_core_cpp import JointStatePicker
from ffm_dynamics_core_cpp import base_q_v_from_cdr as _compiled_base_q_v
from ffm_dynamics_core_cpp import joint_state_from_cdr as _compiled_joint_state

from .inputs import BaseStateInput, InputError, JointStateInput, JointStateReader

__all__ = ['CompiledJointStateReader', 'base_state_from_cdr', 'compiled_base_q_v_from_cdr',
           'compiled_joint_state_from_cdr', 'joint_state_from_cdr', 'stamp_ns_from_cdr']

# The readers of each byte order, by encapsulation id: (uint32, stamp (int32, uint32), float64).
_FORMATS = {encapsulation: (struct.Struct(endian + 'I'), struct.Struct(endian + 'iI'),
                            np.dtype(endian + 'f8'))
            for encapsulation, endian in ((b'\x00\x01', '<'), (b'\x00\x00', '>'))}
_ODOMETRY_DOUBLES = 7 + 36 + 6 + 36
_joint_state_input = slot_constructor(JointStateInput)  # one per joint state of the node


class _CdrReader:
    """Reads XCDR1 fields one after the other; raises ``ValueError`` past the end."""

    __slots__ = ('buf', 'pos', 'u32', 'stamp', 'f8')

    def __init__(self, raw: bytes):
        formats = _FORMATS.get(bytes(raw[0:2]))
        if formats is None:
            raise ValueError(f'CDR encapsulation {bytes(raw[0:2]).hex()} is not XCDR1 '
                             '(00 01 little endian, 00 00 big endian)')
        self.buf = raw
        self.pos = 4
        self.u32, self.stamp, self.f8 = formats

    def align(self, size):
        self.pos += -(self.pos - 4) % size

    def header_stamp_ns(self) -> int:
        self.align(4)
        sec, nanosec = self.stamp.unpack_from(self.buf, self.pos)
        self.pos += 8
        return sec * 1_000_000_000 + nanosec

    def count(self) -> int:
        self.align(4)
        (n,) = self.u32.unpack_from(self.buf, self.pos)
        self.pos += 4
        if n > len(self.buf) - self.pos:
            raise ValueError(f'a length of {n} runs past the end of {len(self.buf)} bytes')
        return n

    def string(self) -> str:
        n = self.count()
        start = self.pos
        self.pos += n
        return str(self.buf[start:start + max(n - 1, 0)], 'utf-8')

    def doubles(self, n) -> np.ndarray:
        if n == 0:
            return np.empty(0)
        self.align(8)
        values = np.frombuffer(self.buf, self.f8, n, self.pos)
        self.pos += 8 * n
        return values.astype(np.float64, copy=False)


def _malformed(what, raw, exc) -> InputError:
    return InputError(f'{what}_malformed', f'{what} CDR ({len(raw)} bytes) does not decode: '
                      f'{exc}')


def stamp_ns_from_cdr(raw: bytes) -> int:
    """``header.stamp`` [ns] of any message whose first field is a ``std_msgs/Header``, from
    its CDR bytes; :class:`~ffm_dynamics.runtime.inputs.InputError` if they are bad."""
    try:
        return _CdrReader(raw).header_stamp_ns()
    except (ValueError, struct.error) as exc:
        raise _malformed('header', raw, exc) from None


def joint_state_from_cdr(raw: bytes) -> JointStateInput:
    """A ``sensor_msgs/JointState`` from its CDR bytes; ``InputError`` if they are bad."""
    try:
        r = _CdrReader(raw)
        stamp_ns = r.header_stamp_ns()
        r.string()  # header.frame_id
        name = tuple(r.string() for _ in range(r.count()))
        position = r.doubles(r.count())
        velocity = r.doubles(r.count())
        r.doubles(r.count())  # effort: its length is part of a well-formed message
    except (ValueError, struct.error, UnicodeDecodeError) as exc:
        raise _malformed('joint_state', raw, exc) from None
    return JointStateInput(stamp_ns, name, position, velocity)


def base_state_from_cdr(raw: bytes) -> BaseStateInput:
    """A ``nav_msgs/Odometry`` from its CDR bytes; ``InputError`` if they are bad."""
    try:
        r = _CdrReader(raw)
        stamp_ns = r.header_stamp_ns()
        frame_id = r.string()
        r.string()  # child_frame_id: the base frame, which the robot model names
        values = r.doubles(_ODOMETRY_DOUBLES)
    except (ValueError, struct.error, UnicodeDecodeError) as exc:
        raise _malformed('base_state', raw, exc) from None
    return BaseStateInput(stamp_ns, frame_id, values[0:3], values[3:7], values[43:49])


def compiled_joint_state_from_cdr(raw: bytes) -> JointStateInput:
    """:func:`joint_state_from_cdr` in the compiled module: the same input, or the same
    refusal, from the same bytes."""
    try:
        return JointStateInput(*_compiled_joint_state(raw))
    except ValueError as exc:  # UnicodeDecodeError too
        raise _malformed('joint_state', raw, exc) from None


def compiled_base_q_v_from_cdr(raw: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
    """A ``nav_msgs/Odometry``'s CDR bytes as ``(stamp [ns], frame_id, q_base, v_base)``,
    read and checked in the compiled module: what :func:`base_state_from_cdr` then
    :func:`~ffm_dynamics.core.state_from_ros` make of them (q_base (7): position [m] and the
    quaternion xyzw normalised, in ``frame_id``; v_base (6): the twist in the base frame
    [m/s, rad/s]), bit for bit, or the same refusal: ``InputError`` if the bytes are bad,
    :class:`~ffm_dynamics.core.InvalidStateError` (the same reason and message) if the
    state is."""
    try:
        stamp_ns, frame_id, q_base, v_base, refusal = _compiled_base_q_v(raw)
    except ValueError as exc:
        raise _malformed('base_state', raw, exc) from None
    if refusal is not None:
        raise base_state_refusal(*refusal, q_base, v_base)
    return stamp_ns, frame_id, q_base, v_base


class CompiledJointStateReader:
    """``sensor_msgs/JointState`` CDR bytes straight to the arm's joints in model order.

    ``reader`` (the session's :class:`~ffm_dynamics.runtime.inputs.JointStateReader`) holds
    the rule: which message entries are the robot's joints. Once it has matched a list of
    names, the compiled module picks the joints of each message with those very names
    (``JointStatePicker``), without making the names' strings or an index array; any other
    message is read by :func:`compiled_joint_state_from_cdr` and matched by ``reader``.
    """

    def __init__(self, reader: JointStateReader):
        self.reader = reader
        self._pick = (picker := JointStatePicker(len(reader.joint_names))).pick
        self._remember = picker.remember

    def read(self, raw: bytes) -> JointStateInput:
        """The joint state of ``raw``: its ``name`` the reader's ``joint_names`` (the very
        tuple, which :meth:`JointStateReader.read` takes as in model order) and its arrays
        in that order, when the reader matches its names; else as
        :func:`compiled_joint_state_from_cdr` reads it (the reader refuses it when the
        pairing asks, as any joint state). Raises ``InputError`` if the bytes are bad."""
        picked = self._pick(raw)
        if picked is not None:
            return _joint_state_input(picked[0], self.reader.joint_names, picked[1], picked[2])
        joints = compiled_joint_state_from_cdr(raw)
        try:
            positions, velocities = self.reader.read(joints)
        except InputError:
            return joints
        self._remember(joints.name, self.reader.index_for(joints.name).tolist())
        return JointStateInput(joints.stamp_ns, self.reader.joint_names, positions, velocities)
