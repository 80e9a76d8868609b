"""Messages to arrays and arrays to messages: the one module that knows both.

Conventions (REP 103, SI units): the base state is a ``nav_msgs/Odometry`` whose pose is the
base in the world frame (``header.frame_id``) and whose twist is in the base frame
(``child_frame_id``), which is Pinocchio's free-flyer velocity. Generalized vectors are
ordered ``[base linear (3), base angular (3), arm joints (n)]``.

Inputs are read into :class:`JointStateInput` and :class:`BaseStateInput`, from message
objects (``*_from_msg``) or straight from the CDR bytes a subscription takes (``*_from_cdr``):
building the Python message objects costs more than the rest of the input path at 1 kHz.

Large arrays are assigned whole (``array.array`` from the NumPy buffer), never element by
element: the generated message setters accept an ``array.array('d')`` without a per-element
check, which is what keeps a 1 kHz node cheap.
"""

import struct
from array import array
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

__all__ = [
    'BaseStateInput', 'InputError', 'JointStateInput', 'JointStateReader',
    'base_state_from_cdr', 'base_state_from_msg', 'fill_conditioning', 'fill_reduced_dynamics',
    'fill_self_motion', 'joint_state_from_cdr', 'joint_state_from_msg', 'joint_state_msg',
    'new_outputs', 'odometry_msg', 'stamp_from_ns', 'stamp_ns_from_cdr', 'stamp_to_ns',
]


class InputError(ValueError):
    """An input message that cannot be used; ``reason`` is a short code counted by the node."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason


def stamp_to_ns(stamp) -> int:
    """``builtin_interfaces/Time`` to integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_from_ns(ns: int) -> Time:
    """Integer nanoseconds to ``builtin_interfaces/Time``."""
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _doubles(values) -> array:
    """A NumPy array (any shape) as ``array('d')``, row-major, in one copy."""
    return array('d', np.ascontiguousarray(values, dtype=np.float64).tobytes())


@dataclass(frozen=True, slots=True)
class JointStateInput:
    """What the node uses of a ``sensor_msgs/JointState``: names and float64 arrays."""

    stamp_ns: int
    """``header.stamp`` [ns]."""
    name: tuple
    position: np.ndarray
    """[rad or m], one per name (unchecked here: :class:`JointStateReader` checks)."""
    velocity: np.ndarray
    """[rad/s or m/s]."""


@dataclass(frozen=True, slots=True)
class BaseStateInput:
    """What the node uses of a ``nav_msgs/Odometry`` base state."""

    stamp_ns: int
    """``header.stamp`` [ns]."""
    frame_id: str
    """The world frame the pose is in."""
    position: np.ndarray
    """(3,) base origin in ``frame_id`` [m]."""
    quaternion: np.ndarray
    """(4,) base orientation in ``frame_id``, x y z w."""
    twist: np.ndarray
    """(6,) ``[linear; angular]`` in the base frame (``child_frame_id``) [m/s, rad/s]."""


def joint_state_from_msg(msg: JointState) -> JointStateInput:
    """A ``sensor_msgs/JointState`` object (rclpy's, or a bag reader's with the same fields)."""
    return JointStateInput(stamp_to_ns(msg.header.stamp), tuple(msg.name),
                           np.asarray(msg.position, dtype=np.float64),
                           np.asarray(msg.velocity, dtype=np.float64))


def base_state_from_msg(msg: Odometry) -> BaseStateInput:
    """A ``nav_msgs/Odometry`` object: pose in ``header.frame_id``, twist in the base frame."""
    pose = msg.pose.pose
    p, o = pose.position, pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return BaseStateInput(stamp_to_ns(msg.header.stamp), msg.header.frame_id,
                          np.array((p.x, p.y, p.z)), np.array((o.x, o.y, o.z, o.w)),
                          np.array((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)))


