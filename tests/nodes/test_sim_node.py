# SPDX-License-Identifier: Apache-2.0
"""``sim_node`` as its own process, heard over DDS: pacing, content, /clock, exit codes.

Nothing here asserts a speed: the machine may be slow and loaded. Real-time pacing is tested
one-sided (the simulated clock never runs ahead of the wall clock; the stamps are spaced as
asked), and every window is a count of messages, however long they take to come.
"""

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
WINDOW = 1000  # messages of steady publishing read (2 s simulated at RATE)
START_TIMEOUT = 60.0  # [s] imports, model compilation and the turning-point search
# [s] only catches a hang: the window takes 2 s in real time, longer on a slow machine.
WINDOW_TIMEOUT = 120.0


def start_sim(*params):
    args = ['--ros-args']
    for param in params:
        args += ['-p', param]
    return Process(python_module('ffm_dynamics.nodes.sim_node', *args))


@pytest.fixture(scope='module')
def panda_bus():
    """The simulator's default robot: the panda on the 100 kg bus of config/ffm_dynamics.yaml."""
    return load_robot('panda', base_mass=100.0, base_com=[0.0, 0.0, 0.0],
                      base_inertia=[10.0, 10.0, 10.0])


@pytest.fixture
def listener():
    node = Listener('sim_node_test')
    node.subscribe('joint_states', JointState)
    node.subscribe('base_state', Odometry)
    node.subscribe('/clock', Clock)
    yield node
    node.close()


def measure(listener, count):
    """The next ``count`` joint states after the first ones, the times they were published
    (DDS source timestamps [ns], the wall clock) and the base states heard meanwhile.

    The subscription is reliable and keeps all, and it is matched before the window (the first
    messages came), so the window has every message published in it, however slow the machine.
    """
    listener.wait_for('joint_states', 10, timeout=START_TIMEOUT)
    listener.clear()
    listener.wait_for('joint_states', count, timeout=WINDOW_TIMEOUT)
    joints = listener.messages['joint_states'][:count]
    published = np.array(listener.source_times['joint_states'][:count])
    return joints, listener.messages['base_state'], published


def test_real_time_never_runs_ahead_of_the_wall_clock_and_spaces_stamps_as_asked(listener):
    sim = start_sim()
    try:
        joints, bases, published = measure(listener, WINDOW)
    finally:
        assert sim.stop() == 0, sim.output
    stamps = np.array([stamp_to_ns(m.header.stamp) for m in joints])
    pacing = (stamps[-1] - stamps[0]) / (published[-1] - published[0])
    print(f'sim/wall time {pacing:.3f} over {WINDOW} states; {len(bases)} base states')
    # A state's stamp is the node's clock (the wall clock) at start plus the simulated time,
    # and the loop never publishes it before that much wall time has passed: it sleeps, or on
    # a slow machine falls behind. So no stamp is later than the wall clock when it was
    # published (the same clock, in the same process), however loaded the machine; a
    # simulation 1 % fast would be ahead by 20 ms by the window's end. 1 ms: the start time
    # and the source timestamp are two reads of the clock.
    lead = stamps - published
    assert lead.max() <= 1e6, f'{lead.max() * 1e-9:.4f} s ahead of the wall clock'
    # Spaced as asked: one period apart, each one (reliable, kept: none lost).
    np.testing.assert_allclose(np.diff(stamps) * 1e-9, 1.0 / RATE, atol=1e-6)


def test_as_fast_as_possible_publishes_consistent_states_and_clock(listener, panda_bus):
    # How much faster than real time is the machine's business, not a test's: the figure is
    # printed, never asserted (a slow machine runs this at about real time).
    sim = start_sim('real_time:=false', 'publish_clock:=true', 'duration:=1000.0')
    try:
        joints, bases, published = measure(listener, 500)
        clocks = list(listener.messages['/clock'])
    finally:
        assert sim.stop() == 0, sim.output
    span = stamp_to_ns(joints[-1].header.stamp) - stamp_to_ns(joints[0].header.stamp)
    print(f'{span / (published[-1] - published[0]):.1f} x real time')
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
