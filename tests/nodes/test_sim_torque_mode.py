# SPDX-License-Identifier: Apache-2.0
"""``sim_node`` in torque mode as its own process over DDS: held commands, timeout, refusals."""

import numpy as np
import pytest

pytest.importorskip('ffm_dynamics_msgs', reason='needs the built workspace (make build)')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ffm_dynamics.sim import HOME_CONFIGURATIONS  # noqa: E402
from helpers.listener import Listener  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402

START_TIMEOUT = 60.0  # [s] imports and model compilation on a loaded machine
JOINTS = [f'panda_joint{i}' for i in range(1, 8)]
# [s] (simulated, here real, time) a command is held: this process resends it each spin, but
# on a loaded machine it may not run for a few hundred ms, and a status read then would warn.
COMMAND_TIMEOUT = 1.0


def _status(listener):
    """The latest torque-mode status of the simulator, as (level, message, values)."""
    for array in reversed(listener.messages['/diagnostics']):
        for status in array.status:
            if status.name.endswith('torque commands'):
                return status.level, status.message, {kv.key: kv.value for kv in status.values}
    return None


def _wait_status(listener, predicate, what, timeout=15.0):
    def ok():
        status = _status(listener)
        return status is not None and predicate(*status)
    listener.spin_until(ok, timeout, what)
    return _status(listener)


def test_torque_mode_holds_commands_times_them_out_and_refuses_a_base_force():
    quat = [0.0, 0.0, float(np.sin(0.1)), float(np.cos(0.1))]
    sim = Process(python_module('ffm_dynamics.nodes.sim_node', '--ros-args', '-p',
                                'control_mode:=torque', '-p', f'base_orientation:={quat}',
                                '-p', f'command_timeout:={COMMAND_TIMEOUT}'))
    listener = Listener('sim_torque_test')
    try:
        listener.subscribe('joint_states', JointState)
        listener.subscribe('base_state', Odometry)
        listener.subscribe('/diagnostics', DiagnosticArray)
        joints_pub = listener.publisher('joint_commands', JointState)
        base_pub = listener.publisher('base_command', WrenchStamped)
        first = listener.wait_for('joint_states', timeout=START_TIMEOUT)[0]
        base = listener.wait_for('base_state')[0]
        # The initial state of the parameters, at rest: nothing moves it without commands.
        np.testing.assert_allclose(first.position, HOME_CONFIGURATIONS['panda'], atol=1e-12)
        o = base.pose.pose.orientation
        np.testing.assert_allclose([o.x, o.y, o.z, o.w], quat, atol=1e-12)
        level, message, _ = _wait_status(listener, lambda *s: True, 'a status')
        assert level == DiagnosticStatus.WARN and 'timeout' in message  # WARN: no command yet

        listener.wait_for_subscribers(joints_pub)
        listener.wait_for_subscribers(base_pub)
        wrench = WrenchStamped()
        wrench.wrench.force.x = 1.0
        base_pub.publish(wrench)
        _wait_status(listener, lambda level, m, v: v.get('refused.base_command_force') == '1',
                     'the base force refused')

        command = JointState(name=['panda_joint7', 'panda_joint2'], effort=[0.5, -2.0])
        torque = WrenchStamped()
        torque.wrench.torque.z = 0.1
        listener.clear()

        seen = {'checked': 0, 'applied': None}

        def efforts_seen():
            # Only the states not checked yet: 500 a second come in.
            states = listener.messages['joint_states']
            for msg in states[seen['checked']:]:
                if seen['applied'] is None and msg.effort[6] == 0.5:
                    seen['applied'] = msg
            seen['checked'] = len(states)
            return seen['applied']

        deadline_spin = 20.0
        def send_until_in_force():
            joints_pub.publish(command)
            base_pub.publish(torque)
            status = _status(listener)
            return (efforts_seen() is not None and status is not None
                    and status[0] == DiagnosticStatus.OK)

        listener.spin_until(send_until_in_force, deadline_spin,
                            'the commanded efforts applied and the status OK')
        applied = efforts_seen()
        np.testing.assert_array_equal(applied.effort, [0, -2.0, 0, 0, 0, 0, 0.5])
        # Commands stop: within the timeout they fall to zero and the status warns.
        listener.clear()
        zeroed = {'checked': 0, 'seen': False}

        def efforts_zero():
            states = listener.messages['joint_states']
            zeroed['seen'] |= any(not any(m.effort) for m in states[zeroed['checked']:])
            zeroed['checked'] = len(states)
            return zeroed['seen']
        # The wait only catches a hang: the efforts fall after COMMAND_TIMEOUT of real time.
        listener.spin_until(efforts_zero, 30.0, 'the efforts back to zero')
        level, message, values = _wait_status(
            listener,
            lambda level, m, v: level == DiagnosticStatus.WARN and int(v['timeouts']) >= 1,
            'a timeout reported')
        assert int(values['commands.joint']) >= 1
    finally:
        listener.close()
        assert sim.stop() == 0, sim.output
