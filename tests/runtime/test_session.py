# SPDX-License-Identifier: Apache-2.0
"""The driver shared by the node and ffm-analyze, in-process: outcomes, counts, frames.

A tick's numbers are checked against a fresh core stepped on the same state; what the
session adds (which outcome, which counter, which frame, which tick is decimated) is
checked against the rules it documents.
"""

import math

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from ffm_dynamics.core import SUGGESTED_THRESHOLDS, DynamicsCore, load_robot
from ffm_dynamics.core.robot import example_urdf
from ffm_dynamics.runtime.health import Level
from ffm_dynamics.runtime.session import Served, Session, Waiting
from helpers import lapack_failure
from helpers.decoded_inputs import MS, T0, base_input, joint_input, state
from helpers.robot_io import joint_state, odometry


def _session(core, robot, **kwargs):
    options = dict(world_frame="world", stale_timeout=0.1)
    options.update(kwargs)
    return Session(core, robot.joint_names, **options)


def test_a_joint_state_before_the_first_base_state_waits_and_is_not_a_rejection(core, robot):
    session = _session(core, robot)
    q, v = state(robot)
    assert session.joint_state(joint_input(robot, q, v, T0)) == Waiting(first=True)
    assert session.joint_state(joint_input(robot, q, v, T0 + MS)) == Waiting(first=False)
    report = session.health.report(T0)
    assert not session.health.rejected
    assert (report.level, report.message) == (Level.WARN, "waiting for base_state")
    assert dict(report.values)["joint_states_before_base_state"] == "2"
    assert session.base_state(base_input(q, v, T0 + 2 * MS)) is None
    assert isinstance(session.joint_state(joint_input(robot, q, v, T0 + 2 * MS)), Served)
    assert dict(session.health.report(T0 + 10 * MS).values)["waiting_for"] == "nothing"


def test_a_served_tick_is_the_core_s_tick_of_the_pair_stamped_with_the_joint_state(core, robot):
    session = _session(core, robot)
    q, v = state(robot)
    session.base_state(base_input(q, v, T0))
    served = session.joint_state(joint_input(robot, q, v, T0 + MS))
    reference = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]).step(q, v)
    assert served.stamp_ns == T0 + MS
    np.testing.assert_array_equal(served.tick.gamma, reference.gamma)
    assert session.health.ticks == 1


def test_a_served_tick_carries_the_base_state_it_was_paired_with(core, robot):
    """Base states at 10, 20, 30 ms (at x = 0.1, 0.2, 0.3 m, moving at 0.1, 0.2, 0.3 m/s):
    the joint state of 15 ms ticks with the 10 ms one, whose q and v base parts the outcome
    carries (exactly: they are the float64 values accepted)."""
    session = _session(core, robot)
    for k in (1, 2, 3):
        q, v = state(robot, base_x=0.1 * k, base_vx=0.1 * k)
        session.base_state(base_input(q, v, T0 + 10 * k * MS))
    q, v = state(robot, base_x=0.1, base_vx=0.1)
    served = session.joint_state(joint_input(robot, q, v, T0 + 15 * MS))
    np.testing.assert_array_equal(served.q_base, q[0:7])
    np.testing.assert_array_equal(served.v_base, v[0:6])


def test_cdr_bytes_give_the_same_outcome_as_decoded_inputs(core, robot):
    q, v = state(robot)
    by_bytes, decoded = _session(core, robot), _session(
        DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]), robot)
    by_bytes.base_state(serialize_message(odometry(q, v, T0)))
    decoded.base_state(base_input(q, v, T0))
    a = by_bytes.joint_state(serialize_message(joint_state(robot.joint_names, q, v, T0)))
    b = decoded.joint_state(joint_input(robot, q, v, T0))
    np.testing.assert_array_equal(a.tick.m_hat, b.tick.m_hat)
    assert by_bytes.joint_state(b"\x00\x01\x00\x00\x01").reason == "joint_state_malformed"
    assert by_bytes.health.rejected == {"joint_state_malformed": 1}


