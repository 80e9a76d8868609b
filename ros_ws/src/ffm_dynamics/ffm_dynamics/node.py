"""The reduced-dynamics node: joint and base states in, the core's Tick out on typed topics.

Inputs (relative names, remappable), best effort so that both reliable and best-effort
publishers match:

- ``joint_states`` (``sensor_msgs/JointState``): arm joints by name, any order, extra joints
  ignored; position [rad] and velocity [rad/s] used.
- ``base_state`` (``nav_msgs/Odometry``): base pose in the world, twist in the base frame
  (``child_frame_id``), i.e. Pinocchio's free-flyer velocity.

Outputs, reliable, every tick: ``~/conditioning``, ``~/self_motion``, ``~/reduced_dynamics``
(every ``reduced_dynamics_decimation``-th tick), each stamped with the joint state the tick
used; ``/diagnostics`` every ``diagnostics_period``. All numbers are the core's
(:mod:`ffm_dynamics.core`): the node only validates, converts and publishes. Inputs are
paired by :mod:`ffm_dynamics.pairing` (shared with ``ffm-analyze``) and, in the default tick
mode, served by the lean loop of :mod:`ffm_dynamics.spin`.
"""

import gc
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)
from sensor_msgs.msg import JointState

from .conversions import (InputError, base_state_from_cdr, fill_conditioning,
                          fill_reduced_dynamics, fill_self_motion, joint_state_from_cdr,
                          new_outputs, stamp_from_ns)
from .core import DynamicsCore, InvalidStateError
from .core import ParameterError as CoreParameterError
from .health import Health
from .pairing import InputPairing
from . import stopping
from .realtime import request_cpu_dma_latency, set_fifo_priority
from .spin import spin_until_stopped, spin_with_fast_inputs
from .params import (THRESHOLD_NAMES, ParameterError, declare_dynamics_parameters,
                     declare_robot_parameters, load_robot_from_parameters,
                     read_dynamics_parameters, threshold_error)
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion

__all__ = ['DynamicsNode', 'main']

# High-rate state inputs: best effort matches reliable and best-effort publishers alike. A
# depth of 500 keeps every input of a 0.5 s gap at 1 kHz, so that no tick is lost to a stall
# of the node (a loaded two-core machine sees stalls of 50 ms) or to Fast DDS holding
# deliveries for 333 ms after start-up and then handing them over at once (seen here; with a
# depth of 50 it cost a replay 32 inputs); only a longer one drops the oldest inputs.
INPUT_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Outputs: reliable, so recorders and controllers see every tick; a depth of 100 lets a
# subscriber (a Python recorder) stall for 100 ms at 1 kHz before a sample is dropped.
OUTPUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Log a rejected input at most this often [s]; every rejection is still counted.
LOG_THROTTLE = 2.0


