# SPDX-License-Identifier: Apache-2.0
"""The loop closed through three processes over DDS: simulator (torque mode), dynamics node,
coordinated controller; the panda (one EE) in every scenario, baxter (two EEs, r = 2) in
regulation.

The simulator runs as fast as possible in lockstep: after publishing a state it waits for the
two commands computed from it, so every state is answered by the command the law gives for it
(a zero-order hold of ``PERIOD``), whatever the load on the machine. The commands reach the
simulator through this process, which records and forwards them unchanged: so the loop runs
at the pace this process reads it and the record is complete as the run goes (a loop that
did not wait for this process, which reads eight topics in Python, would run seconds of
simulated time ahead of it on a loaded machine, and a target sent "at 5 s" would go out
late). Each scenario runs once (a module fixture) and its tests read the record. Errors,
energies and momenta are computed here from the dynamics node's messages and from Pinocchio,
not taken from the controller.
"""

import math
import time

import numpy as np
import pinocchio as pin
import pytest
import yaml

pytest.importorskip('ffm_dynamics_msgs', reason='needs the built workspace (make build)')
# A run takes as long as this process needs to read it (the loop waits for it): well under a
# minute on a quiet two-core machine, four beside builds and busy processes. The timeout of each
# test, which includes its module fixture's run, only catches a hang.
pytestmark = [pytest.mark.timeout(600), pytest.mark.long(205)]

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from ffm_dynamics.core import Tier, load_robot  # noqa: E402
from ffm_dynamics.ros.stamps import stamp_to_ns  # noqa: E402
from ffm_dynamics.sim import HOME_CONFIGURATIONS  # noqa: E402
from ffm_dynamics_msgs.msg import Conditioning, ControllerState, ReducedDynamics  # noqa: E402
from helpers.listener import RELIABLE_DEEP, Listener  # noqa: E402
from helpers.node_driver import CONFIG  # noqa: E402
from helpers.processes import Process, python_module  # noqa: E402

PUBLISH_RATE = 200.0  # [Hz] states, ticks and commands
PERIOD = 1.0 / PUBLISH_RATE  # [s] the hold of each command
GAINS = {'k_base': 100.0, 'd_base': 100.0, 'k_position': 400.0, 'd_position': 60.0,
         'k_orientation': 10.0, 'd_orientation': 2.0, 'd_zeta': 1.0}
START_TIMEOUT = 90.0  # [s] three processes importing Pinocchio and MuJoCo on a loaded machine
RELAYED = 'relayed'  # the namespace of the controller's commands, forwarded by this process
DRAIN_QUIET = 0.5  # [s] with no message left to take, the record is complete
COM_VELOCITY = [0.02, -0.01, 0.005]  # [m/s] a drifting CoM, so a straight line is a line
_CONFIG = yaml.safe_load(CONFIG.read_text())['/**']['ros__parameters']
ROBOT = load_robot(_CONFIG['robot'], base_mass=_CONFIG['base_mass'], base_com=_CONFIG['base_com'],
                   base_inertia=_CONFIG['base_inertia'])  # the robot all three processes load
HOME = np.array(HOME_CONFIGURATIONS['panda'])
ROBOT_MASS = float(sum(inertia.mass for inertia in ROBOT.model.inertias))


def _ns(msg):
    return stamp_to_ns(msg.header.stamp)


def _vec(v):
    return np.array((v.x, v.y, v.z))


def _rotation(o):
    return pin.Quaternion(o.w, o.x, o.y, o.z).normalized().toRotationMatrix()


def _home_pose():
    """EE position relative to the CoM (world axes) and R_we at home, base at identity."""
    data = ROBOT.model.createData()
    q = np.concatenate(([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], HOME))
    pin.framesForwardKinematics(ROBOT.model, data, q)
    com = pin.centerOfMass(ROBOT.model, data, q)
    placement = data.oMf[ROBOT.ee_frame_id]
    return placement.translation - com, placement.rotation.copy()


def _quaternion(rotation):
    return pin.Quaternion(rotation).coeffs().tolist()  # x y z w