def test_rejections_carry_the_input_s_prefix_and_are_counted(core, robot):
    session = _session(core, robot)
    q, v = state(robot)
    session.base_state(base_input(q, v, T0))
    bad_base = base_input(q, v, T0 + MS)
    bad_base.quaternion[:] = 0.0
    assert session.base_state(bad_base).reason == "base_state_quaternion"
    bad_joints = joint_input(robot, q, v, T0 + MS)
    bad_joints.velocity[2] = math.inf
    assert session.joint_state(bad_joints).reason == "joint_state_nan"
    stale = session.joint_state(joint_input(robot, q, v, T0 + 500 * MS))
    assert stale.reason == "stale_base_state"
    assert session.health.rejected == {"base_state_quaternion": 1, "joint_state_nan": 1,
                                       "stale_base_state": 1}
    report = session.health.report(T0 + 1000 * MS)
    assert report.level == Level.WARN and report.message == "3 input(s) rejected"
    assert dict(report.values)["rejected.stale_base_state"] == "1"


def test_the_output_frame_follows_the_base_state_s_frame_id(core, robot):
    session = _session(core, robot)
    q, v = state(robot)
    session.base_state(base_input(q, v, T0, frame_id=""))
    assert session.joint_state(joint_input(robot, q, v, T0)).world_frame == "world"
    session.base_state(base_input(q, v, T0 + MS, frame_id="odom"))
    assert session.joint_state(joint_input(robot, q, v, T0 + MS)).world_frame == "odom"
    session.base_state(base_input(q, v, T0 + 2 * MS, frame_id=""))
    assert session.joint_state(joint_input(robot, q, v, T0 + 2 * MS)).world_frame == "odom"


def test_reduced_dynamics_is_due_every_decimation_th_tick_from_the_first(core, robot):
    session = _session(core, robot, decimation=3)
    q, v = state(robot)
    session.base_state(base_input(q, v, T0))
    due = [session.joint_state(joint_input(robot, q, v, T0 + k * MS)).reduced_dynamics
           for k in range(7)]
    assert due == [False, False, True, False, False, True, False]


def test_timer_mode_holds_the_latest_joint_state_and_refuses_it_when_stale(core, robot):
    session = _session(core, robot, tick_mode="timer")
    q, v = state(robot)
    assert session.on_timer(T0) is None
    session.base_state(base_input(q, v, T0))
    assert session.joint_state(joint_input(robot, q, v, T0)) is None
    first, second = session.on_timer(T0 + 10 * MS), session.on_timer(T0 + 20 * MS)
    assert (first.stamp_ns, second.stamp_ns) == (T0, T0)
    assert second.tick.ticks_in_tier == 2
    assert session.on_timer(T0 + 200 * MS).reason == "stale_joint_state"


def test_a_lapack_failure_is_counted_and_the_next_input_served(robot):
    failing = [True]
    installed = lapack_failure.install(lambda: failing[0])
    try:
        session = _session(DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]), robot)
    finally:
        installed.restore()  # the core keeps the failing routines; later cores do not
    q, v = state(robot)
    session.base_state(base_input(q, v, T0))
    failed = session.joint_state(joint_input(robot, q, v, T0 + MS))
    assert failed.reason == "numerical_failure" and "LinAlgError" in failed.detail
    assert installed.failed >= 1
    assert session.health.rejected == {"numerical_failure": 1}
    failing[0] = False
    served = session.joint_state(joint_input(robot, q, v, T0 + 2 * MS))
    assert isinstance(served, Served) and math.isfinite(served.tick.sigma_g)


def test_an_unknown_tick_mode_is_refused(core, robot):
    with pytest.raises(ValueError, match="tick_mode"):
        _session(core, robot, tick_mode="sometimes")


