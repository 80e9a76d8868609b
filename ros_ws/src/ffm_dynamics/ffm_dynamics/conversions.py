"""Messages to arrays and arrays to messages: the one module that knows both.

Conventions (REP 103, SI units): the base state is a ``nav_msgs/Odometry`` whose pose is the
base in the world frame (``header.frame_id``) and whose twist is in the base frame
(``child_frame_id``), which is Pinocchio's free-flyer velocity. Generalized vectors are
ordered ``[base linear (3), base angular (3), arm joints (n)]``.

Large arrays are assigned whole (``array.array`` from the NumPy buffer), never element by
element: the generated message setters accept an ``array.array('d')`` without a per-element
check, which is what keeps a 1 kHz node cheap.
"""

from array import array

import numpy as np
from builtin_interfaces.msg import Time
from ffm_dynamics_msgs.msg import Conditioning, Matrix, ReducedDynamics, SelfMotion
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

__all__ = [
    'InputError', 'JointStateReader', 'base_state_arrays', 'fill_conditioning',
    'fill_reduced_dynamics', 'fill_self_motion', 'joint_state_msg', 'new_outputs',
    'odometry_msg', 'stamp_from_ns', 'stamp_to_ns',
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


class JointStateReader:
    """Pick the arm's joints out of ``sensor_msgs/JointState`` messages by name.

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
            self._names = list(names)
        return self._index

    def read(self, msg: JointState):
        """Return ``(positions, velocities)`` of the arm joints [rad, rad/s] in model order.

        Raises :class:`InputError` for missing joints or arrays whose lengths do not match
        ``name``; NaN and infinities are left to the core's state validation.
        """
        names = msg.name
        count = len(names)
        if len(msg.position) != count or len(msg.velocity) != count:
            raise InputError(
                'joint_state_shape',
                f'joint_states has {count} names, {len(msg.position)} positions and '
                f'{len(msg.velocity)} velocities; position and velocity must match name')
        index = self._index_for(names)
        positions = np.frombuffer(_as_buffer(msg.position), dtype=np.float64)[index]
        velocities = np.frombuffer(_as_buffer(msg.velocity), dtype=np.float64)[index]
        return positions, velocities


def _as_buffer(values):
    """A message's float64 sequence as something ``np.frombuffer`` reads without a copy."""
    return values if isinstance(values, array) else array('d', values)


def base_state_arrays(msg: Odometry):
    """Return ``(position (3) [m], quaternion xyzw (4), twist (6) [m/s, rad/s])``.

    Position and orientation: the base in ``header.frame_id`` (the world). Twist:
    ``[linear; angular]`` in ``child_frame_id`` (the base frame).
    """
    pose = msg.pose.pose
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    position = np.array((pose.position.x, pose.position.y, pose.position.z))
    o = pose.orientation
    quaternion = np.array((o.x, o.y, o.z, o.w))
    twist = np.array((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z))
    return position, quaternion, twist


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


def _fill_matrix(msg: Matrix, values: np.ndarray):
    msg.rows, msg.cols = values.shape
    msg.data = _doubles(values)


def fill_reduced_dynamics(msg: ReducedDynamics, tick, stamp) -> ReducedDynamics:
    """Copy a core ``Tick``'s reduced equations of motion into ``msg``."""
    msg.header.stamp = stamp
    msg.mass = tick.mass
    msg.v_c.x, msg.v_c.y, msg.v_c.z = tick.v_c.tolist()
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
