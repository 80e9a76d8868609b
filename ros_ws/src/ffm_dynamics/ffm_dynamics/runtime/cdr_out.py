# SPDX-License-Identifier: Apache-2.0
"""The node's three outputs written straight from a core ``Tick`` as CDR bytes.

The writing side of :mod:`ffm_dynamics.runtime.cdr`, with ``struct`` and NumPy only (no ROS
module): what rclpy publishes as serialized bytes and a bag stores. Each output's layout (XCDR1: a
4-byte encapsulation header, then the fields in order, each aligned to its own size counted
from the end of the header) is fixed by its frame id, the joint names, the EE frames and the
shapes of the tick's arrays (sized by m and r), which one core keeps for good. So a layout is
made once, on the first tick, with its constant parts (strings, sequence lengths, matrix sizes,
r) written into a buffer that every later tick reuses: a tick packs each run of scalars with
one ``struct.pack_into`` and copies each array into a NumPy view of the buffer. Padding bytes
stay zero.

Byte order: the host's by default, as Fast CDR (rmw_fastrtps) writes, little-endian on every
ROS 2 platform; XCDR1 lets the writer choose, and a reader follows the encapsulation id.

Generalized vectors are ordered ``[base linear (3), base angular (3), arm joints (n)]``, base
twist in the base frame; matrices are row-major (``Matrix.msg``). End effectors are in the
order of the tick's ``ee_frames``.
"""

import struct
import sys

import numpy as np
import pinocchio as pin

__all__ = ['OutputWriter']

_ENCAPSULATION = {'little': b'\x00\x01\x00\x00', 'big': b'\x00\x00\x00\x00'}
_ENDIAN = {'little': '<', 'big': '>'}
# Sizes (and so alignments) of the XCDR1 primitives used, by struct code: float64, int32,
# uint32, uint8, bool.
_SIZES = {'d': 8, 'i': 4, 'I': 4, 'B': 1, '?': 1}
_NS = 1_000_000_000
_UINT32_MAX = 0xFFFFFFFF


class _Layout:
    """A message laid out field by field: constant parts written, the others reserved (zero).

    Offsets are into :attr:`buf`, the encapsulation header included. Views are made by
    :meth:`views` once the layout is complete (a bytearray with views cannot grow).
    """

    def __init__(self, byte_order: str):
        self.endian = _ENDIAN[byte_order]
        self.buf = bytearray(_ENCAPSULATION[byte_order])
        self._u32 = struct.Struct(self.endian + 'I')
        self._arrays = []

    def _align(self, size: int):
        self.buf += bytes(-(len(self.buf) - 4) % size)

    def scalars(self, codes: str):
        """Reserve primitive fields in a row (``codes`` of :data:`_SIZES`); return the bound
        ``pack_into`` of a Struct that writes them and their padding, and its offset."""
        self._align(_SIZES[codes[0]])
        offset, fmt = len(self.buf), self.endian
        for code in codes:
            pad = -(len(self.buf) - 4) % _SIZES[code]
            fmt += 'x' * pad + code
            self.buf += bytes(pad + _SIZES[code])
        return struct.Struct(fmt).pack_into, offset

    def header(self, frame_id: str):
        """``std_msgs/Header``: ``frame_id`` written, the stamp reserved (see :meth:`scalars`)."""
        stamp = self.scalars('iI')
        self.string(frame_id)
        return stamp

    def count(self, n: int):
        """A sequence's length."""
        self._align(4)
        self.buf += self._u32.pack(n)

    def string(self, text: str):
        data = text.encode() + b'\0'
        self.count(len(data))
        self.buf += data

    def strings(self, texts):
        self.count(len(texts))
        for text in texts:
            self.string(text)

    def doubles(self, shape):
        """Reserve a float64 array of ``shape`` (a fixed-size array: no length written)."""
        size = int(np.prod(shape, dtype=np.int64))
        if size:
            self._align(8)
        self._arrays.append((len(self.buf), shape))
        self.buf += bytes(8 * size)

    def sequence(self, shape):
        """Reserve a ``float64[]`` of ``shape``'s size, its length written."""
        self.count(int(np.prod(shape, dtype=np.int64)))
        self.doubles(shape)

    def matrix(self, shape):
        """Reserve an ``ffm_dynamics_msgs/Matrix`` of ``shape``, rows and cols written."""
        self.count(shape[0])
        self.count(shape[1])
        self.sequence(shape)

    def views(self) -> list:
        """Writable NumPy views of the reserved arrays, shaped as reserved, in that order."""
        dtype = np.dtype(self.endian + 'f8')
        return [np.frombuffer(self.buf, dtype, int(np.prod(shape, dtype=np.int64)),
                              offset).reshape(shape)
                for offset, shape in self._arrays]


