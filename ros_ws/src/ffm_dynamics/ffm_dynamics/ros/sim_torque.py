# SPDX-License-Identifier: Apache-2.0
"""The simulator's ``torque`` mode over DDS: command subscriptions, lockstep, diagnostics.

Inputs (relative names, reliable, depth 10):

- ``joint_commands`` (``sensor_msgs/JointState``): arm torques by joint name in ``effort``
  [N m or N]; positions and velocities are ignored;
- ``base_command`` (``geometry_msgs/WrenchStamped``): a torque on the base, base frame
  [N m]; a non-zero force is refused and counted (the modelled base has no thrusters).

The rule (held, timed out, refused) is :class:`~ffm_dynamics.sim.commands.CommandHold`'s.
A command's ``header.stamp`` is that of the state it was computed from: the loop delay is
the wall time from publishing a state to holding both commands computed from it, measured
here, where both events happen. In ``lockstep`` (as fast as possible only), the simulator
waits for those commands (at most ``LOCKSTEP_WAIT``) before stepping on: the loop then
closes with no delay in simulated time, whatever the load on the machine.
"""

import threading
import time
from collections import Counter, OrderedDict

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from ffm_dynamics.sim.commands import CommandError, CommandHold

from . import qos_overrides
from .stamps import stamp_to_ns

__all__ = ['LOCKSTEP_WAIT', 'TorqueInputs']

#: Longest wall-clock wait for the commands answering a state in lockstep [s]; past it the
#: simulator steps on with the commands in force (a controller that stopped answering).
LOCKSTEP_WAIT = 1.0
#: Published states whose publish time is kept for the delay measurement.
_PENDING = 200
#: Loop delays kept for the percentiles reported [samples].
_DELAYS = 2000


class TorqueInputs:
    """The torque-mode side of ``sim_node``: owns the commands and reports them.

    Callbacks run on the node's executor thread, the simulation loop on the main thread:
    ``_lock`` guards the hold and the counters.
    """

    def __init__(self, node, joint_names, timeout: float, lockstep: bool):
        self.node = node
        self.hold = CommandHold(joint_names, timeout)
        self.lockstep = lockstep
        self.timeout = timeout
        self.received = Counter()
        self.refused = Counter()
        self.last_refused = ''
        self.timeouts = 0
        self.lockstep_misses = 0
        self.delays_ms = []
        self._timed_out = True
        self._published = OrderedDict()  # stamp [ns] -> wall time of publishing [s]
        self._answers = {}  # stamp [ns] -> set of the commands received for it
        self._now_ns = 0  # simulated time [ns], set by the simulation loop
        self._lock = threading.Condition()
        qos = QoSProfile(depth=10)
        qos_overrides.subscription(node, JointState, 'joint_commands', self._on_joints, qos)
        qos_overrides.subscription(node, WrenchStamped, 'base_command', self._on_base, qos)
        self._diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', 10)

    def _refuse(self, exc: CommandError):
        self.refused[exc.reason] += 1
        self.last_refused = f'{exc.reason}: {exc}'
        self.node.get_logger().warning(f'command refused ({exc.reason}): {exc}',
                                       throttle_duration_sec=2.0)

    def _answered(self, which, stamp_ns):
        """Note a command for the state stamped ``stamp_ns``; the loop delay when both are
        in. Holds ``_lock``."""
        answers = self._answers.setdefault(stamp_ns, set())
        answers.add(which)
        if len(answers) == 2:
            del self._answers[stamp_ns]
            sent = self._published.get(stamp_ns)
            if sent is not None:
                self.delays_ms.append((time.monotonic() - sent) * 1e3)
                del self.delays_ms[:-_DELAYS]
        self._lock.notify_all()

    def _on_joints(self, msg: JointState):
        stamp_ns = stamp_to_ns(msg.header.stamp)
        with self._lock:
            self.received['joint_commands'] += 1
            try:
                self.hold.set_joints(tuple(msg.name), np.asarray(msg.effort, dtype=float),
                                     stamp_ns, self._now_ns)
            except CommandError as exc:
                self._refuse(exc)
                return
            self._answered('joints', stamp_ns)

    def _on_base(self, msg: WrenchStamped):
        stamp_ns = stamp_to_ns(msg.header.stamp)
        f, t = msg.wrench.force, msg.wrench.torque
        with self._lock:
            self.received['base_command'] += 1
            try:
                self.hold.set_base((f.x, f.y, f.z), (t.x, t.y, t.z), stamp_ns, self._now_ns)
            except CommandError as exc:
                self._refuse(exc)
                return
            self._answered('base', stamp_ns)

    def published(self, stamp_ns: int):
        """The simulator published the state stamped ``stamp_ns`` (its simulated time)."""
        with self._lock:
            self._now_ns = stamp_ns
            self._published[stamp_ns] = time.monotonic()
            while len(self._published) > _PENDING:
                self._published.popitem(last=False)
            for old in [s for s in self._answers if s < stamp_ns - self.hold.timeout_ns]:
                del self._answers[old]

    def command(self, stamp_ns: int):
        """The commands to apply from the state stamped ``stamp_ns`` on; in lockstep, first
        wait for those computed from it."""
        with self._lock:
            if self.lockstep and not self._lock.wait_for(
                    lambda: self.hold.answered(stamp_ns), LOCKSTEP_WAIT):
                self.lockstep_misses += 1
            applied = self.hold.current(stamp_ns)
            if applied.timed_out and not self._timed_out:
                self.timeouts += 1
                self.node.get_logger().warning(
                    f'command timeout: none for {self.timeout:g} s, torques zero',
                    throttle_duration_sec=2.0)
            self._timed_out = applied.timed_out
        return applied

    def publish_diagnostics(self):
        """``/diagnostics``: WARN while a command is missing or timed out."""
        with self._lock:
            delays = np.array(self.delays_ms)
            values = [('commands.joint', str(self.received['joint_commands'])),
                      ('commands.base', str(self.received['base_command'])),
                      ('refused_total', str(sum(self.refused.values()))),
                      ('timeouts', str(self.timeouts)),
                      ('lockstep', str(self.lockstep).lower()),
                      ('lockstep_misses', str(self.lockstep_misses))]
            values += [(f'refused.{r}', str(c)) for r, c in sorted(self.refused.items())]
            if self.last_refused:
                values.append(('last_refused', self.last_refused))
            if delays.size:
                p50, p95, p99 = np.percentile(delays, (50, 95, 99))
                values += [('loop_delay_p50_ms', f'{p50:.3f}'),
                           ('loop_delay_p95_ms', f'{p95:.3f}'),
                           ('loop_delay_p99_ms', f'{p99:.3f}'),
                           ('loop_delay_max_ms', f'{delays.max():.3f}'),
                           ('loop_delay_samples', str(delays.size))]
            timed_out = self._timed_out
        level, message = ((DiagnosticStatus.WARN,
                           f'command timeout ({self.timeout:g} s): torques zero')
                          if timed_out else (DiagnosticStatus.OK, 'commands in force'))
        status = DiagnosticStatus(level=level, name=f'{self.node.get_name()}: torque commands',
                                  message=message, hardware_id='mujoco',
                                  values=[KeyValue(key=k, value=v) for k, v in values])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.node.get_clock().now().to_msg()
        self._diagnostics.publish(array)