# CDR (OMG XCDR version 1, what the ROS 2 middlewares put on the wire and rosbag2 stores):
# a 4-byte encapsulation header, then the fields in order, each aligned to its own size
# (at most 8) counted from the end of the header; a string is a uint32 length counting its
# NUL, then the bytes; a sequence is a uint32 count, then the elements (an empty one has no
# padding). Odometry's tail is 85 doubles in one run: pose (7), its covariance (36), twist
# (6), its covariance (36).
# The readers of each byte order, by encapsulation id: (uint32, stamp (int32, uint32), float64).
_FORMATS = {encapsulation: (struct.Struct(endian + 'I'), struct.Struct(endian + 'iI'),
                            np.dtype(endian + 'f8'))
            for encapsulation, endian in ((b'\x00\x01', '<'), (b'\x00\x00', '>'))}
_ODOMETRY_DOUBLES = 7 + 36 + 6 + 36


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
    its CDR bytes; :class:`InputError` if they are bad."""
    try:
        return _CdrReader(raw).header_stamp_ns()
    except (ValueError, struct.error) as exc:
        raise _malformed('header', raw, exc) from None


def joint_state_from_cdr(raw: bytes) -> JointStateInput:
    """A ``sensor_msgs/JointState`` from its CDR bytes; :class:`InputError` if they are bad."""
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
    """A ``nav_msgs/Odometry`` from its CDR bytes; :class:`InputError` if they are bad."""
    try:
        r = _CdrReader(raw)
        stamp_ns = r.header_stamp_ns()
        frame_id = r.string()
        r.string()  # child_frame_id: the base frame, which the robot model names
        values = r.doubles(_ODOMETRY_DOUBLES)
    except (ValueError, struct.error, UnicodeDecodeError) as exc:
        raise _malformed('base_state', raw, exc) from None
    return BaseStateInput(stamp_ns, frame_id, values[0:3], values[3:7], values[43:49])


class JointStateReader:
    """Pick the arm's joints out of joint states by name.

    Joints may come in any order and extra joints are ignored; the index map is cached for
    the last name list seen, so a publisher that keeps its order costs one comparison.
    """

    def __init__(self, joint_names):
        self.joint_names = tuple(joint_names)
        self._names = None
        self._index = None

    def _index_for(self, names):
        if names != self._names:
            lookup = {name: i for i, name in enumerate(names)}
            missing = [name for name in self.joint_names if name not in lookup]
            if missing:
                raise InputError(
                    'joint_state_missing_joint',
                    f'joint_states lacks joint(s) {missing}; expected {list(self.joint_names)}'
                    f', got {list(names)}')
            if len(lookup) != len(names):
                raise InputError('joint_state_shape', f'joint_states repeats a name: {names}')
            self._index = np.fromiter((lookup[n] for n in self.joint_names), dtype=np.intp)
            self._names = names
        return self._index

    def read(self, joints: JointStateInput):
        """Return ``(positions, velocities)`` of the arm joints [rad, rad/s] in model order.

        Raises :class:`InputError` for missing joints or arrays whose lengths do not match
        ``name``; NaN and infinities are left to the core's state validation.
        """
        count = len(joints.name)
        if len(joints.position) != count or len(joints.velocity) != count:
            raise InputError(
                'joint_state_shape',
                f'joint_states has {count} names, {len(joints.position)} positions and '
                f'{len(joints.velocity)} velocities; position and velocity must match name')
        index = self._index_for(joints.name)
        return joints.position[index], joints.velocity[index]


def joint_state_msg(names, positions, velocities, efforts, stamp) -> JointState:
    """A ``sensor_msgs/JointState`` [rad, rad/s, N m] stamped ``stamp`` (a ``Time``)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = _doubles(positions)
    msg.velocity = _doubles(velocities)
    msg.effort = _doubles(efforts)
    return msg


def odometry_msg(position, quaternion_xyzw, twist_linear_base, twist_angular_base, stamp,
                 frame_id, child_frame_id) -> Odometry:
    """A ``nav_msgs/Odometry``: pose of ``child_frame_id`` in ``frame_id`` [m], twist in
    ``child_frame_id`` [m/s, rad/s]. Covariances are left at zero (unknown)."""
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = (float(x) for x in position)
    o.x, o.y, o.z, o.w = (float(x) for x in quaternion_xyzw)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = (float(x) for x in twist_linear_base)
    ang.x, ang.y, ang.z = (float(x) for x in twist_angular_base)
    return msg