class _Conditioning:
    """``ffm_dynamics_msgs/Conditioning`` (its per-EE arrays sized by the tick's m)."""

    def __init__(self, tick, frame_id: str, byte_order: str):
        layout = _Layout(byte_order)
        self.stamp = layout.header(frame_id)
        self.values = layout.scalars('ddddBdddI')
        layout.strings(tick.ee_frames)
        layout.sequence(tick.ee_sigma_block.shape)
        layout.sequence(tick.ee_sigma_held.shape)
        self.limiting = layout.scalars('I')
        self.buf = layout.buf
        self.sigma_block, self.sigma_held = layout.views()

    def write(self, tick, sec: int, nanosec: int) -> bytes:
        buf = self.buf
        pack, offset = self.stamp
        pack(buf, offset, sec, nanosec)
        pack, offset = self.values
        pack(buf, offset, tick.sigma_g, tick.sigma_max, tick.kappa, tick.sigma_min_j,
             tick.tier, tick.lambda_j, tick.sigma_c2, tick.sigma_c3,
             min(tick.ticks_in_tier, _UINT32_MAX))
        self.sigma_block[...] = tick.ee_sigma_block
        self.sigma_held[...] = tick.ee_sigma_held
        pack, offset = self.limiting
        pack(buf, offset, tick.limiting_ee)
        return bytes(buf)


class _SelfMotion:
    """``ffm_dynamics_msgs/SelfMotion``: the basis as matrices of r columns (none for r = 0,
    as the tick's are)."""

    def __init__(self, tick, frame_id: str, joint_names, byte_order: str):
        layout = _Layout(byte_order)
        self.stamp = layout.header(frame_id)
        layout.strings(joint_names)
        self.r = layout.scalars('I')
        for array in (tick.n_basis, tick.k_basis, tick.z_basis, tick.mu_k_matrix):
            layout.matrix(array.shape)
        layout.sequence(tick.zetas.shape)
        self.values = layout.scalars('?d')
        self.buf = layout.buf
        self.n_hat, self.k_hat, self.z_a, self.mu_k, self.zeta = layout.views()
        pack, offset = self.r
        pack(self.buf, offset, tick.r)

    def write(self, tick, sec: int, nanosec: int) -> bytes:
        buf = self.buf
        pack, offset = self.stamp
        pack(buf, offset, sec, nanosec)
        self.n_hat[...] = tick.n_basis
        self.k_hat[...] = tick.k_basis
        self.z_a[...] = tick.z_basis
        self.mu_k[...] = tick.mu_k_matrix
        self.zeta[...] = tick.zetas
        pack, offset = self.values
        pack(buf, offset, tick.frozen, tick.ruler_sigma_min)
        return bytes(buf)


# ReducedDynamics' matrices, in the message's order: (field, the Tick's array).
_MATRICES = (('gamma', 'gamma'), ('gamma_dot', 'gamma_ext_dot'), ('m_hat', 'm_hat'),
             ('c_hat', 'c_hat'), ('m_breve', 'm_breve'), ('c_breve', 'c_breve'),
             ('c_c', 'c_c'))