def test_queued_joint_states_tick_the_newest_and_count_the_others_as_shed(core, robot):
    """Three joint states queued behind one another: the newest is the one ticked (the core's
    tick of its own state, with the base state stamped at or before it), the two older ones
    are counted as shed, and the report warns that the node is overloaded."""
    session = _session(core, robot)
    for k in (1, 2, 3):
        q, v = state(robot, base_x=0.1 * k)
        session.base_state(base_input(q, v, T0 + 10 * k * MS))
    queued = [joint_input(robot, *state(robot, q4=q4), T0 + (11 + 10 * i) * MS)
              for i, q4 in enumerate((-1.5, -1.0, -0.2))]
    served = session.newest_joint_state(queued)
    q, v = state(robot, q4=-0.2, base_x=0.3)
    reference = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]).step(q, v)
    assert served.stamp_ns == T0 + 31 * MS
    # The base state's quaternion is normalized on intake: round-off apart, the same state.
    np.testing.assert_allclose(served.tick.gamma, reference.gamma, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(served.q_base, q[0:7], rtol=0, atol=1e-15)
    health = session.health
    assert (health.ticks, health.shed_total, health.joint_states) == (1, 2, 3)
    report = health.report(T0 + 1000 * MS)
    assert (report.level, report.message) == (
        Level.WARN, "overloaded: 2 joint state(s) shed for newer ones")
    values = dict(report.values)
    # Shed 2 in the 2 s since the session began (start_ns 0): 1 per second.
    assert values["shed_total"] == "2" and values["shed_rate_hz"] == "1.0"
    assert values["joint_states_total"] == "3" and values["base_states_total"] == "3"


def test_every_joint_state_offered_is_ticked_shed_rejected_or_waited_for(core, robot):
    """Waited (before any base state), shed, ticked one by one or as the newest, and a newest
    that does not decode: each joint state counted once, under one of the four."""
    session = _session(core, robot)
    q, v = state(robot)
    assert isinstance(session.newest_joint_state([joint_input(robot, q, v, T0)]), Waiting)
    session.base_state(base_input(q, v, T0))
    assert isinstance(session.joint_state(joint_input(robot, q, v, T0 + MS)), Served)
    older = [joint_input(robot, q, v, T0 + k * MS) for k in (2, 3)]
    assert isinstance(session.newest_joint_state([*older, joint_input(robot, q, v, T0 + 4 * MS)]),
                      Served)
    rejected = session.newest_joint_state([joint_input(robot, q, v, T0 + 5 * MS),
                                           b"\x00\x01\x00\x00\x01"])
    assert rejected.reason == "joint_state_malformed"
    health = session.health
    assert (health.ticks, health.shed_total, sum(health.rejected.values()), health.waited) == (
        2, 3, 1, 1)
    assert health.joint_states == 7 == health.ticks + health.shed_total + sum(
        health.rejected.values()) + health.waited
    assert health.report(T0 + 1000 * MS).level == Level.WARN


def test_a_continuous_joint_s_position_is_its_angle_matched_by_name(robot):
    """panda_joint7 made continuous (Pinocchio's (cos, sin) pair): the session reads its
    JointState position, by name among permuted and extra joints, as the angle the core
    takes; the angle and the angle plus 2 pi are one configuration, and both equal the
    revolute panda's tick (the same kinematics and inertias: 1e-12 relative, round-off of
    cos/sin and of the SVDs)."""
    text = example_urdf("panda").read_text().replace(
        '<joint name="panda_joint7" type="revolute">',
        '<joint name="panda_joint7" type="continuous">')
    continuous = load_robot(urdf_string=text, ee_frames=["panda_hand_tcp"],
                            locked_joints=["panda_finger_joint1", "panda_finger_joint2"],
                            base_mass=100.0, base_inertia=[10.0, 10.0, 10.0])
    assert continuous.continuous_joints == (6,) and continuous.joint_names == robot.joint_names
    q, v = state(robot)
    reference = DynamicsCore(robot, **SUGGESTED_THRESHOLDS["panda"]).step(q, v)
    for turns in (0, 1):
        session = Session(DynamicsCore(continuous, **SUGGESTED_THRESHOLDS["panda"]),
                          continuous.joint_names, world_frame="world", stale_timeout=0.1)
        q_turned = q.copy()
        q_turned[-1] += 2 * math.pi * turns
        session.base_state(base_input(q_turned, v, T0))
        served = session.joint_state(joint_input(continuous, q_turned, v, T0 + MS,
                                                 order=[6, 0, 5, 1, 4, 2, 3],
                                                 extra=[("panda_finger_joint1", 0.01, 0.0)]))
        assert isinstance(served, Served), served
        for name in ("gamma", "m_hat", "c_hat", "n_basis", "ee_positions_com"):
            value, expected = getattr(served.tick, name), getattr(reference, name)
            assert np.abs(value - expected).max() <= 1e-12 * max(1.0, np.abs(expected).max()), \
                (turns, name)
