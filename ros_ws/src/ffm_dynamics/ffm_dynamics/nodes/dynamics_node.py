# SPDX-License-Identifier: Apache-2.0
"""The reduced-dynamics node: joint and base states in, the core's Tick out on typed topics.

Inputs (relative names, remappable), best effort so that both reliable and best-effort
publishers match:

- ``joint_states`` (``sensor_msgs/JointState``): arm joints by name, any order, extra joints
  ignored; position [rad or m; a continuous joint's angle] and velocity [rad/s or m/s] used.
- ``base_state`` (``nav_msgs/Odometry``): base pose in the world, twist in the base frame
  (``child_frame_id``), i.e. Pinocchio's free-flyer velocity.

With ``robot_description_topic`` set, the model is built from the URDF published there
(``std_msgs/String``, transient local, as ``sim_node`` publishes ``/robot_description``):
until one is usable, no input is served and ``/diagnostics`` warns "waiting for
robot_description"; a new description rebuilds the model (the core starts afresh); an
unusable one is refused with its reason in the log and ``/diagnostics``.

Outputs, reliable, every tick: ``~/conditioning``, ``~/self_motion``, ``~/reduced_dynamics``
(every ``reduced_dynamics_decimation``-th tick), each stamped with the joint state the tick
used and published as the CDR bytes the compiled tick writes
(:meth:`ffm_dynamics.core.DynamicsCore.step_cdr`, the bytes of
:mod:`ffm_dynamics.runtime.cdr_out` for the same tick);
``/diagnostics`` every ``diagnostics_period``; ``~/markers`` (RViz, world frame, see
:mod:`ffm_dynamics.ros.markers`) at ``markers_rate`` while subscribed. All numbers are the
core's (:mod:`ffm_dynamics.core`): the node is DDS glue around
:class:`ffm_dynamics.runtime.session.Session` (shared with ``ffm-analyze``), which pairs,
validates, ticks and counts; in the default tick mode the inputs are served by the lean loop of
:mod:`ffm_dynamics.ros.spin`. A joint state the session holds for the base state of its stamp
(``pair_wait``) is served once the node has waited on ``base_state`` alone for that base
state or until the deadline (:meth:`DynamicsNode._await_base`, in the joint state's callback,
whichever loop serves). Joint states that queued up while a tick ran (inputs faster than
the node ticks) are shed for the newest, counted in ``/diagnostics`` and warned of at most
every ``OVERLOAD_LOG_PERIOD`` seconds (``backlog: all`` ticks each instead). Nothing inside a
tick ends the node: a refused input or a failed tick is counted in ``/diagnostics`` and logged
(at most every ``LOG_THROTTLE`` seconds), and the next input is served.
"""

import gc
import time
from dataclasses import asdict

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from ffm_dynamics.core import DynamicsCore
from ffm_dynamics.core.tiers import Thresholds
from ffm_dynamics.ros import lean_wait, qos_overrides, raw_publish, stopping
from ffm_dynamics.ros.diagnostics import diagnostic_array
from ffm_dynamics.ros.markers import SelfMotionPoints, build_markers
from ffm_dynamics.ros.params import (
    DYNAMICS_NODE_PARAMETERS,
    THRESHOLD_NAMES,
    DynamicsParameters,
    ParameterError,
    check_changes,
    declare,
    dynamics_core,
    ee_frames_origin,
    node_or_exit,
    warn_unknown,
)
from ffm_dynamics.ros.realtime import request_cpu_dma_latency, set_fifo_priority
from ffm_dynamics.ros.robot_description import DescriptionSubscription
from ffm_dynamics.ros.spin import serve
from ffm_dynamics.ros.stamps import stamp_from_ns
from ffm_dynamics.runtime.health import Health
from ffm_dynamics.runtime.session import Pending, Rejected, Served, Session, Waiting
from ffm_dynamics_msgs.msg import Conditioning, ReducedDynamics, SelfMotion

__all__ = ['DynamicsNode', 'main']