def new_outputs(joint_names, base_frame: str, world_frame: str):
    """The three output messages, made once and refilled every tick.

    ``Conditioning`` and ``SelfMotion`` carry ``base_frame`` (generalized coordinates with the
    base twist in the base frame); ``ReducedDynamics`` carries ``world_frame``, the frame of
    ``v_c`` (``nu_e_oplus`` is in the end-effector frame, as its comment says).
    """
    conditioning = Conditioning()
    conditioning.header.frame_id = base_frame
    self_motion = SelfMotion()
    self_motion.header.frame_id = base_frame
    self_motion.joint_names = list(joint_names)
    reduced = ReducedDynamics()
    reduced.header.frame_id = world_frame
    return conditioning, self_motion, reduced


def fill_conditioning(msg: Conditioning, tick, stamp) -> Conditioning:
    """Copy a core ``Tick``'s conditioning fields into ``msg``."""
    msg.header.stamp = stamp
    msg.sigma_g = tick.sigma_g
    msg.sigma_max = tick.sigma_max
    msg.kappa = tick.kappa
    msg.sigma_min_j = tick.sigma_min_j
    msg.tier = int(tick.tier)
    msg.lambda_j = tick.lambda_j
    msg.sigma_c2 = tick.sigma_c2
    msg.sigma_c3 = tick.sigma_c3
    msg.ticks_in_tier = min(tick.ticks_in_tier, 0xFFFFFFFF)
    return msg


def fill_self_motion(msg: SelfMotion, tick, stamp) -> SelfMotion:
    """Copy a core ``Tick``'s self-motion fields into ``msg`` (arrays empty for n = 6)."""
    msg.header.stamp = stamp
    msg.n_hat = _doubles(tick.n_hat)
    msg.k_hat = _doubles(tick.k_hat)
    msg.z_a = _doubles(tick.z_a)
    msg.mu_k = tick.mu_k
    msg.frozen = tick.frozen
    msg.ruler_alignment = tick.ruler_alignment
    return msg


def _quaternion_xyzw(rotation: np.ndarray) -> list:
    """Unit quaternion x y z w (w >= 0) of a rotation matrix."""
    xyzw = pin.Quaternion(rotation).normalized().coeffs()
    return (xyzw if xyzw[3] >= 0.0 else -xyzw).tolist()


def _fill_matrix(msg: Matrix, values: np.ndarray):
    msg.rows, msg.cols = values.shape
    msg.data = _doubles(values)


def fill_reduced_dynamics(msg: ReducedDynamics, tick, stamp, base) -> ReducedDynamics:
    """Copy a core ``Tick``'s reduced equations of motion into ``msg``; ``base`` is the
    ``(q_base, v_base)`` the tick used (:attr:`~ffm_dynamics.pairing.InputPairing.tick_base`)."""
    q_base, v_base = base
    msg.header.stamp = stamp
    msg.mass = tick.mass
    msg.v_c.x, msg.v_c.y, msg.v_c.z = tick.v_c.tolist()
    msg.w_b.x, msg.w_b.y, msg.w_b.z = v_base[3:6].tolist()
    position, orientation = msg.ee_pose_com.position, msg.ee_pose_com.orientation
    position.x, position.y, position.z = tick.ee_position_com.tolist()
    orientation.x, orientation.y, orientation.z, orientation.w = _quaternion_xyzw(
        tick.ee_rotation)
    base_q = msg.base_orientation
    base_q.x, base_q.y, base_q.z, base_q.w = q_base[3:7].tolist()
    msg.nu_e_oplus = tick.nu_e_oplus
    msg.zeta = tick.zeta
    _fill_matrix(msg.gamma, tick.gamma)
    _fill_matrix(msg.gamma_dot, tick.gamma_ext_dot)
    _fill_matrix(msg.m_hat, tick.m_hat)
    _fill_matrix(msg.c_hat, tick.c_hat)
    _fill_matrix(msg.m_breve, tick.m_breve)
    _fill_matrix(msg.c_breve, tick.c_breve)
    _fill_matrix(msg.c_c, tick.c_c)
    msg.decoupling_residual = tick.decoupling_residual
    return msg
