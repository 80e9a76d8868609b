# SPDX-License-Identifier: Apache-2.0
"""``coordinated_controller``: base attitude and EE poses control on the published dynamics.

DDS glue around :func:`ffm_dynamics.control.law.coordinated_law`, for the ``m`` end
effectors of the robot (in the order of its ``ee_frames``). Inputs (relative names,
reliable, remappable):

- ``ffm_dynamics/reduced_dynamics`` and ``ffm_dynamics/self_motion``: the dynamics node's
  outputs, paired by stamp (one tick: ``Gamma_ext = [Gamma; Z_a^T]``, M_breve, C_breve, mu_K,
  each EE's pose relative to the CoM, the base orientation);
- ``ffm_dynamics/conditioning``: the tier, for the diagnostics;
- ``~/ee_target`` (``geometry_msgs/PoseStamped``): a new target relative to the CoM for the
  EE named by ``header.frame_id`` (one of the robot's EE frames; '' = the first): position in
  world axes [m], orientation R_we,d; also that EE's circle start.

Outputs, stamped with the tick they answer: ``joint_commands`` (``sensor_msgs/JointState``,
efforts by joint name [N m]), ``base_command`` (``geometry_msgs/WrenchStamped``, base frame,
force exactly zero), ``~/state`` (``ffm_dynamics_msgs/ControllerState``), ``/diagnostics``.

The robot parameters are the dynamics node's: the controller reads only the joints' effort
limits from the model. In the frozen tier the feed-forward is dropped (PD and damping stay).
"""

import math
from collections import Counter, OrderedDict
from dataclasses import dataclass

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ffm_dynamics.control.law import (
    Gains,
    ReducedState,
    Target,
    coordinated_law,
    energy,
    rotation_from_quaternion,
)
from ffm_dynamics.control.reference import circle_references
from ffm_dynamics.core import Tier
from ffm_dynamics.ros import qos_overrides, stopping
from ffm_dynamics.ros.params import (
    ROBOT_PARAMETERS,
    UNSET_ARRAY,
    Param,
    ParameterError,
    Type,
    check_changes,
    declare,
    is_unset_array,
    node_or_exit,
    robot_from_values,
    warn_unknown,
)
from ffm_dynamics.ros.spin import spin_until_stopped
from ffm_dynamics.ros.stamps import stamp_to_ns
from ffm_dynamics_msgs.msg import Conditioning, ControllerState, ReducedDynamics, SelfMotion

__all__ = ['CONTROLLER_NODE_PARAMETERS', 'CONTROLLER_PARAMETERS', 'ControllerNode', 'main',
           'reduced_state']

GAIN_NAMES = ('k_base', 'd_base', 'k_position', 'd_position', 'k_orientation',
              'd_orientation', 'd_zeta')


def _quaternion_or_unset(value):
    if is_unset_array(value):
        return None
    norm = math.sqrt(sum(x * x for x in value)) if len(value) == 4 else 0.0
    if math.isfinite(norm) and norm > 0.0:
        return None
    return "a quaternion x y z w (4 finite numbers, not all 0), or [nan] to hold the first tick's"


def _quaternions_or_unset(value):
    if is_unset_array(value):
        return None
    quaternions = [value[i:i + 4] for i in range(0, len(value), 4)]
    if len(value) % 4 == 0 and value and all(_quaternion_or_unset(q) is None
                                             for q in quaternions):
        return None
    return ('a quaternion x y z w per EE (4 m finite numbers, none all 0), or [nan] to hold '
            "the first tick's")


def _positions_or_unset(value):
    if is_unset_array(value) or (value and len(value) % 3 == 0
                                 and all(map(math.isfinite, value))):
        return None
    return "3 finite numbers per EE [m] (3 m), or [nan] to hold the first tick's"


def _gain(name, default, description):
    return Param(name, Type.DOUBLE, default, description, range=(0.0, 1.0e6))


