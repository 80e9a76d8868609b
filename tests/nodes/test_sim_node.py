# SPDX-License-Identifier: Apache-2.0
"""``sim_node`` as its own process, heard over DDS: rate, pacing, content, /clock, exit codes.

Rates are measured, not assumed: the achieved rate is compared with the requested one with a
generous margin (this is a 2-core VM that stalls for several ms now and then), and real-time
pacing is the ratio of simulated time (the stamps) to wall time over the same window.
"""

import time

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip('ffm_dynamics_msgs', reason='needs the built workspace (make build)')

from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ffm_dynamics.core import load_robot, state_from_ros  # noqa: E402
from ffm_dynamics.ros.stamps import stamp_to_ns  # noqa: E402
from helpers.listener import Listener  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402

RATE = 500.0
WINDOW = 3.0  # [s] of steady publishing measured
START_TIMEOUT = 60.0  # [s] imports, model compilation and the turning-point search


def start_sim(*params):
    args = ['--ros-args']
    for param in params:
        args += ['-p', param]
    return Process(python_module('ffm_dynamics.nodes.sim_node', *args))


@pytest.fixture(scope='module')
def panda_bus():
    """The simulator's default robot: the panda on the 100 kg bus of config/ffm_dynamics.yaml."""
    return load_robot('panda', base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])


@pytest.fixture
def listener():
    node = Listener('sim_node_test')
    node.subscribe('joint_states', JointState)
    node.subscribe('base_state', Odometry)
    node.subscribe('/clock', Clock)
    yield node
    node.close()


def measure(listener, seconds):
    """Collect for ``seconds`` of wall time after the first messages; return the messages."""
    listener.wait_for('joint_states', 10, timeout=START_TIMEOUT)
    listener.clear()
    begin = time.monotonic()
    listener.spin_until(lambda: time.monotonic() - begin >= seconds, seconds + 10.0,
                        'the end of the measuring window')
    wall = (listener.receipt_times['joint_states'][-1]
            - listener.receipt_times['joint_states'][0]) * 1e-9
    return listener.messages['joint_states'], listener.messages['base_state'], wall


def test_keeps_its_rate_in_real_time(listener):
    sim = start_sim()
    try:
        joints, bases, wall = measure(listener, WINDOW)
    finally:
        assert sim.stop() == 0, sim.output
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in joints]) * 1e-9
    achieved = (len(joints) - 1) / wall
    pacing = (stamps[-1] - stamps[0]) / wall
    print(f'achieved {achieved:.1f} Hz of {RATE:.0f} Hz requested; sim/wall time {pacing:.3f}; '
          f'{len(bases)} base states')
    # Margins: 15 % for the VM's stalls and the listener's own scheduling; in real time the
    # simulated clock may neither run ahead nor fall behind by more than 10 %.
    assert 0.85 * RATE <= achieved <= 1.15 * RATE
    assert 0.9 <= pacing <= 1.1
    np.testing.assert_allclose(np.diff(stamps), 1.0 / RATE, atol=1e-6)


def test_as_fast_as_possible_publishes_consistent_states_and_clock(listener, panda_bus):
    sim = start_sim('real_time:=false', 'publish_clock:=true', 'duration:=1000.0')
    try:
        joints, bases, wall = measure(listener, 1.0)
        clocks = list(listener.messages['/clock'])
    finally:
        assert sim.stop() == 0, sim.output
    span = (stamp_to_ns(joints[-1].header.stamp) - stamp_to_ns(joints[0].header.stamp)) * 1e-9
    print(f'{span / wall:.1f} x real time')
    assert span / wall > 1.5  # the simulation alone runs ~7x real time here
    by_stamp = {stamp_to_ns(m.header.stamp): m for m in bases}
    clock_stamps = {stamp_to_ns(m.clock) for m in clocks}
    data = panda_bus.model.createData()
    paired = 0
    for joint in joints[::50]:
        base = by_stamp.get(stamp_to_ns(joint.header.stamp))
        if base is None:
            continue
        paired += 1
        assert list(joint.name) == list(panda_bus.joint_names)
        assert len(joint.position) == len(joint.velocity) == len(joint.effort) == panda_bus.n
        assert base.header.frame_id == 'world' and base.child_frame_id == 'panda_link0'
        pose, twist = base.pose.pose, base.twist.twist
        q, v = state_from_ros(
            [pose.position.x, pose.position.y, pose.position.z],
            [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w],
            [twist.linear.x, twist.linear.y, twist.linear.z,
             twist.angular.x, twist.angular.y, twist.angular.z],
            joint.position, joint.velocity)
        momentum = pin.computeCentroidalMomentum(panda_bus.model, data, q, v)
        # The published twist is in the base frame: read that way the momentum is zero
        # (float64 end to end); read as a world-frame twist it would not be.
        assert np.abs(momentum.np).max() < 1e-6
    assert paired >= 5
    assert clock_stamps & {stamp_to_ns(m.header.stamp) for m in joints}


def test_stops_by_itself_after_its_duration():
    sim = start_sim('real_time:=false', 'duration:=0.5')
    try:
        assert sim.wait(timeout=START_TIMEOUT) == 0, sim.output
    finally:
        sim.stop()


@pytest.mark.parametrize('param, needle', [
    ('robot:=nope', "parameter 'robot': value 'nope'"),
    ('home:=[0.0, 1.0]', 'home has 2 values'),
    ('integrator:=leapfrog', "parameter 'integrator': value 'leapfrog'"),
])
def test_a_bad_parameter_stops_start_up_with_one_line(param, needle):
    sim = start_sim(param)
    try:
        assert sim.wait(timeout=START_TIMEOUT) != 0
    finally:
        sim.stop()
    assert needle in sim.output
    assert 'Traceback' not in sim.output