class Run:
    """One closed-loop run: the three processes, a listener, the record."""

    def __init__(self, seconds, controller=(), sim=(), states=False, config=CONFIG):
        """``states``: record the simulator's own states too (two more topics to read);
        ``config``: the parameter file of the robot (the dynamics node's and the controller's)."""
        self.listener = Listener('closed_loop_test')
        topics = [('ffm_dynamics/reduced_dynamics', ReducedDynamics),
                  ('ffm_dynamics/conditioning', Conditioning),
                  ('coordinated_controller/state', ControllerState),
                  ('/diagnostics', DiagnosticArray)]
        if states:
            topics += [('joint_states', JointState), ('base_state', Odometry)]
        for topic, kind in topics:
            self.listener.subscribe(topic, kind)
        for topic, kind in (('joint_commands', JointState), ('base_command', WrenchStamped)):
            self._relay(topic, kind)
        self.target_pub = self.listener.publisher('coordinated_controller/ee_target',
                                                  PoseStamped)
        self.dynamics = Process(python_module('ffm_dynamics.nodes.dynamics_node', '--ros-args',
                                              '--params-file', config))
        # The robot of the configuration, the gains of the test.
        robot = [] if config == CONFIG else ['--params-file', config]
        self.controller = Process(python_module(
            'ffm_dynamics.nodes.controller_node', '--ros-args', *robot,
            *_p(**GAINS, **dict(controller)),
            *(arg for topic in ('joint_commands', 'base_command')
              for arg in ('-r', f'{topic}:={RELAYED}/{topic}'))))
        # The simulator last, once this listener hears the other two: it sees every tick.
        for topic in ('ffm_dynamics/reduced_dynamics', 'coordinated_controller/state'):
            self.listener.wait_for_publishers(topic, timeout=START_TIMEOUT)
        self.sim = Process(python_module(
            'ffm_dynamics.nodes.sim_node', '--ros-args', '--params-file', config,
            *_p(control_mode='torque', real_time=False, lockstep=True,
                publish_rate=PUBLISH_RATE, duration=seconds, com_velocity=COM_VELOCITY,
                **dict(sim))))
        self.seconds = seconds

    def _relay(self, topic, kind):
        """Record the controller's ``RELAYED/topic`` and publish each message on ``topic``, the
        simulator's, unchanged."""
        publisher = self.listener.publisher(topic, kind)

        def forward(msg):
            self.listener.messages[topic].append(msg)
            publisher.publish(msg)
        self.listener.node.create_subscription(kind, f'{RELAYED}/{topic}', forward,
                                               RELIABLE_DEEP)

    def run(self, during=None):
        """Until the simulator's ``duration``; ``during(self)`` is called while spinning."""
        def done():
            if during is not None:
                during(self)
            return self.sim.popen.poll() is not None
        try:
            self.listener.spin_until(done, START_TIMEOUT + 20.0 * self.seconds,
                                     'the simulator to reach its duration')
            assert self.sim.wait(10.0) == 0, self.sim.output
            # The answers to the last state, which the simulator does not wait for.
            for process in (self.controller, self.dynamics):
                process.stop()
            self._drain()
        finally:
            for process in (self.controller, self.dynamics, self.sim):
                process.stop()
            self.listener.close()
        return self

    def _drain(self):
        """Take every message still queued here once no process publishes any more: a spin
        that finds none in ``DRAIN_QUIET`` means the record is complete (all publishers
        stopped, all they sent is in this process's queues); only a hang reaches the
        timeout."""
        def total():
            return sum(len(m) for m in self.listener.messages.values())
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            before = total()
            self.listener.executor.spin_once(timeout_sec=DRAIN_QUIET)
            if total() == before:
                return
            if time.monotonic() > deadline:
                raise TimeoutError(f'still taking messages {START_TIMEOUT} s after the run')

    def topic(self, name):
        return self.listener.messages[name]

    def controlled(self, name):
        """Messages of ``name`` from the first tick the controller answered on, with their
        times [s] from it."""
        start = _ns(self.topic('coordinated_controller/state')[0])
        msgs = [m for m in self.topic(name) if _ns(m) >= start]
        return msgs, np.array([(_ns(m) - start) * 1e-9 for m in msgs])

    def sim_status(self):
        for array in reversed(self.topic('/diagnostics')):
            for status in array.status:
                if status.name.endswith('torque commands'):
                    return {kv.key: kv.value for kv in status.values}
        return {}