#: The controller's own parameters; only ``feed_forward`` may change at run time.
CONTROLLER_PARAMETERS = (
    _gain('k_base', 100.0, 'base attitude stiffness [N m/rad]'),
    _gain('d_base', 100.0, 'base angular damping [N m s/rad]'),
    _gain('k_position', 400.0, 'EE position stiffness [N/m]'),
    _gain('d_position', 60.0, 'EE linear damping [N s/m]'),
    _gain('k_orientation', 10.0, 'EE orientation stiffness [N m/rad]'),
    _gain('d_orientation', 2.0, 'EE angular damping [N m s/rad]'),
    _gain('d_zeta', 1.0, 'self-motion damping [units of mu_k per s]'),
    Param('feed_forward', Type.BOOL, True, 'apply M_breve a_r + C_breve nu_r + C_c v_c '
          '(dropped in the frozen tier); may change at run time', read_only=False),
    _gain('base_torque_limit', 50.0, 'bound on each axis of the base torque [N m]'),
    Param('base_attitude_target', Type.DOUBLE_ARRAY, UNSET_ARRAY, 'base attitude target '
          "R_wb,d, quaternion x y z w; [nan] = hold the first tick's",
          rule=_quaternion_or_unset),
    Param('ee_position_target', Type.DOUBLE_ARRAY, UNSET_ARRAY, 'EE targets p_ei - p_c, world '
          "axes [m], 3 per EE in ee_frames order (3 m); [nan] = hold the first tick's",
          rule=_positions_or_unset),
    Param('ee_orientation_target', Type.DOUBLE_ARRAY, UNSET_ARRAY, 'EE attitude targets '
          "R_wei,d, quaternion x y z w per EE (4 m); [nan] = hold the first tick's",
          rule=_quaternions_or_unset),
    Param('circle_radius', Type.DOUBLE, 0.0, 'a circle per EE in the world y-z plane through '
          'its target, every other EE mirrored in y [m]; 0 = none', range=(0.0, 10.0)),
    Param('circle_period', Type.DOUBLE, 4.0, 'period of the circle [s]', range=(0.01, 1.0e6)),
    Param('circle_start', Type.DOUBLE, 0.0,
          'time from the first tick to the start of the circle [s]', range=(0.0, 1.0e6)),
    Param('diagnostics_period', Type.DOUBLE, 1.0, 'period of /diagnostics [s]',
          range=(0.01, 3600.0)),
)
#: Everything the controller declares, in order (the robot's: only its effort limits used).
CONTROLLER_NODE_PARAMETERS = ROBOT_PARAMETERS + CONTROLLER_PARAMETERS

#: Base force of the law beyond which it is reported as not zero [N]: u[0:3] is zero to the
#: round-off of a 13-term product of O(100) entries, ~1e-13.
BASE_FORCE_TOLERANCE = 1e-9
#: Ticks waiting for their other half (reduced dynamics or self-motion) [ticks].
_PENDING = 50
QOS = QoSProfile(depth=10)


@dataclass(frozen=True)
class TargetSpec:
    """The targets given by parameters or ``~/ee_target``; None entries (a whole array, or one
    EE's row) hold the first tick's."""

    base_rotation: np.ndarray | None
    ee_positions: list
    """(m) entries: (3,) [m] or None."""
    ee_rotations: list
    """(m) entries: (3, 3) or None."""


def _rotation_or_none(values):
    return None if is_unset_array(values) else rotation_from_quaternion(np.asarray(values))


def _per_ee(values, width, m, name, convert):
    """``m`` entries from a parameter of ``width`` numbers per EE ([nan]: m Nones)."""
    if is_unset_array(values):
        return [None] * m
    if len(values) != width * m:
        raise ParameterError(name, list(values), f'{width} numbers for each of the {m} end '
                             f'effector(s), {width * m} in all, or [nan]')
    return [convert(np.asarray(values[width * i:width * (i + 1)], dtype=float))
            for i in range(m)]


def _vector(v):
    return np.array((v.x, v.y, v.z))


def _matrix(m):
    return np.asarray(m.data, dtype=float).reshape(m.rows, m.cols)