# High-rate state inputs: best effort matches reliable and best-effort publishers alike. A
# depth of 500 keeps every input of a 0.5 s gap at 1 kHz, so that no tick is lost to a stall
# of the node (a third of a second, say, in which Fast DDS held this process's publishing:
# docs/benchmarks.md, "The first seconds"); only a longer gap drops the oldest.
INPUT_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Outputs: reliable, so recorders and controllers see every tick; a depth of 100 lets a
# subscriber (a Python recorder) stall for 100 ms at 1 kHz before a sample is dropped.
OUTPUT_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# RViz: reliable, and only the newest array matters.
MARKER_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE, history=HistoryPolicy.KEEP_LAST)
# Log a rejected input at most this often [s]; every rejection is still counted.
LOG_THROTTLE = 2.0
# Warn that the node is overloaded (joint states shed) at most this often [s].
OVERLOAD_LOG_PERIOD = 5.0


class DynamicsNode(Node):
    """rclpy glue around :class:`ffm_dynamics.runtime.session.Session`.

    Raises :class:`ffm_dynamics.ros.params.ParameterError` at construction for a bad parameter.
    """

    def __init__(self, **kwargs):
        super().__init__('ffm_dynamics', **kwargs)
        self._values = declare(self, DYNAMICS_NODE_PARAMETERS)
        self.params = DynamicsParameters.from_values(self._values)
        Thresholds.validated(**self.params.thresholds)
        # Waiting on one subscription (pair_wait) and taking a queue (backlog: newest) use
        # rclpy's wait-set binding, written for one rclpy series.
        refused = lean_wait.unsupported()
        self._pair_wait = self._usable_pair_wait(refused)
        self.robot = self.core = self.session = self._last_served = None
        self._newest_only = self._sheds_backlog(refused)
        self._overload_logged = -OVERLOAD_LOG_PERIOD
        self.health = Health(self.get_clock().now().nanoseconds)
        self._diagnostics_name = f'{self.get_name()}: reduced dynamics'
        # Every topic but /diagnostics takes the user's QoS overrides (ros/qos_overrides.py),
        # made before the model so that a bad one is the only line the node writes.
        self._pub_conditioning = qos_overrides.publisher(self, Conditioning, '~/conditioning',
                                                         OUTPUT_QOS)
        self._pub_self_motion = qos_overrides.publisher(self, SelfMotion, '~/self_motion',
                                                        OUTPUT_QOS)
        self._pub_reduced = qos_overrides.publisher(self, ReducedDynamics, '~/reduced_dynamics',
                                                    OUTPUT_QOS)
        # Each tick's three outputs go straight to the binding (ffm_dynamics.ros.raw_publish).
        self._send_conditioning, self._send_self_motion, self._send_reduced = (
            raw_publish.sender(pub, refused)
            for pub in (self._pub_conditioning, self._pub_self_motion, self._pub_reduced))
        self._reduced_listeners = raw_publish.listener_count(self._pub_reduced, refused)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._pub_markers = qos_overrides.publisher(self, MarkerArray, '~/markers', MARKER_QOS)
        # Base state first: when both are ready, the joint state then pairs with the newest.
        # Raw: the session reads the CDR bytes into arrays directly (see ffm_dynamics.runtime.cdr).
        self.inputs = (
            qos_overrides.subscription(self, Odometry, 'base_state', self._on_base_state,
                                       INPUT_QOS, raw=True),
            qos_overrides.subscription(self, JointState, 'joint_states', self._on_joint_state,
                                       INPUT_QOS, raw=True))
        self._description = None
        if self.params.robot_description_topic:
            self._description = DescriptionSubscription(
                self, self.params.robot_description_topic, self._core_for, self._use_core,
                self.health.notes)
            self.health.waiting_for = 'robot_description'
            self.get_logger().info(f'waiting for robot_description on '
                                   f'{self._description.topic}')
        else:
            self._use_core(self._core_for(''))
        self.add_on_set_parameters_callback(self._on_set_parameters)

        if self.params.tick_mode == 'timer':
            self.create_timer(1.0 / self.params.tick_rate, self._on_timer)
        self.create_timer(self.params.diagnostics_period, self._publish_diagnostics)
        self.create_timer(1.0 / self.params.markers_rate, self._publish_markers)
        warn_unknown(self, overrides=True)

    def _sheds_backlog(self, refused: str | None) -> bool:
        """Whether queued joint states are shed for the newest (``backlog``, joint_state
        mode; in timer mode the session ticks the newest anyway); ``refused``: why the
        installed rclpy cannot (:func:`ffm_dynamics.ros.lean_wait.unsupported`), or None."""
        if self.params.backlog != 'newest' or self.params.tick_mode != 'joint_state':
            return False
        if refused:
            self.get_logger().warning(f'{refused}: every joint state is ticked (backlog: all)')
        return not refused

    def _core_for(self, urdf: str) -> DynamicsCore:
        """A core for the robot the parameters describe, from the URDF XML ``urdf`` if given,
        with the thresholds in force; raise :class:`ParameterError`."""
        thresholds = asdict(self.core.thresholds) if self.core is not None else None
        core = dynamics_core(self._values, urdf, thresholds)[2]
        self._ee_origin = ee_frames_origin(self._values, urdf)
        return core

    def _use_core(self, core: DynamicsCore):
        """Serve inputs with ``core`` from now on: a new session (pairing and history anew),
        the health counters carried on."""
        self.core = core
        self.robot = robot = core.robot
        self.session = Session(
            core, robot.joint_names, world_frame=self.params.world_frame,
            stale_timeout=self.params.stale_timeout,
            decimation=self.params.reduced_dynamics_decimation,
            tick_mode=self.params.tick_mode, health=self.health, pair_wait=self._pair_wait,
            compiled=True)
        self.health.waiting_for = 'base_state'
        self._last_served = None
        # Whether the session has taken a joint state yet: the joint states queued before it
        # (while the model was built, a publisher already running) are a start-up backlog,
        # shed as any, not a sign of overload.
        self._took_joint_state = False
        self._self_motion_points = SelfMotionPoints(robot)
        self.get_logger().info(
            f'{robot.source}: n = {robot.n} arm joints, m = {robot.m} EE frames '
            f'{list(robot.ee_frames)} ({self._ee_origin}), r = {robot.r}, base '
            f'{robot.base_frame!r}, tick on {self.params.tick_mode}, thresholds '
            f'{asdict(core.thresholds)}')

    def _usable_pair_wait(self, refused: str | None) -> float:
        """``pair_wait``, or 0 with a warning where the wait on one subscription is not
        written for the installed rclpy (``refused``: why, or None)."""
        if self.params.pair_wait and refused:
            self.get_logger().warning(f'{refused}: pair_wait {self.params.pair_wait} s not '
                                      'applied; joint states pair with the base states there are')
            return 0.0
        return self.params.pair_wait

    def _on_set_parameters(self, parameters):
        """Check a run-time change exactly as at start-up: each value against its row, then
        the thresholds together by the core."""
        verdict = check_changes(DYNAMICS_NODE_PARAMETERS, parameters)
        changes = {p.name: p.value for p in parameters if p.name in THRESHOLD_NAMES}
        if not verdict.successful or not changes:
            return verdict
        if self.core is None:
            return SetParametersResult(successful=False,
                                       reason='waiting for robot_description: no model yet')
        try:
            self.core.set_thresholds(**changes)
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.get_logger().info(f'thresholds now {self.core.thresholds}')
        return verdict

    def _on_base_state(self, raw: bytes):
        """``base_state`` (``nav_msgs/Odometry`` CDR): pose in the world, twist in the base."""
        if self.session is None:  # no model yet: nothing is served
            self.health.received('base_state')
            return
        rejected = self.session.base_state(raw)
        if rejected is not None:
            self._log_rejected(rejected)

    def _on_joint_state(self, raw: bytes):
        """``joint_states`` (``sensor_msgs/JointState`` CDR)."""
        if self.session is None:
            self.health.received('joint_states')
            return
        now_ns = time.monotonic_ns()
        queued = lean_wait.take_waiting(self.inputs[1]) if self._newest_only else None
        if queued:
            outcome = self._newest(raw, queued, now_ns)
        else:
            outcome = self.session.joint_state(raw, now_ns)
        self._took_joint_state = True
        if isinstance(outcome, Pending):
            outcome = self._await_base(outcome)
        self._handle(outcome)

    def _newest(self, raw: bytes, queued: list, now_ns: int):
        """Overloaded (``backlog: newest``), or a start-up backlog (the model being built):
        joint states ``queued`` behind ``raw`` (CDR, oldest first). The base states that came
        with them are taken first, so that the newest pairs as it would have on time; it is
        taken, the others shed (counted); only an overload is warned about."""
        for base in lean_wait.take_waiting(self.inputs[0]):
            self._on_base_state(base)
        outcome = self.session.newest_joint_state((raw, *queued), now_ns)
        now = time.monotonic()
        if not self._took_joint_state:
            self.get_logger().info(
                f'{len(queued)} joint states came while the model was built: ticking the '
                'newest, the others shed')
        elif now - self._overload_logged >= OVERLOAD_LOG_PERIOD:
            self._overload_logged = now
            self.get_logger().warning(
                f'overloaded: joint states come faster than the node ticks; ticking the newest, '
                f'{self.health.shed_total} shed so far (backlog: all ticks each)')
        return outcome

    def _await_base(self, pending: Pending):
        """Take base states alone until the session serves the pending joint state with the
        base state of its stamp, or until its deadline (monotonic clock); return the outcome."""
        session, base = self.session, self.inputs[0]
        while True:
            now_ns = time.monotonic_ns()
            if now_ns >= pending.deadline_ns:
                return session.settle(now_ns)
            raw = lean_wait.take_within(base, self.context, pending.deadline_ns - now_ns)
            if raw is None:
                continue
            outcome = session.base_state(raw)
            if isinstance(outcome, Rejected):
                self._log_rejected(outcome)
            elif outcome is not None:
                return outcome

    def _on_timer(self):
        if self.session is not None:
            self._handle(self.session.on_timer(self.get_clock().now().nanoseconds))

    def _handle(self, outcome):
        if isinstance(outcome, Served):
            # The tick's outputs: the CDR bytes the compiled tick wrote (no messages).
            outputs = outcome.outputs
            self._send_conditioning(outputs.conditioning)
            self._send_self_motion(outputs.self_motion)
            # The largest message (about 7 kB): sent only to a listener.
            if outputs.reduced_dynamics is not None and self._reduced_listeners():
                self._send_reduced(outputs.reduced_dynamics)
            self._last_served = outcome
            self.health.published()
        elif isinstance(outcome, Rejected):
            self._log_rejected(outcome)
        elif isinstance(outcome, Waiting) and outcome.first:
            self.get_logger().info('waiting for base_state: joint states are ticked from the '
                                   'first valid base state on')

    def _log_rejected(self, rejected: Rejected):
        if rejected.reason == 'numerical_failure':
            self.get_logger().error(f'tick failed, input skipped: {rejected.detail}',
                                    throttle_duration_sec=LOG_THROTTLE)
        else:
            self.get_logger().warning(f'input rejected ({rejected.reason}): {rejected.detail}',
                                      throttle_duration_sec=LOG_THROTTLE)

    def _publish_markers(self):
        """``~/markers`` of the latest tick at the base pose it was computed with, built only
        for a listener (RViz) from its Tick, made now (``DynamicsCore.last_tick``); none while
        the core's last step is a refused state or the core was reset since."""
        served = self._last_served
        if served is None or not self._pub_markers.get_subscription_count():
            return
        tick = self.core.last_tick()
        if tick is None:
            return
        q_base = served.q_base
        points = self._self_motion_points.motion(np.concatenate((q_base, served.q_arm)),
                                                 tick.k_basis)
        self._pub_markers.publish(build_markers(tick, q_base[0:3], q_base[3:7],
                                                served.world_frame,
                                                stamp_from_ns(served.stamp_ns), points))

    def _publish_diagnostics(self):
        now = self.get_clock().now()
        source = self.robot.source if self.robot is not None else 'robot_description'
        self._pub_diagnostics.publish(diagnostic_array(
            self.health.report(now.nanoseconds), self._diagnostics_name, source,
            now.to_msg()))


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
    node = node_or_exit('dynamics_node', DynamicsNode)
    latency_request = _tune(node)
    # The model, the message types and rclpy's machinery are made: exempt them from the cyclic
    # collector, whose full passes over them would otherwise stall a tick for milliseconds.
    gc.freeze()
    try:
        fast = node.inputs if node.params.tick_mode == 'joint_state' else ()
        serve(node, stop, node.params.executor, fast, wake_on=fast[1:])
    finally:
        if latency_request is not None:
            latency_request.close()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