def _p(**params):
    args = []
    for name, value in params.items():
        if isinstance(value, bool):
            value = str(value).lower()
        args += ['-p', f'{name}:={value}']
    return args


def _errors(msg, p_d, r_ed, r_bd, ee=0):
    """EE ``ee``'s position error [m], its attitude error and the base's [rad] of one tick."""
    pose = msg.ee_poses_com[ee]
    e_p = float(np.linalg.norm(_vec(pose.position) - p_d))
    e_o = float(np.linalg.norm(pin.log3(r_ed.T @ _rotation(pose.orientation))))
    e_b = float(np.linalg.norm(pin.log3(r_bd.T @ _rotation(msg.base_orientation))))
    return e_p, e_o, e_b


# Regulation from an offset: 5 cm and 0.1 rad at the EE, 0.05 rad at the base, no
# feed-forward (the passivity test's condition; the references are at rest anyway).
P_HOME, R_HOME = _home_pose()
P_TARGET = P_HOME + 0.05 * np.array([0.6, -0.48, 0.64])  # 5 cm along a unit direction
R_EE_TARGET = R_HOME @ pin.exp3(0.1 * np.array([0.0, 0.6, 0.8]))
R_BASE_TARGET = pin.exp3(0.05 * np.array([0.8, 0.0, 0.6]))
REGULATION_SECONDS = 10.5


@pytest.fixture(scope='module')
def regulation():
    return Run(REGULATION_SECONDS, states=True, controller=dict(
        feed_forward=False, ee_position_target=P_TARGET.tolist(),
        ee_orientation_target=_quaternion(R_EE_TARGET),
        base_attitude_target=_quaternion(R_BASE_TARGET))).run()


def test_regulation_errors_fall_below_1_mm_0_01_rad_and_0_005_rad_within_10_s(regulation):
    msgs, t = regulation.controlled('ffm_dynamics/reduced_dynamics')
    errors = np.array([_errors(m, P_TARGET, R_EE_TARGET, R_BASE_TARGET) for m in msgs])
    np.testing.assert_allclose(errors[0], (0.05, 0.1, 0.05), rtol=1e-3)  # the offsets
    late = t >= 10.0
    assert late.sum() > 10, t[-1]
    worst = errors[late].max(axis=0)
    print(f'errors after 10 s: {worst[0] * 1e3:.3g} mm, {worst[1]:.3g} rad, {worst[2]:.3g} rad;'
          f' loop delay {regulation.sim_status()}')
    assert worst[0] < 1e-3 and worst[1] < 0.01 and worst[2] < 0.005


def _sim_states(run):
    """``(stamp [ns], q, v)`` of every state the simulator published (base and joints)."""
    bases = _by_stamp(run, 'base_state')
    states = []
    for joints in run.topic('joint_states'):
        base = bases.get(_ns(joints))
        if base is None:
            continue
        pose, twist = base.pose.pose, base.twist.twist
        o = pose.orientation
        q = np.concatenate((_vec(pose.position), [o.x, o.y, o.z, o.w], joints.position))
        v = np.concatenate((_vec(twist.linear), _vec(twist.angular), joints.velocity))
        states.append((_ns(joints), q, v))
    return states


def _consistent(run, msgs):
    """The ticks computed with the base state of their own stamp, and the count of others.

    The simulator publishes the base state first, but across two topics DDS may deliver the
    joint state first, and the dynamics node then pairs it with the previous base state
    (up to 111 ticks in 1920 with a busy process on every core): such a tick mixes two states 5 ms
    apart, which says nothing of the loop's physics, so the tests that read ticks leave it
    out.
    """
    bases = _by_stamp(run, 'base_state')
    good = [m for m in msgs if _ns(m) in bases
            and np.array_equal(_vec(m.w_b), _vec(bases[_ns(m)].twist.twist.angular))]
    return good, len(msgs) - len(good)