def reduced_state(reduced: ReducedDynamics, self_motion: SelfMotion) -> ReducedState:
    """The law's input from one tick's two messages (``m`` from the EE poses, ``r`` from
    ``SelfMotion.r``)."""
    gamma = _matrix(reduced.gamma)
    r = int(self_motion.r)
    z_a = _matrix(self_motion.z_a).reshape(gamma.shape[1], r)
    poses = reduced.ee_poses_com
    b = reduced.base_orientation
    return ReducedState(
        gamma_ext=np.vstack((gamma, z_a.T)), m_breve=_matrix(reduced.m_breve),
        c_breve=_matrix(reduced.c_breve), c_c=_matrix(reduced.c_c),
        mu_k=_matrix(self_motion.mu_k).reshape(r, r), v_c=_vector(reduced.v_c),
        w_b=_vector(reduced.w_b), nu_e_oplus=np.asarray(reduced.nu_e_oplus, dtype=float),
        zeta=np.asarray(reduced.zeta, dtype=float).reshape(r),
        ee_positions=np.array([_vector(p.position) for p in poses]).reshape(len(poses), 3),
        ee_rotations=np.array([rotation_from_quaternion(
            (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w))
            for p in poses]).reshape(len(poses), 3, 3),
        base_rotation=rotation_from_quaternion((b.x, b.y, b.z, b.w)))