class DynamicsNode(Node):
    """rclpy glue around :class:`ffm_dynamics.core.DynamicsCore`.

    Raises :class:`ffm_dynamics.params.ParameterError` at construction for a bad parameter.
    """

    def __init__(self, **kwargs):
        super().__init__('ffm_dynamics', **kwargs)
        declare_robot_parameters(self)
        declare_dynamics_parameters(self)
        self.robot = load_robot_from_parameters(self)
        self.params = read_dynamics_parameters(self)
        try:
            self.core = DynamicsCore(self.robot, **self.params.thresholds)
        except CoreParameterError as exc:
            raise threshold_error(exc) from exc
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._pairing = InputPairing(self.core, self.robot.joint_names,
                                     self.params.stale_timeout)
        self._base_frame = self.robot.base_frame
        self._outputs = new_outputs(self.robot.joint_names, self._base_frame,
                                    self.params.world_frame)
        self._latest_joint_state = None
        self._decimation_count = 0
        self.health = Health(f'{self.get_name()}: reduced dynamics', self.robot.source,
                             self.get_clock().now().nanoseconds)

        self._pub_conditioning = self.create_publisher(Conditioning, '~/conditioning',
                                                       OUTPUT_QOS)
        self._pub_self_motion = self.create_publisher(SelfMotion, '~/self_motion', OUTPUT_QOS)
        self._pub_reduced = self.create_publisher(ReducedDynamics, '~/reduced_dynamics',
                                                  OUTPUT_QOS)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        # Base state first: when both are ready, the joint state then pairs with the newest.
        # Raw: the CDR bytes are read into arrays directly (see conversions).
        self.inputs = (
            self.create_subscription(Odometry, 'base_state', self._on_base_state, INPUT_QOS,
                                     raw=True),
            self.create_subscription(JointState, 'joint_states', self._on_joint_state,
                                     INPUT_QOS, raw=True))
        if self.params.tick_mode == 'timer':
            self.create_timer(1.0 / self.params.tick_rate, self._on_timer)
        self.create_timer(self.params.diagnostics_period, self._publish_diagnostics)
        self.get_logger().info(
            f'{self.robot.source}: {len(self.robot.joint_names)} arm joints, EE '
            f'{self.robot.ee_frame!r}, tick on {self.params.tick_mode}, thresholds '
            f'{self.params.thresholds}')

    def _on_set_parameters(self, parameters):
        """Validate a run-time change of the thresholds exactly as at start-up."""
        changes = {p.name: p.value for p in parameters if p.name in THRESHOLD_NAMES}
        if not changes:
            return SetParametersResult(successful=True)
        try:
            self.core.set_thresholds(**changes)
        except CoreParameterError as exc:
            return SetParametersResult(successful=False, reason=str(threshold_error(exc)))
        self.get_logger().info(f'thresholds now {self.core.thresholds}')
        return SetParametersResult(successful=True)

    def _reject(self, exc, prefix=''):
        reason = f'{prefix}{exc.reason}'
        self.health.reject(reason, str(exc))
        self.get_logger().warning(f'input rejected ({reason}): {exc}',
                                  throttle_duration_sec=LOG_THROTTLE)

    def _on_base_state(self, raw: bytes):
        """``base_state`` (``nav_msgs/Odometry`` CDR): pose in the world, twist in the base."""
        self.health.received('base_state')
        try:
            base = base_state_from_cdr(raw)
            notice = self._pairing.accept_base(base)
        except InputError as exc:
            self._reject(exc)
            return
        except InvalidStateError as exc:
            self._reject(exc, 'base_state_')
            return
        if notice is not None:
            self._reject(notice)
        if base.frame_id:
            self._outputs[2].header.frame_id = base.frame_id

    def _on_joint_state(self, raw: bytes):
        """``joint_states`` (``sensor_msgs/JointState`` CDR)."""
        self.health.received('joint_states')
        try:
            joints = joint_state_from_cdr(raw)
        except InputError as exc:
            self._reject(exc)
            return
        if self.params.tick_mode == 'joint_state':
            self._tick(joints)
        else:
            self._latest_joint_state = joints

    def _on_timer(self):
        joints = self._latest_joint_state
        if joints is None:
            return
        age_ns = self.get_clock().now().nanoseconds - joints.stamp_ns
        if age_ns > self.params.stale_timeout * 1e9:
            self._reject(InputError('stale_joint_state',
                                    f'latest joint_states is {age_ns * 1e-9:.3f} s old'))
            return
        self._tick(joints)

    def _tick(self, joints):
        try:
            tick = self._pairing.tick(joints)
        except InputError as exc:
            self._reject(exc)
            return
        except InvalidStateError as exc:
            self._reject(exc, 'joint_state_')
            return
        self.health.ticked(tick)
        self._publish(tick, stamp_from_ns(joints.stamp_ns))

    def _publish(self, tick, stamp):
        conditioning, self_motion, reduced = self._outputs
        self._pub_conditioning.publish(fill_conditioning(conditioning, tick, stamp))
        self._pub_self_motion.publish(fill_self_motion(self_motion, tick, stamp))
        self._decimation_count += 1
        if self._decimation_count >= self.params.reduced_dynamics_decimation:
            self._decimation_count = 0
            # The largest message (about 8 kB): filled and serialised only for a listener.
            if self._pub_reduced.get_subscription_count():
                self._pub_reduced.publish(fill_reduced_dynamics(reduced, tick, stamp,
                                                                self._pairing.tick_base))
        self.health.published()

    def _publish_diagnostics(self):
        now = self.get_clock().now()
        self._pub_diagnostics.publish(self.health.report(now.nanoseconds, now.to_msg()))


def _tune(node):
    """Apply ``thread_priority`` to the whole process (its DDS threads exist by now) and
    ``cpu_dma_latency``; return the latency request to hold while the node runs, or None."""
    priority, latency = node.params.thread_priority, node.params.cpu_dma_latency
    if priority:
        _report(node, 'scheduling', f'thread_priority {priority}', set_fifo_priority(priority),
                f'SCHED_FIFO {priority}', f'all threads under SCHED_FIFO at priority {priority}',
                'normal', 'running with normal scheduling')
    if latency < 0:
        return None
    request, refused = request_cpu_dma_latency(latency)
    _report(node, 'cpu_dma_latency', f'cpu_dma_latency {latency}', refused, f'{latency} us',
            f'CPU wake-up latency held at {latency} us while the node runs', 'no request',
            "CPUs keep the machine's idle states")
    return request


def _report(node, key, asked, refused, granted, granted_log, fallback, fallback_log):
    """Show a tuning's outcome under ``key`` in ``/diagnostics`` and log it."""
    if refused:
        node.health.tuning[key] = f'{fallback} ({asked}: {refused})'
        node.get_logger().warning(f'{asked}: {refused}; {fallback_log}')
    else:
        node.health.tuning[key] = granted
        node.get_logger().info(granted_log)


def main(args=None):
    """``ros2 run ffm_dynamics dynamics_node``: exit 2 with one line for a bad parameter."""
    stop = stopping.init(args=args)
    try:
        node = DynamicsNode()
    except ParameterError as exc:
        print(f'dynamics_node: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        sys.exit(2)
    latency_request = _tune(node)
    # The model, the message types and rclpy's machinery are made: exempt them from the cyclic
    # collector, whose full passes over them would otherwise stall a tick for milliseconds.
    gc.freeze()
    try:
        if node.params.tick_mode == 'joint_state':
            spin_with_fast_inputs(node, node.inputs, stop, wake_on=node.inputs[1:])
        else:
            spin_until_stopped(node, stop)
    finally:
        if latency_request is not None:
            latency_request.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