def test_linear_momentum_is_constant_and_the_com_moves_in_a_straight_line(regulation):
    # From the simulator's states through Pinocchio: momentum and CoM.
    data = ROBOT.model.createData()
    rows = []
    for stamp, q, v in _sim_states(regulation):
        linear = pin.computeCentroidalMomentum(ROBOT.model, data, q, v).linear.copy()
        rows.append((stamp * 1e-9, *linear, *data.com[0]))
    rows = np.array(rows)
    times, momentum, com = rows[:, 0] - rows[0, 0], rows[:, 1:4], rows[:, 4:7]
    initial = ROBOT_MASS * np.array(COM_VELOCITY)
    assert times[-1] > 10.0 and len(rows) > 0.9 * REGULATION_SECONDS * PUBLISH_RATE
    # The bound, 1e-6 relative: the simulator's RK4 drifts ~1e-9 here.
    assert np.abs(momentum - initial).max() <= 1e-6 * np.linalg.norm(initial)
    # A straight line at v_c, to the same 1e-6 relative over the run's ~0.25 m.
    line = com[0] + np.outer(times, COM_VELOCITY)
    assert np.abs(com - line).max() <= 1e-6 * np.linalg.norm(COM_VELOCITY) * times[-1]
    # The dynamics node's v_c, which the controller reads, is that momentum over m (to the
    # round-off of the core's CoM Jacobian, 1e-12).
    msgs, _ = regulation.controlled('ffm_dynamics/reduced_dynamics')
    ticks, mixed = _consistent(regulation, msgs)
    print(f'{len(ticks)} ticks read, {mixed} paired with the previous base state')
    for m in ticks:
        np.testing.assert_allclose(m.mass * _vec(m.v_c), initial, rtol=1e-6)
    # And the controller never asked for a base force: exactly zero on the wire, round-off
    # in the law.
    for wrench in regulation.topic('base_command'):
        assert _vec(wrench.wrench.force).tolist() == [0.0, 0.0, 0.0]
    states = regulation.topic('coordinated_controller/state')
    assert max(np.abs(_vec(s.base_force)).max() for s in states) < 1e-12
    assert int(regulation.sim_status().get('refused_total', '0')) == 0


def _energy(msg, p_d, r_ed, r_bd):
    """1/2 nu_breve^T M_breve nu_breve + 1/2 zeta^T mu_K zeta + V, V with the test's gains."""
    m_breve = np.asarray(msg.m_breve.data).reshape(msg.m_breve.rows, msg.m_breve.cols)
    m_hat = np.asarray(msg.m_hat.data).reshape(msg.m_hat.rows, msg.m_hat.cols)
    zeta = np.asarray(msg.zeta)
    mu_k = m_hat[m_hat.shape[0] - zeta.size:, m_hat.shape[0] - zeta.size:]
    nu = np.concatenate((_vec(msg.w_b), msg.nu_e_oplus))
    e_p, e_o, e_b = _errors(msg, p_d, r_ed, r_bd)
    potential = (0.5 * GAINS['k_position'] * e_p ** 2
                 + 2.0 * GAINS['k_orientation'] * (1.0 - math.cos(0.5 * e_o))
                 + 2.0 * GAINS['k_base'] * (1.0 - math.cos(0.5 * e_b)))
    return 0.5 * nu @ m_breve @ nu + 0.5 * zeta @ mu_k @ zeta + potential


def _by_stamp(run, topic):
    return {_ns(m): m for m in run.topic(topic)}