class ControllerNode(Node):
    """The coordinated controller; raises :class:`ffm_dynamics.ros.params.ParameterError`."""

    def __init__(self, **kwargs):
        super().__init__('coordinated_controller', **kwargs)
        p = declare(self, CONTROLLER_NODE_PARAMETERS)
        robot = robot_from_values(p)
        self.gains = Gains(**{name: p[name] for name in GAIN_NAMES})
        self.feed_forward = p['feed_forward']
        self.base_torque_limit = p['base_torque_limit']
        self.circle = (p['circle_radius'], p['circle_period'], p['circle_start'])
        self.ee_frames = list(robot.ee_frames)
        m = len(self.ee_frames)
        self.spec = TargetSpec(
            _rotation_or_none(p['base_attitude_target']),
            _per_ee(p['ee_position_target'], 3, m, 'ee_position_target', lambda x: x),
            _per_ee(p['ee_orientation_target'], 4, m, 'ee_orientation_target',
                    rotation_from_quaternion))
        self.effort_limit = np.asarray(robot.model.effortLimit[6:], dtype=float)
        self.joint_names = list(robot.joint_names)
        self.base_frame = robot.base_frame
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.target = None  # (base R, EE p (m, 3), EE R (m, 3, 3)) fixed on the first tick
        self.first_stamp_ns = None
        self.tier = None
        self.counts = Counter()
        self.last = None  # the last Command
        self.largest_base_force = 0.0
        self._frozen_in_window = 0  # frozen ticks since the last diagnostics
        self._pending = {'reduced': OrderedDict(), 'self_motion': OrderedDict()}
        self._state_msg = ControllerState()
        self._state_msg.header.frame_id = 'world'

        # Every topic but /diagnostics takes the user's QoS overrides (ros/qos_overrides.py):
        # a node's outputs made best effort are then taken best effort here too.
        self.joint_pub = qos_overrides.publisher(self, JointState, 'joint_commands', QOS)
        self.base_pub = qos_overrides.publisher(self, WrenchStamped, 'base_command', QOS)
        self.state_pub = qos_overrides.publisher(self, ControllerState, '~/state', QOS)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        qos_overrides.subscription(self, ReducedDynamics, 'ffm_dynamics/reduced_dynamics',
                                   lambda m: self._on_half('reduced', m), QOS)
        qos_overrides.subscription(self, SelfMotion, 'ffm_dynamics/self_motion',
                                   lambda m: self._on_half('self_motion', m), QOS)
        qos_overrides.subscription(self, Conditioning, 'ffm_dynamics/conditioning',
                                   self._on_conditioning, QOS)
        qos_overrides.subscription(self, PoseStamped, '~/ee_target', self._on_target, QOS)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        warn_unknown(self, overrides=True)
        self.get_logger().info(f'{robot.source}: end effectors {self.ee_frames}, gains '
                               f'{self.gains}, feed-forward {self.feed_forward}, circle '
                               f'{self.circle}')

    def _on_set_parameters(self, parameters):
        verdict = check_changes(CONTROLLER_NODE_PARAMETERS, parameters)
        if not verdict.successful:
            return verdict
        for parameter in parameters:
            if parameter.name == 'feed_forward':
                self.feed_forward = bool(parameter.value)
        return verdict

    def _on_conditioning(self, msg: Conditioning):
        self.tier = Tier(msg.tier)

    def _on_target(self, msg: PoseStamped):
        o, position = msg.pose.orientation, _vector(msg.pose.position)
        quat = np.array((o.x, o.y, o.z, o.w))
        frame = msg.header.frame_id or self.ee_frames[0]
        if frame not in self.ee_frames:
            self.counts['target_refused'] += 1
            self.get_logger().warning(f'ee_target refused: frame_id {frame!r} is not one of '
                                      f'the end effectors {self.ee_frames}')
            return
        if not (np.isfinite(position).all() and np.isfinite(quat).all()
                and np.linalg.norm(quat) > 0.0):
            self.counts['target_refused'] += 1
            self.get_logger().warning(f'ee_target refused: not finite or a zero quaternion: '
                                      f'{position.tolist()} {quat.tolist()}')
            return
        i = self.ee_frames.index(frame)
        rotation = rotation_from_quaternion(quat)
        self.spec.ee_positions[i], self.spec.ee_rotations[i] = position, rotation
        if self.target is not None:
            self.target[1][i], self.target[2][i] = position, rotation
        self.counts['targets'] += 1

    def _on_half(self, which, msg):
        """Keep one half of a tick; run the law when its other half is in."""
        stamp_ns = stamp_to_ns(msg.header.stamp)
        other = self._pending['self_motion' if which == 'reduced' else 'reduced']
        match = other.pop(stamp_ns, None)
        if match is None:
            mine = self._pending[which]
            mine[stamp_ns] = msg
            while len(mine) > _PENDING:
                mine.popitem(last=False)
                self.counts['unpaired'] += 1
            return
        reduced, self_motion = (msg, match) if which == 'reduced' else (match, msg)
        self._control(reduced, self_motion, stamp_ns)

    def _current_target(self, state: ReducedState, stamp_ns: int) -> Target:
        if self.target is None:
            spec = self.spec
            self.first_stamp_ns = stamp_ns
            self.target = (
                state.base_rotation if spec.base_rotation is None else spec.base_rotation,
                np.array([state.ee_positions[i] if p is None else p
                          for i, p in enumerate(spec.ee_positions)]),
                np.array([state.ee_rotations[i] if r is None else r
                          for i, r in enumerate(spec.ee_rotations)]))
        base_rotation, starts, ee_rotations = self.target
        radius, period, begin = self.circle
        t = (stamp_ns - self.first_stamp_ns) * 1e-9 - begin
        positions, velocities, accelerations = circle_references(starts, radius, period, t)
        return Target(base_rotation, positions, ee_rotations, velocities, accelerations)

    def _control(self, reduced, self_motion, stamp_ns):
        state = reduced_state(reduced, self_motion)
        if state.m != len(self.ee_frames):
            self.counts['wrong_ee_count'] += 1
            self.get_logger().error(
                f'a tick with {state.m} end effector(s), the controller has '
                f'{len(self.ee_frames)} {self.ee_frames}: no command (same robot parameters '
                'as the dynamics node?)', throttle_duration_sec=5.0)
            return
        target = self._current_target(state, stamp_ns)
        frozen = bool(self_motion.frozen)
        command = coordinated_law(state, target, self.gains,
                                  feed_forward=self.feed_forward and not frozen,
                                  effort_limit=self.effort_limit,
                                  base_torque_limit=self.base_torque_limit)
        stamp = reduced.header.stamp
        joints = JointState(name=self.joint_names, effort=command.joint_torques.tolist())
        joints.header.stamp = stamp
        wrench = WrenchStamped()
        wrench.header.stamp = stamp
        wrench.header.frame_id = self.base_frame
        t = wrench.wrench.torque
        t.x, t.y, t.z = command.base_torque.tolist()
        self.joint_pub.publish(joints)
        self.base_pub.publish(wrench)
        self._publish_state(command, state, target, frozen, stamp)
        self.counts['ticks'] += 1
        self.counts['frozen_ticks'] += frozen
        self._frozen_in_window += frozen
        clipped = int(command.clipped.sum())
        self.counts['clipped_ticks'] += clipped > 0
        self.largest_base_force = max(self.largest_base_force, command.base_force_residual)
        self.last = command

    def _publish_state(self, command, state, target, frozen, stamp):
        msg = self._state_msg
        msg.header.stamp = stamp
        msg.position_error = command.position_error.ravel().tolist()
        msg.orientation_error = command.orientation_error.ravel().tolist()
        msg.base_error = command.base_error.tolist()
        f = msg.base_force
        f.x, f.y, f.z = command.u[:3].tolist()
        msg.energy = energy(state, target, self.gains)
        msg.feed_forward = command.feed_forward
        msg.frozen = frozen
        msg.clipped = int(command.clipped.sum())
        msg.w_hat = command.w_hat.tolist()
        self.state_pub.publish(msg)

    def _publish_diagnostics(self):
        level, message = DiagnosticStatus.OK, 'tracking'
        values = [('ticks', str(self.counts['ticks'])),
                  ('feed_forward', str(self.feed_forward).lower()),
                  ('tier', self.tier.name if self.tier is not None else 'none'),
                  ('base_force_max_n', f'{self.largest_base_force:.3g}'),
                  ('clipped_ticks', str(self.counts['clipped_ticks'])),
                  ('frozen_ticks', str(self.counts['frozen_ticks'])),
                  ('unpaired', str(self.counts['unpaired'])),
                  ('wrong_ee_count', str(self.counts['wrong_ee_count'])),
                  ('targets', str(self.counts['targets'])),
                  ('target_refused', str(self.counts['target_refused']))]
        command = self.last
        if command is None:
            level, message = DiagnosticStatus.WARN, 'no tick of the dynamics node yet'
        else:
            base = 2.0 * math.asin(min(1.0, float(np.linalg.norm(command.base_error))))
            for frame, dp, eps in zip(self.ee_frames, command.position_error,
                                      command.orientation_error):
                angle = 2.0 * math.asin(min(1.0, float(np.linalg.norm(eps))))
                values += [(f'{frame}_position_error_m', f'{np.linalg.norm(dp):.3g}'),
                           (f'{frame}_orientation_error_rad', f'{angle:.3g}')]
            values.append(('base_attitude_error_rad', f'{base:.3g}'))
            if self.largest_base_force > BASE_FORCE_TOLERANCE:
                level = DiagnosticStatus.ERROR
                message = (f'base force of the law {self.largest_base_force:.3g} N is not zero'
                           ' to round-off')
            elif self._frozen_in_window:
                level, message = DiagnosticStatus.WARN, (
                    f'frozen tier on {self._frozen_in_window} tick(s): feed-forward dropped, '
                    'PD and damping only')
            elif command.clipped.any():
                level, message = DiagnosticStatus.WARN, (
                    f'{int(command.clipped.sum())} torque(s) clipped to their limits')
            elif self.tier == Tier.DAMPED:
                level, message = DiagnosticStatus.WARN, 'damped tier: control continues'
        self._frozen_in_window = 0
        status = DiagnosticStatus(level=level, name=f'{self.get_name()}: coordinated control',
                                  message=message, hardware_id=self.base_frame,
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)


def main(args=None):
    """``ros2 run ffm_dynamics coordinated_controller``: exit 2 with one line for a bad
    parameter."""
    stop = stopping.init(args=args)
    node = node_or_exit('coordinated_controller', ControllerNode)
    try:
        spin_until_stopped(node, stop)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