def _quaternion_xyzw(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion x y z w (w >= 0) of a rotation matrix."""
    xyzw = pin.Quaternion(rotation).normalized().coeffs()
    return xyzw if xyzw[3] >= 0.0 else -xyzw


class _ReducedDynamics:
    """``ffm_dynamics_msgs/ReducedDynamics``."""

    def __init__(self, tick, frame_id: str, byte_order: str):
        layout = _Layout(byte_order)
        self.frame_id = frame_id
        self.stamp = layout.header(frame_id)
        self.mass = layout.scalars('d')
        layout.doubles((3,))  # v_c (geometry_msgs/Vector3)
        layout.doubles((3,))  # w_b (geometry_msgs/Vector3)
        # ee_poses_com: m geometry_msgs/Pose, each a Point then a Quaternion (x y z w), seven
        # float64 in a row with no padding between them.
        layout.count(len(tick.ee_frames))
        layout.doubles((len(tick.ee_frames), 7))
        layout.doubles((4,))  # base_orientation (x y z w)
        layout.sequence(tick.nu_e_oplus.shape)
        layout.sequence(tick.zetas.shape)
        for _, name in _MATRICES:
            layout.matrix(getattr(tick, name).shape)
        self.residual = layout.scalars('d')
        self.buf = layout.buf
        (self.v_c, self.w_b, self.ee_poses, self.base_orientation, self.nu_e_oplus,
         self.zeta, *self.matrices) = layout.views()
        self.sources = tuple(name for _, name in _MATRICES)

    def write(self, tick, sec: int, nanosec: int, q_base, v_base) -> bytes:
        buf = self.buf
        pack, offset = self.stamp
        pack(buf, offset, sec, nanosec)
        pack, offset = self.mass
        pack(buf, offset, tick.mass)
        self.v_c[...] = tick.v_c
        self.w_b[...] = v_base[3:6]
        poses = self.ee_poses
        poses[:, 0:3] = tick.ee_positions_com
        for pose, rotation in zip(poses, tick.ee_rotations):
            pose[3:7] = _quaternion_xyzw(rotation)
        self.base_orientation[...] = q_base[3:7]
        self.nu_e_oplus[...] = tick.nu_e_oplus
        self.zeta[...] = tick.zetas
        for view, name in zip(self.matrices, self.sources):
            view[...] = getattr(tick, name)
        pack, offset = self.residual
        pack(buf, offset, tick.decoupling_residual)
        return bytes(buf)


class OutputWriter:
    """The three outputs of one core's ticks as CDR bytes, for a publisher or a bag.

    ``Conditioning`` and ``SelfMotion`` carry ``base_frame`` (generalized coordinates with the
    base twist in the base frame), ``SelfMotion`` the arm's ``joint_names``;
    ``ReducedDynamics`` carries the world frame it is given (the frame of ``v_c``). Stamps
    are integer nanoseconds, written as ``builtin_interfaces/Time``. Every tick handed to one
    writer must come from one core (its arrays keep their shapes); each call returns new
    bytes and reuses the writer's buffer.
    """

    def __init__(self, joint_names, base_frame: str, *, byte_order: str = sys.byteorder):
        if byte_order not in _ENCAPSULATION:
            raise ValueError(f"byte_order {byte_order!r} is not 'little' or 'big'")
        self.joint_names = tuple(joint_names)
        self.base_frame = base_frame
        self.byte_order = byte_order
        self._conditioning = None
        self._self_motion = None
        self._reduced = None

    def conditioning(self, tick, stamp_ns: int) -> bytes:
        """``Conditioning`` of ``tick``, stamped ``stamp_ns`` [ns]."""
        if self._conditioning is None:
            self._conditioning = _Conditioning(tick, self.base_frame, self.byte_order)
        return self._conditioning.write(tick, *divmod(stamp_ns, _NS))

    def self_motion(self, tick, stamp_ns: int) -> bytes:
        """``SelfMotion`` of ``tick``, stamped ``stamp_ns`` [ns]."""
        if self._self_motion is None:
            self._self_motion = _SelfMotion(tick, self.base_frame, self.joint_names,
                                            self.byte_order)
        return self._self_motion.write(tick, *divmod(stamp_ns, _NS))

    def reduced_dynamics(self, tick, stamp_ns: int, world_frame: str, q_base: np.ndarray,
                         v_base: np.ndarray) -> bytes:
        """``ReducedDynamics`` of ``tick``, stamped ``stamp_ns`` [ns], in ``world_frame``.

        ``q_base`` (position [m], quaternion xyzw; 7) and ``v_base`` (twist in the base frame
        [m/s, rad/s]; 6) are the base state the tick was computed with
        (:attr:`ffm_dynamics.runtime.session.Served.q_base`, ``v_base``): they give
        ``base_orientation`` and ``w_b``.
        """
        if self._reduced is None or self._reduced.frame_id != world_frame:
            self._reduced = _ReducedDynamics(tick, world_frame, self.byte_order)
        return self._reduced.write(tick, *divmod(stamp_ns, _NS), q_base, v_base)