def test_energy_does_not_increase_beyond_the_hold_bound(regulation):
    """Passivity of the published M_hat, C_hat, observed. With f_c = 0 and the CoM's energy
    apart, dE/dt = v^T u + nu^T grad V; the continuous law's u_law(t) would give
    dE/dt = -(damping) <= 0, so dE/dt = v^T (u_k - u_law(t)) - (damping) while the command
    u_k of the state at t_k is held over ``PERIOD`` (lockstep: no further delay). With
    u_law(t) - u_k ~ (t - t_k) / PERIOD (u_(k+1) - u_k), a step gains at most
    PERIOD / 2 |v| |u_(k+1) - u_k| to first order; the bound doubles it for the second
    order. u: the torques the simulator applied; v: its states."""
    msgs, _ = regulation.controlled('ffm_dynamics/reduced_dynamics')
    msgs, _ = _consistent(regulation, msgs)
    joints, bases = (_by_stamp(regulation, 'joint_states'),
                     _by_stamp(regulation, 'base_state'))
    joint_commands, base_commands = (_by_stamp(regulation, 'joint_commands'),
                                     _by_stamp(regulation, 'base_command'))
    states = _by_stamp(regulation, 'coordinated_controller/state')
    energies, rises, bounds, rise_stamps, previous = [], [], [], [], None
    for msg in msgs:
        stamp = _ns(msg)
        if any(stamp not in d for d in (joints, bases, joint_commands, base_commands, states)):
            continue
        assert states[stamp].clipped == 0 and not states[stamp].feed_forward
        twist = bases[stamp].twist.twist
        v = np.concatenate((_vec(twist.linear), _vec(twist.angular), joints[stamp].velocity))
        u = np.concatenate(([0.0, 0.0, 0.0], _vec(base_commands[stamp].wrench.torque),
                            joint_commands[stamp].effort))
        energy = _energy(msg, P_TARGET, R_EE_TARGET, R_BASE_TARGET)
        # Steps only: across a tick left out the hold changed in between.
        if previous is not None and stamp - previous[0] == round(PERIOD * 1e9):
            rises.append(energy - previous[1])
            rise_stamps.append(stamp)
            bounds.append(PERIOD * max(np.linalg.norm(v), previous[2])
                          * np.linalg.norm(u - previous[3]))
        energies.append(energy)
        previous = (stamp, energy, np.linalg.norm(v), u)
    energies, rises, bounds = np.array(energies), np.array(rises), np.array(bounds)
    worst = int(np.argmax(rises - bounds))
    print(f'energy {energies[0]:.4g} J -> {energies[-1]:.3g} J over {len(energies)} ticks; '
          f'largest rise {rises.max():.3g} J; closest to its bound: {rises[worst]:.3g} J of '
          f'{bounds[worst]:.3g} J')
    # Checked throughout the run: most of the 200 steps of each of its first 10 s. Left out
    # are the two steps beside each tick paired with the previous base state (_consistent).
    per_second = np.bincount(((np.array(rise_stamps) - _ns(msgs[0])) // 10**9).astype(int))
    assert len(per_second) >= 10 and per_second[:10].min() > 0.5 * PUBLISH_RATE, per_second
    assert energies[-1] < 1e-3 * energies[0]  # it does fall: the bound is not vacuous
    assert np.all(rises <= bounds + 1e-12 * energies[0])  # 1e-12: round-off of E itself


TRACK_SECONDS = 6.0
CIRCLE = {'circle_radius': 0.05, 'circle_period': 4.0}


@pytest.fixture(scope='module')
def tracking():
    return {ff: Run(TRACK_SECONDS, controller=dict(feed_forward=ff, **CIRCLE)).run()
            for ff in (False, True)}


def _circle(t):
    w = 2.0 * math.pi / CIRCLE['circle_period']
    r = CIRCLE['circle_radius']
    return P_HOME + r * np.stack((0.0 * t, np.sin(w * t), 1.0 - np.cos(w * t)), axis=-1)


def test_feed_forward_tracks_the_circle_at_least_three_times_better_than_pd(tracking):
    rms = {}
    for ff, run in tracking.items():
        msgs, t = run.controlled('ffm_dynamics/reduced_dynamics')
        p = np.array([_vec(m.ee_poses_com[0].position) for m in msgs])
        error = np.linalg.norm(p - _circle(t), axis=1)
        steady = t >= 2.0  # after the start's velocity step has died out
        assert steady.sum() > 100
        rms[ff] = float(np.sqrt(np.mean(error[steady] ** 2)))
    print(f'RMS EE error on the circle: PD {rms[False] * 1e3:.3g} mm, with feed-forward '
          f'{rms[True] * 1e3:.3g} mm')
    assert rms[True] <= rms[False] / 3.0


FAR_SECONDS = 10.0
BACK_AT = 5.0  # [s] the target comes back


@pytest.fixture(scope='module')
def out_of_reach():
    outward = P_HOME / np.linalg.norm(P_HOME)
    sent = []

    def bring_back(run):
        msgs = run.topic('coordinated_controller/state')
        if sent or not msgs or (_ns(msgs[-1]) - _ns(msgs[0])) * 1e-9 < BACK_AT:
            return
        target = PoseStamped()
        p, o = target.pose.position, target.pose.orientation
        p.x, p.y, p.z = P_HOME.tolist()
        o.x, o.y, o.z, o.w = _quaternion(R_HOME)
        run.target_pub.publish(target)
        sent.append((_ns(msgs[-1]) - _ns(msgs[0])) * 1e-9)

    run = Run(FAR_SECONDS, controller=dict(
        ee_position_target=(P_HOME + 0.6 * outward).tolist())).run(bring_back)
    run.back_at = sent[0]
    return run


def test_out_of_reach_goes_damped_and_frozen_stays_finite_and_recovers(out_of_reach):
    run = out_of_reach
    tiers = [Tier(c.tier) for c in run.controlled('ffm_dynamics/conditioning')[0]]
    assert Tier.DAMPED in tiers and Tier.FROZEN in tiers
    limits = ROBOT.model.effortLimit[6:]
    for joints in run.topic('joint_commands'):
        efforts = np.asarray(joints.effort)
        assert np.isfinite(efforts).all() and np.all(np.abs(efforts) <= limits)
    for wrench in run.topic('base_command'):
        torque = _vec(wrench.wrench.torque)
        assert np.isfinite(torque).all() and np.abs(torque).max() <= 50.0
    states, t = run.controlled('coordinated_controller/state')
    frozen = [s for s in states if s.frozen]
    assert frozen and not any(s.feed_forward for s in frozen)
    assert any(s.clipped for s in states)
    # It kept answering every tick through the frozen tier and after.
    ticks, _ = run.controlled('ffm_dynamics/reduced_dynamics')
    assert len(states) >= len(ticks) - 2
    diagnostics = [s.message for a in run.topic('/diagnostics') for s in a.status
                   if s.name.endswith('coordinated control')]
    assert any('feed-forward dropped' in m for m in diagnostics), diagnostics
    # Recovered: back in the exact tier and at the home target by the end.
    msgs, t = run.controlled('ffm_dynamics/reduced_dynamics')
    final = _errors(msgs[-1], P_HOME, R_HOME, np.eye(3))
    print(f'target back at {run.back_at:.2f} s; final errors {final}; tiers seen '
          f'{sorted({x.name for x in tiers})}')
    assert tiers[-1] == Tier.EXACT
    assert final[0] < 5e-3 and final[1] < 0.05


# baxter, both hands: each offset 5 cm and 0.1 rad (the right one along the mirror image of
# the left's direction), the base 0.05 rad; its own configuration file (config/baxter.yaml).
BAXTER_CONFIG = CONFIG.parent / 'baxter.yaml'
BAXTER = load_robot('baxter', base_mass=100.0, base_com=[0.0, 0.0, 0.0],
                    base_inertia=[10.0, 10.0, 10.0])
BAXTER_MASS = float(sum(inertia.mass for inertia in BAXTER.model.inertias))


def _baxter_targets():
    data = BAXTER.model.createData()
    q = np.concatenate(([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], HOME_CONFIGURATIONS['baxter']))
    pin.framesForwardKinematics(BAXTER.model, data, q)
    com = pin.centerOfMass(BAXTER.model, data, q)
    targets = []
    for i, fid in enumerate(BAXTER.ee_frame_ids):
        mirror = np.array([1.0, -1.0 if i else 1.0, 1.0])
        placement = data.oMf[fid]
        targets.append((placement.translation - com + 0.05 * mirror * [0.6, -0.48, 0.64],
                        placement.rotation @ pin.exp3(0.1 * mirror * [0.0, 0.6, 0.8])))
    return targets


BAXTER_TARGETS = _baxter_targets()
BAXTER_SECONDS = 20.0


@pytest.fixture(scope='module')
def baxter_regulation():
    # Longer than the panda's run: the controller's first answer may come seconds of
    # simulated time after the simulator's start (the lockstep waits only so long for it),
    # and the tests read 10 s from that answer on.
    return Run(BAXTER_SECONDS, config=BAXTER_CONFIG, states=True, controller=dict(
        feed_forward=False,
        ee_position_target=[x for p, _ in BAXTER_TARGETS for x in p.tolist()],
        ee_orientation_target=[x for _, r in BAXTER_TARGETS for x in _quaternion(r)],
        base_attitude_target=_quaternion(R_BASE_TARGET))).run()


def test_baxter_regulation_brings_both_hands_and_the_base_to_their_targets(baxter_regulation):
    msgs, t = baxter_regulation.controlled('ffm_dynamics/reduced_dynamics')
    assert len(msgs[0].ee_poses_com) == 2
    errors = np.array([[_errors(m, p_d, r_d, R_BASE_TARGET, ee)
                        for ee, (p_d, r_d) in enumerate(BAXTER_TARGETS)] for m in msgs])
    np.testing.assert_allclose(errors[0], [(0.05, 0.1, 0.05)] * 2, rtol=1e-3)  # the offsets
    late = t >= 10.0
    assert late.sum() > 10, t[-1]
    worst = errors[late].max(axis=(0, 1))
    print(f'baxter errors after 10 s (worst hand): {worst[0] * 1e3:.3g} mm, {worst[1]:.3g} '
          f'rad, base {worst[2]:.3g} rad')
    # The one-arm test's thresholds, for each hand.
    assert worst[0] < 1e-3 and worst[1] < 0.01 and worst[2] < 0.005
    # And the two self-motion speeds, damped, have died out with the rest (rad/s scale).
    zeta = np.array([m.zeta for m in msgs])
    assert zeta.shape[1] == 2 and np.abs(zeta[late]).max() < 1e-2 * np.abs(zeta).max() + 1e-9


def test_baxter_linear_momentum_is_constant_and_no_base_force_is_asked(baxter_regulation):
    run = baxter_regulation
    data = BAXTER.model.createData()
    momenta = np.array([pin.computeCentroidalMomentum(BAXTER.model, data, q, v).linear
                        for _, q, v in _sim_states(run)])
    initial = BAXTER_MASS * np.array(COM_VELOCITY)
    assert len(momenta) > 0.9 * BAXTER_SECONDS * PUBLISH_RATE
    # As for the panda: the issue's 1e-6 relative, RK4's drift far below it.
    assert np.abs(momenta - initial).max() <= 1e-6 * np.linalg.norm(initial)
    msgs, _ = run.controlled('ffm_dynamics/reduced_dynamics')
    ticks, _ = _consistent(run, msgs)
    for m in ticks:
        np.testing.assert_allclose(m.mass * _vec(m.v_c), initial, rtol=1e-6)
    for wrench in run.topic('base_command'):
        assert _vec(wrench.wrench.force).tolist() == [0.0, 0.0, 0.0]
    states = run.topic('coordinated_controller/state')
    assert all(len(s.position_error) == 6 and len(s.w_hat) == 20 for s in states)
    assert max(np.abs(_vec(s.base_force)).max() for s in states) < 1e-12
    assert int(run.sim_status().get('refused_total', '0')) == 0
